"""Scores of paths per observer, over what it saw, and the objectives they give
(docs/method.md section 4).

One scoring path: `evaluate` (planned waypoints, rollout batches), `executed_evaluation`
(an executed trajectory at N uniform times) and `live_evaluation` (every sample of it) take
the masks of `visibility.masks` and the distances of `distances.goal_sq_distances`, then
`belief.goal_beliefs` and `score`, both compiled. The direct planner maximises exactly what
`evaluate` reports.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numba
import numpy as np

from dubious_sim.observers import objectives as objectives_
from dubious_sim.observers import teams, uncertain_views
from dubious_sim.observers.belief import (
    goal_beliefs,
    kernel_rows,
    remaining_steps,
    timed_remaining_steps,
)
from dubious_sim.observers.models import registry
from dubious_sim.observers.models.model import BeliefInputs, ObserverModel
from dubious_sim.observers.objectives import Objectives
from dubious_sim.observers.uncertain_views import UncertainScores
from dubious_sim.observers.visibility import model_masks, view_model, waypoint_times
from dubious_sim.world.distances import goal_sq_distances, reference_length
from dubious_sim.world.precomputed import WorldData
from dubious_sim.world.scenario import Scenario

FIRST_CORRECT_MARGIN = 0.05
"""first_correct_step needs b[G_R] to beat the runner-up by more than this."""


@dataclass(frozen=True)
class Scores:
    """Scores of paths for observers; every field has the same leading shape (...)
    (docs/method.md section 4). "Never seen" is -1 for the step fields and NaN for the
    fractions; `metrics` turns both into None."""

    visible_steps: np.ndarray
    """T_o, the number of visible waypoints, int, shape (...)."""
    legibility: np.ndarray
    """Weighted mean of b[G_R] over the visible steps (w_k = T_o - k), in [0, 1]; 0 if never
    seen, shape (...)."""
    illegibility: np.ndarray
    """1 - legibility, shape (...)."""
    illeg_decoy: np.ndarray | None
    """Weighted mean of b[G_D]; 0 if never seen, shape (...); None without a decoy goal."""
    illeg_ambiguous: np.ndarray
    """Weighted mean of 1 - (1/n) sum_{G != G_R} |b[G_R] - b[G]|; 1 if never seen,
    shape (...)."""
    first_correct_step: np.ndarray
    """First step whose b[G_R] beats every other goal by more than 0.05; -1 if never, int,
    shape (...)."""
    last_visible_step: np.ndarray
    """Index of the last visible step, -1 if never seen, int, shape (...)."""
    truthful_fraction: np.ndarray
    """Share of the visible steps at which G_R is the unique argmax of the belief, in [0, 1];
    NaN if never seen, shape (...)."""
    last_deceptive_step: np.ndarray
    """Masters and Sardina's last deceptive point: the smallest visible step after which every
    visible step is truthful; -1 if the last visible step is not truthful or the observer
    never saw the robot, int, shape (...)."""
    final_entropy: np.ndarray
    """Entropy of the belief at the last visible step, [bits]; NaN if never seen,
    shape (...)."""


def score(belief: np.ndarray, visible: np.ndarray, true_index: int,
          decoy_index: int | None) -> Scores:
    """Score beliefs over what each observer saw (docs/method.md section 4).

    Args:
        belief: beliefs, shape (..., N, n), from `belief.goal_beliefs` (or made by hand).
        visible: shape (..., N), bool.
        true_index: index of G_R.
        decoy_index: index of G_D, or None.
    """
    belief = np.asarray(belief, dtype=float)
    visible = np.asarray(visible, dtype=bool)
    shape, (n_steps, n_goals) = visible.shape[:-1], belief.shape[-2:]
    # The kernel does not check bounds: every index and shape is checked here.
    if belief.shape[-2] != visible.shape[-1]:
        raise ValueError(f"belief: shape {belief.shape}: expected (..., {visible.shape[-1]}, n)")
    if not 0 <= true_index < n_goals:
        raise ValueError(f"true_index = {true_index}: expected an index below {n_goals}")
    if decoy_index is not None and not 0 <= decoy_index < n_goals:
        raise ValueError(f"decoy_index = {decoy_index}: expected an index below {n_goals}")
    rows = int(np.prod(shape, dtype=np.int64))
    values, steps = _summarise(
        kernel_rows(np.broadcast_to(belief, (*shape, n_steps, n_goals)),
                    (rows, n_steps, n_goals)),
        kernel_rows(visible, (rows, n_steps)), true_index,
        -1 if decoy_index is None else decoy_index)
    values, steps = values.reshape(*shape, -1), steps.reshape(*shape, -1)
    legibility = values[..., 0]
    return Scores(visible_steps=steps[..., 0], legibility=legibility,
                  illegibility=1.0 - legibility,
                  illeg_decoy=None if decoy_index is None else values[..., 1],
                  illeg_ambiguous=values[..., 2], first_correct_step=steps[..., 1],
                  last_visible_step=steps[..., 2], truthful_fraction=values[..., 3],
                  last_deceptive_step=steps[..., 3], final_entropy=values[..., 4])


def objective(motives: np.ndarray, legibility: np.ndarray) -> np.ndarray:
    """MMLO objective J (docs/method.md section 4, paper eq. 6), higher is better.

    Args:
        motives: M_o, shape (O,).
        legibility: shape (O, ...).

    Returns:
        J, shape (...).
    """
    return objectives_.mmlo(motives, legibility, 1.0 - legibility)


@dataclass(frozen=True)
class Evaluation:
    """Everything the metrics JSON reports about paths in a scenario (docs/formats.md
    section 2)."""

    objective: np.ndarray
    """J per path, shape (...)."""
    objectives: Objectives
    """J, J_decoy and J_ambiguous per path, each shape (...)."""
    scores: Scores
    """Per observer and path, leading shape (O, ...); with teams (O + T, ...), the teams'
    rows after the observers' (`teams.with_teams`)."""
    beliefs: np.ndarray
    """Beliefs per observer (then team) and path, shape (O [+ T], ..., N, n)."""
    visible: np.ndarray
    """Visibility per observer (then team) and path, shape (O [+ T], ..., N), bool."""
    length: np.ndarray
    """Polyline length L per path, shape (...), [m]."""
    reference_length: float
    """L_0, the length of the shortest path S -> G_R, [m] (docs/method.md section 4)."""
    models: tuple[str, ...] = ()
    """The observer model each observer was scored under, "NAME:k=v,..." (docs/method.md
    section 15), in observer order."""
    uncertain: UncertainScores | None = None
    """With uncertain views (some edge_m > 0, docs/method.md section 20): how the expected
    legibility, illegibility, illeg_decoy, illeg_ambiguous and objectives were made; the
    other scores, `beliefs` and `visible` are then those of the certain view. None otherwise."""

    @property
    def length_ratio(self) -> np.ndarray:
        """L / L_0 per path, shape (...)."""
        return self.length / self.reference_length

    @property
    def extra_length_m(self) -> np.ndarray:
        """L - L_0 per path, shape (...), [m]."""
        return self.length - self.reference_length


def path_length(paths: np.ndarray) -> np.ndarray:
    """Polyline length sum_j ||q_{j+1} - q_j||, shape (...), [m], of paths (..., N, 2)."""
    steps = np.diff(np.asarray(paths, dtype=float), axis=-2)
    return np.sqrt(steps[..., 0] ** 2 + steps[..., 1] ** 2).sum(axis=-1)


def evaluate(scenario: Scenario, paths: np.ndarray, *, times: np.ndarray | None = None,
             remaining: np.ndarray | None = None,
             observer_model: ObserverModel | None = None,
             headings: np.ndarray | None = None, expected: bool = True,
             world: WorldData | None = None) -> Evaluation:
    """Beliefs, scores and objectives of paths in a scenario.

    Args:
        scenario: the scenario (goals, observers, prior, obstacles).
        paths: shape (..., N, 2), [m], e.g. (N, 2) or (K, N, 2).
        times: when each of the N points is passed, shape (N,), [s]: where moving observers
            are when they look (docs/method.md section 10); by default the schedule
            `visibility.waypoint_times` (used only when an observer moves).
        remaining: r_j per point, shape (N,) or (..., N); default max(N - 1 - j, 1).
        observer_model: the model every observer infers with (docs/method.md section 15);
            None: each observer's own (`Observer.model`).
        headings: the robot's measured heading at each point, shape (..., N), [rad], for
            models that read the direction of motion; None: from the points.
        expected: with uncertain views (some edge_m > 0), the expected scores
            (`expected_evaluation`); False: the certain view's.
        world: the scenario's record (`precomputed`: its view model, field and shortest
            path); default: the store's.
    """
    paths = np.asarray(paths, dtype=float)
    if times is None:
        times = waypoint_times(scenario, paths.shape[-2])
    view = view_model(scenario, world=world)
    visible = model_masks(view, paths, times=times)  # (O, ..., N)
    if remaining is None:
        remaining = remaining_steps(paths.shape[-2])
    if not expected or not uncertain_views.uncertain(scenario):
        return evaluate_masks(scenario, paths, visible, remaining=remaining,
                              observer_model=observer_model, headings=headings, world=world)
    p = uncertain_views.probabilities(view, scenario, paths, visible, times)
    return expected_evaluation(scenario, paths, p, visible, remaining=remaining,
                               observer_model=observer_model, headings=headings, world=world)


def expected_evaluation(scenario: Scenario, paths: np.ndarray, p: np.ndarray,
                        visible: np.ndarray, *, remaining: np.ndarray,
                        observer_model: ObserverModel | None = None,
                        headings: np.ndarray | None = None,
                        draws: int = uncertain_views.MC_DRAWS, exact: bool = True,
                        world: WorldData | None = None) -> Evaluation:
    """`evaluate` with uncertain views (docs/method.md section 20): legibility, illegibility,
    illeg_decoy, illeg_ambiguous and the objectives are expectations over the draws of which
    steps are seen (step j of observer o with probability p[o, ..., j], independently);
    exact for the paper's observer outside teams, else the mean of `draws` seeded masks.

    Args:
        p: detection probabilities, shape (O, ..., N) (`uncertain_views.probabilities`).
        visible: the certain view, shape (O, ..., N) (p > 0 only there).
        draws: M, the Monte Carlo masks where the expectation is not exact.
        exact: False draws every uncertain row, the paper's observer too (a check of both).
    """
    paths = np.asarray(paths, dtype=float)
    n_steps, path_shape = paths.shape[-2], paths.shape[:-2]
    n_paths = int(np.prod(path_shape, dtype=np.int64))
    sq = goal_sq_distances(scenario, paths, world=world)
    base = evaluate_masks(scenario, paths, visible, remaining=remaining,
                          observer_model=observer_model, headings=headings, sq_distances=sq,
                          world=world)
    observers = scenario.observers
    models = _models_of(scenario, observer_model)
    member = teams.in_team(scenario)
    flat_p = p.reshape(len(observers), n_paths, n_steps)
    team_members = [teams.member_indices(scenario, t) for t in scenario.teams]
    sure = [o.edge_m <= 0.0 for o in observers]
    method = ["certain" if sure[o] else
              "exact" if exact and registry.is_default(models[o]) and not member[o]
              else "monte_carlo"
              for o in range(len(observers))]
    method += ["certain" if all(sure[i] for i in idx) else "monte_carlo" for idx in team_members]
    values = [np.array(v, dtype=float, copy=True).reshape(len(method), n_paths)
              for v in _expected_fields(base.scores)]
    flat_sq = kernel_rows(np.broadcast_to(sq, (*path_shape, n_steps, sq.shape[-1])),
                          (n_paths, n_steps, sq.shape[-1]))
    flat_rem = kernel_rows(np.broadcast_to(np.asarray(remaining, dtype=float),
                                           (*path_shape, n_steps)), (n_paths, n_steps))
    exact_rows = [o for o, m in enumerate(method) if m == "exact"]
    if exact_rows:
        found = uncertain_views.exact_dragan(flat_p[exact_rows], flat_sq, flat_rem,
                                             scenario.log_prior, scenario.true_index,
                                             scenario.decoy_index)
        for k in range(3):
            values[k][exact_rows] = found[..., k]
    drawn = [o for o, m in enumerate(method) if m == "monte_carlo"]
    if drawn:
        flat_paths = paths.reshape(n_paths, n_steps, 2)
        flat_headings = (None if headings is None else
                         np.broadcast_to(headings, (*path_shape, n_steps)).reshape(n_paths,
                                                                                   n_steps))
        means = _drawn_means(scenario, flat_paths, flat_p, flat_sq, flat_rem, observer_model,
                             flat_headings, draws)
        for k in range(3):
            values[k][drawn] = means[k][drawn]
    shape = (len(method), *path_shape)
    legibility, decoy, ambiguous = (v.reshape(shape) for v in values)
    decoy = None if base.scores.illeg_decoy is None else decoy
    scored = dataclasses.replace(base.scores, legibility=legibility,
                                 illegibility=1.0 - legibility, illeg_decoy=decoy,
                                 illeg_ambiguous=ambiguous)
    motives = teams.party_motives(scenario) if scenario.teams else scenario.motives
    found = objectives_.objectives(motives, legibility, decoy, ambiguous)
    unseen = [np.prod(1.0 - p[o], axis=-1) for o in range(len(observers))]
    steps = [p[o].sum(axis=-1) for o in range(len(observers))]
    for idx in team_members:
        missed = np.prod(1.0 - p[idx], axis=0)  # (..., N): no member sees step j
        unseen.append(np.prod(missed, axis=-1))
        steps.append((1.0 - missed).sum(axis=-1))
    info = UncertainScores(p=p, method=tuple(method), p_unseen=np.stack(unseen),
                           expected_visible_steps=np.stack(steps),
                           draws=draws if drawn else 0,
                           bound=uncertain_views.bound(draws) if drawn else 0.0)
    return dataclasses.replace(base, objective=found.J, objectives=found, scores=scored,
                               uncertain=info)


def _expected_fields(scores: Scores) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three scores uncertain views average: legibility, illeg_decoy (legibility where
    no decoy is scored) and illeg_ambiguous."""
    decoy = scores.legibility if scores.illeg_decoy is None else scores.illeg_decoy
    return scores.legibility, decoy, scores.illeg_ambiguous


def _drawn_means(scenario: Scenario, paths: np.ndarray, p: np.ndarray, sq: np.ndarray,
                 remaining: np.ndarray, observer_model: ObserverModel | None,
                 headings: np.ndarray | None, draws: int) -> list[np.ndarray]:
    """Mean legibility, illeg_decoy (legibility without a decoy) and illeg_ambiguous per
    row (O [+ T], P) over the first `draws` seeded masks of paths (P, N, 2)."""
    n_paths, n_steps = paths.shape[:2]
    block = max(1, uncertain_views.MC_ROWS // uncertain_views.MC_CHUNK)
    sums: list[np.ndarray] | None = None
    for chunk in range(-(-draws // uncertain_views.MC_CHUNK)):
        count = min(uncertain_views.MC_CHUNK, draws - chunk * uncertain_views.MC_CHUNK)
        drawn = uncertain_views.draw_masks(p, scenario.planner.seed, chunk, count)
        parts: list[list[np.ndarray]] = [[], [], []]
        for start in range(0, n_paths, block):
            at = slice(start, start + block)
            width = len(range(*at.indices(n_paths)))
            e = evaluate_masks(
                scenario, np.broadcast_to(paths[at], (count, width, n_steps, 2)),
                drawn[:, :, at], remaining=remaining[at], observer_model=observer_model,
                headings=None if headings is None else headings[at],
                sq_distances=np.broadcast_to(sq[at], (count, *sq[at].shape)))
            for k, v in enumerate(_expected_fields(e.scores)):
                parts[k].append(v.sum(axis=1))
        found = [np.concatenate(part, axis=-1) for part in parts]
        sums = found if sums is None else [a + b for a, b in zip(sums, found, strict=True)]
    assert sums is not None
    return [v / draws for v in sums]


def evaluate_masks(scenario: Scenario, paths: np.ndarray, visible: np.ndarray, *,
                   remaining: np.ndarray, observer_model: ObserverModel | None = None,
                   headings: np.ndarray | None = None,
                   sq_distances: np.ndarray | None = None,
                   world: WorldData | None = None) -> Evaluation:
    """`evaluate` on masks already made (`visibility.masks`, shape (O, ..., N)): scoring one
    batch under several observer models computes the masks and distances once."""
    sq = (goal_sq_distances(scenario, paths, world=world) if sq_distances is None
          else sq_distances)
    belief = model_beliefs(scenario, paths, visible, sq, remaining,
                           observer_model=observer_model, headings=headings)
    used = _models_of(scenario, observer_model)
    # Teams (docs/method.md section 18): their pooled beliefs become rows O.. of every array.
    belief, visible = teams.with_teams(scenario, belief, visible)
    motives = teams.party_motives(scenario) if scenario.teams else scenario.motives
    scores = score(belief, visible, scenario.true_index, scenario.decoy_index)
    found = objectives_.objectives(motives, scores.legibility, scores.illeg_decoy,
                                   scores.illeg_ambiguous)
    return Evaluation(objective=found.J, objectives=found, scores=scores, beliefs=belief,
                      visible=visible, length=path_length(paths),
                      reference_length=reference_length(scenario, world=world),
                      models=tuple(registry.spec(m) for m in used))


def _models_of(scenario: Scenario, observer_model: ObserverModel | None
               ) -> tuple[ObserverModel, ...]:
    """Each observer's model: `observer_model` for all, else its own."""
    if observer_model is not None:
        return (observer_model,) * len(scenario.observers)
    if all(o.model == registry.DEFAULT and not o.model_params for o in scenario.observers):
        return (registry.PAPER,) * len(scenario.observers)
    return registry.observer_models(scenario)


def model_beliefs(scenario: Scenario, paths: np.ndarray, visible: np.ndarray,
                  sq_distances: np.ndarray, remaining: np.ndarray, *,
                  observer_model: ObserverModel | None = None,
                  headings: np.ndarray | None = None) -> np.ndarray:
    """Each observer's beliefs under its model (or `observer_model` for all), shape
    (O, ..., N, n) (docs/method.md sections 3, 15). The paper's observer everywhere is
    `belief.goal_beliefs` itself, bit for bit."""
    models = _models_of(scenario, observer_model)
    if all(registry.is_default(m) for m in models):
        return goal_beliefs(visible, sq_distances, scenario.log_prior, remaining=remaining)
    n_obs, path_shape, n_steps = visible.shape[0], visible.shape[1:-1], visible.shape[-1]
    n_paths = int(np.prod(path_shape, dtype=np.int64))
    n_goals = len(scenario.goals)

    def rows(array: np.ndarray, tail: tuple[int, ...]) -> np.ndarray:
        return kernel_rows(np.broadcast_to(np.asarray(array, dtype=float),
                                           (*path_shape, *tail)), (n_paths, *tail))

    inputs = BeliefInputs(
        visible=kernel_rows(np.asarray(visible, dtype=bool), (n_obs, n_paths, n_steps)),
        points=rows(paths, (n_steps, 2)), sq_distances=rows(sq_distances, (n_steps, n_goals)),
        log_prior=np.asarray(scenario.log_prior, dtype=float),
        remaining=rows(remaining, (n_steps,)), goals=scenario.goal_positions,
        headings=None if headings is None else rows(headings, (n_steps,)))
    return registry.beliefs(models, inputs).reshape(n_obs, *path_shape, n_steps, n_goals)


def executed_evaluation(scenario: Scenario, times: np.ndarray, positions: np.ndarray, *,
                        n_waypoints: int, headings: np.ndarray | None = None) -> Evaluation:
    """The executed objectives and scores (docs/method.md section 11): the executed
    trajectory sampled at N uniform times t_j = j T / (N - 1), T its duration, and scored like
    a plan's waypoints, as an observer watching the robot sees it.

    Args:
        scenario: the scenario.
        times: sample times of the executed trajectory, increasing from 0 to T, shape (S,),
            [s].
        positions: executed positions at those times, shape (S, 2), [m].
        n_waypoints: N, the plan's number of waypoints.
        headings: the robot's measured heading at those times, shape (S,), [rad], for the
            observer models that read it (docs/method.md section 15); None: from the path.
    """
    times = np.asarray(times, dtype=float)
    positions = np.asarray(positions, dtype=float)
    uniform = np.linspace(times[0], times[-1], n_waypoints)
    samples = np.column_stack([np.interp(uniform, times, positions[:, 0]),
                               np.interp(uniform, times, positions[:, 1])])
    # Unwrapped, so that the interpolation takes the shorter way round.
    at = None if headings is None else np.interp(uniform, times,
                                                 np.unwrap(np.asarray(headings, dtype=float)))
    return evaluate(scenario, samples, times=uniform, headings=at)


def live_evaluation(scenario: Scenario, positions: np.ndarray, times: np.ndarray, *,
                    duration: float, n_waypoints: int,
                    headings: np.ndarray | None = None) -> Evaluation:
    """`evaluate` on every sample of an executed trajectory, the step index taken from time:
    r = max((T - t) / dt_w, 1), dt_w = T / (N - 1) (docs/method.md section 11). Its beliefs
    are the live beliefs of the recording.

    Args:
        scenario: the scenario.
        positions: executed positions, shape (T, 2), [m].
        times: their times, shape (T,), [s].
        duration: the trajectory's duration T, [s].
        n_waypoints: N of the plan.
        headings: the robot's measured heading at each sample, shape (T,), [rad]; None: the
            models that read it take it from the path.
    """
    remaining = timed_remaining_steps(times, duration=duration, n_waypoints=n_waypoints)
    # The live beliefs are those of the certain view, also with uncertain views (section 20).
    return evaluate(scenario, positions, times=np.asarray(times, dtype=float),
                    remaining=remaining, headings=headings, expected=False)


@numba.njit(cache=True)
def _block_sum(a, start, n):  # pragma: no cover - compiled
    """numpy's sum of a block of n <= 128 values: eight running sums, then the rest."""
    if n < 8:
        res = 0.0
        for i in range(start, start + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[start], a[start + 1], a[start + 2], a[start + 3]
    r4, r5, r6, r7 = a[start + 4], a[start + 5], a[start + 6], a[start + 7]
    i = 8
    while i < n - n % 8:
        k = start + i
        r0 += a[k]
        r1 += a[k + 1]
        r2 += a[k + 2]
        r3 += a[k + 3]
        r4 += a[k + 4]
        r5 += a[k + 5]
        r6 += a[k + 6]
        r7 += a[k + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[start + i]
        i += 1
    return res


@numba.njit(cache=True)
def _pairwise_sum(a):  # pragma: no cover - compiled
    """sum(a) in numpy's own order for a contiguous reduction (halves split at multiples of 8
    down to blocks of <= 128), so the weighted means are bit-identical to numpy's
    `(w * v).sum()`. The recursion is unrolled onto a stack: numba cannot cache recursion."""
    if len(a) <= 128:
        # np.int64, not the literal 0: numba would compile _block_sum once more for a literal.
        return _block_sum(a, np.int64(0), len(a))
    tasks = np.empty((192, 3), dtype=np.int64)  # (start, n, 0 = split or 1 = add); depth < 64
    partial = np.empty(64)
    tasks[0, 0], tasks[0, 1], tasks[0, 2] = 0, len(a), 0
    top, results = 1, 0
    while top > 0:
        top -= 1
        start, n, add = tasks[top, 0], tasks[top, 1], tasks[top, 2]
        if add:
            results -= 1
            partial[results - 1] += partial[results]
        elif n <= 128:
            partial[results] = _block_sum(a, start, n)
            results += 1
        else:
            half = n // 2
            half -= half % 8
            # Popped in reverse: the left half, then the right, then their sum.
            tasks[top, 0], tasks[top, 1], tasks[top, 2] = start, n, 1
            tasks[top + 1, 0], tasks[top + 1, 1], tasks[top + 1, 2] = start + half, n - half, 0
            tasks[top + 2, 0], tasks[top + 2, 1], tasks[top + 2, 2] = start, half, 0
            top += 3
    return partial[0]


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _summarise(belief, visible, true_index, decoy_index):  # pragma: no cover - compiled
    """Per row: (legibility, illeg_decoy, illeg_ambiguous, truthful_fraction, final_entropy)
    and (visible_steps, first_correct_step, last_visible_step, last_deceptive_step)."""
    rows, n_steps, n_goals = belief.shape
    values = np.empty((rows, 5))
    steps = np.empty((rows, 4), dtype=np.int64)
    weight = np.empty(n_steps)
    legible = np.empty(n_steps)
    decoy = np.empty(n_steps)
    ambiguous = np.empty(n_steps)
    for r in range(rows):
        total_visible = 0
        for j in range(n_steps):
            total_visible += visible[r, j]
        rank = 0
        first_correct = -1
        last_visible = -1
        truthful = 0
        last_untruthful = -1
        first_visible = -1
        for j in range(n_steps):
            b_true = belief[r, j, true_index]
            runner_up = -np.inf
            gap = 0.0
            for g in range(n_goals):
                # The sum runs over every goal, G_R's own term being exactly 0, in goal order
                # (the order of the numpy formula this replaced).
                gap += abs(b_true - belief[r, j, g])
                if g != true_index:
                    runner_up = max(runner_up, belief[r, j, g])
            if first_correct < 0 and b_true - runner_up > FIRST_CORRECT_MARGIN:
                first_correct = j
            w = float(total_visible - rank) if visible[r, j] else 0.0
            weight[j] = w
            legible[j] = w * b_true
            decoy[j] = w * belief[r, j, decoy_index] if decoy_index >= 0 else 0.0
            ambiguous[j] = w * (1.0 - gap / n_goals)
            if visible[r, j]:
                rank += 1
                last_visible = j
                if first_visible < 0:
                    first_visible = j
                # Truthful (Masters and Sardina): G_R strictly the most probable goal.
                if b_true > runner_up:
                    truthful += 1
                else:
                    last_untruthful = j
        total = _pairwise_sum(weight)
        if total > 0.0:
            values[r, 0] = _pairwise_sum(legible) / total
            values[r, 1] = _pairwise_sum(decoy) / total
            values[r, 2] = _pairwise_sum(ambiguous) / total
            values[r, 3] = truthful / total_visible
            entropy = 0.0
            for g in range(n_goals):
                p = belief[r, last_visible, g]
                if p > 0.0:
                    entropy -= p * np.log2(p)
            values[r, 4] = entropy
        else:
            values[r, 0], values[r, 1], values[r, 2] = 0.0, 0.0, 1.0
            values[r, 3], values[r, 4] = np.nan, np.nan
        steps[r, 0], steps[r, 1], steps[r, 2] = total_visible, first_correct, last_visible
        if last_visible < 0 or last_untruthful == last_visible:
            steps[r, 3] = -1
        elif last_untruthful < 0:
            steps[r, 3] = first_visible
        else:
            steps[r, 3] = last_untruthful
    return values, steps
