"""The direct planner: the strategy's own objective, maximised over smooth paths as they will
be executed (docs/method.md section 8).

DUBIOUS minimises a per-waypoint proxy; this planner maximises what the user asked for
(decoy -> J_decoy, ambiguous -> J_ambiguous, auto -> J), scored by `scores.evaluate` exactly
as every report scores a plan. The search is a cross-entropy method over the interior control
points of a clamped cubic B-spline from S to G_R (`curves`), coarse to fine (6, then 12, then
24 control points). Each candidate curve becomes N waypoints where the robot will be at
uniform times (`pacing`), so that a plan cannot gain by bunching waypoints where an observer
looks. Its rules:

1. never worse, by its objective, than any path the tool already makes that fits the length
   budget: the straight line, DUBIOUS for every strategy and decoy, max-legible, max-decoy
   (they seed the search, and the best of them is returned if the search does not beat it);
2. randomness only from `numpy.random.default_rng(seed)`: the same input gives the same path;
3. what it gains survives execution: a candidate is feasible only if its objective moves by at
   most `ROBUSTNESS` when the same curve is executed with other time laws (a quarter or half
   a step early or late, much slower in turns as the stops the timing stage adds make it, at
   constant speed, and with those stops emulated), besides lying inside E, within the length
   budget and, with obstacles, collision-free (the `violation` hook).
"""

from __future__ import annotations

import dataclasses
import enum
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from dubious_sim.errors import ScenarioError
from dubious_sim.observers import scores
from dubious_sim.observers.objectives import OBJECTIVE_OF_STRATEGY
from dubious_sim.planning import curves, pacing, planner, stomp
from dubious_sim.world import free_space
from dubious_sim.world.scenario import Scenario

LEVELS = ((6, 30, 0.12), (12, 20, 0.05), (24, 20, 0.03))
"""The coarse-to-fine schedule: (interior control points, generations, initial sampling
standard deviation [L_0]); each level starts from the previous level's best curve."""
ELITE_SHARE = 0.15
"""Share of each generation whose mean and spread the next one samples from."""
SMOOTHING = 0.7
"""Weight of the new elite statistics against the previous ones (the rest)."""
ROBUSTNESS = 0.02
"""Largest change of the objective allowed under another time law (rule 3 asks 0.05 of the
executed objective; the rest is margin for what the time laws do not model)."""
SAMPLES_PER_WAYPOINT = 4
"""Dense curve samples per waypoint, for the speed profile and the chord deviation."""
TIME_LAWS = ((pacing.LATERAL_SHARE, 0.0),
             *((pacing.LATERAL_SHARE, shift) for shift in (-0.5, -0.25, 0.25, 0.5)),
             *((share, shift) for share in (0.1, 0.03) for shift in (0.0, -0.5, 0.5)))
"""The time laws a candidate is watched under, (lateral share, shift) (see
`pacing.uniform_time_waypoints`): the speed profile the timing stage plans (uniform time, the
plan's own waypoints, first), the same a quarter and half a step early or late, and turning with
a fifth and a sixteenth of its lateral acceleration, as the stops it adds at strayed corners
slow the turns. Constant speed, the emulated stops (`pacing.executed_samples`) and the
waypoints moved `LATERAL_MARGIN` to either side are added."""
LATERAL_MARGIN = 0.02
"""How far the executed path may pass beside the waypoints, [m]: the timing stage keeps within
9 mm of the polyline, tracking within about a millimetre. A plan whose scores change when
its waypoints move this far sideways grazes a region and is not counted on."""


class Status(enum.Enum):
    """What the direct planner returned."""

    IMPROVED = enum.auto()
    """Its own path, at least as good as every existing path within the budget."""
    KEPT_EXISTING = enum.auto()
    """An existing path: the search found nothing as good (its robustness is reported)."""


@dataclass(frozen=True)
class ExistingPath:
    """A path the tool already makes, by the direct planner's objective (rule 1)."""

    label: str
    """E.g. "straight", "max-legible", "dubious-decoy-G1"."""
    waypoints: np.ndarray
    """Shape (N, 2), [m]."""
    objective: float
    """The strategy's objective of its waypoints, as `scores.evaluate` reports it."""
    length_ratio: float
    """L / L_0."""
    feasible: bool
    """Within the length budget (and collision-free): rule 1 compares against it."""


@dataclass(frozen=True)
class DirectLog:
    """What the callback receives after each generation."""

    generation: int
    """Generations done so far, over all levels, 1-based."""
    control_points: int
    """Interior control points of this level."""
    best: float
    """Best feasible objective so far (-inf if none yet)."""
    feasible: int
    """Feasible candidates in this generation."""


@dataclass(frozen=True)
class DirectResult:
    """Outcome and trace of one direct optimisation."""

    path: np.ndarray
    """Waypoints, shape (N, 2), [m]; q_0 = S and q_{N-1} = G_R exactly."""
    objective: float
    """The strategy's objective of `path` (`objective_name`), as `scores.evaluate` reports."""
    objective_name: str
    """"J_decoy", "J_ambiguous" or "J"."""
    status: Status
    """Whether the search's own path or an existing one was returned."""
    source: str
    """"direct", or the label of the existing path returned."""
    robustness: float
    """Largest change of the objective under the other time laws (rule 3's check; at most
    `ROBUSTNESS` for the search's own path; for a kept existing path a bound that also counts
    running its polyline at uniform time)."""
    length_ratio: float
    """L / L_0 of `path`."""
    trace: np.ndarray
    """Best feasible objective after each generation, shape (generations,)."""
    existing: tuple[ExistingPath, ...]
    """Every existing path it was compared with, in order."""
    elapsed_s: float
    """Wall time of the search (not of planning the existing paths), [s]."""


Violation = Callable[[np.ndarray], np.ndarray]
"""A constraint: paths (K, N, 2) [m] -> violation (K,) >= 0, 0 where satisfied (e.g. the
length of a path inside obstacles)."""


def existing_paths(scenario: Scenario) -> dict[str, np.ndarray]:
    """Every path the tool already makes for the scenario (rule 1): DUBIOUS for every strategy
    and decoy, and the baselines (straight, max-legible, max-decoy), with the scenario's
    settings and seed.

    Returns:
        {label: waypoints (N, 2)}; DUBIOUS labels read "dubious-<strategy>-<decoy>".
    """
    paper = dataclasses.replace(scenario, planner=dataclasses.replace(scenario.planner,
                                                                      method="dubious"))
    paths = {}
    for strategy, decoy in planner.candidates(dataclasses.replace(paper, strategy="auto")):
        label = "dubious-" + strategy + ("" if decoy is None else f"-{decoy}")
        paths[label] = planner.optimise(paper, strategy=strategy, decoy_goal=decoy).path
    for label, found in planner.planned_baselines(paper).items():
        paths[label] = found.waypoints
    return paths


def optimise(scenario: Scenario, *, existing: Mapping[str, np.ndarray] | None = None,
             starts: Sequence[np.ndarray] = (), violation: Violation | None = None,
             callback: Callable[[DirectLog], None] | None = None) -> DirectResult:
    """Maximise the strategy's objective over smooth paths (docs/method.md section 8).

    Args:
        scenario: the problem; its planner settings give the seed, the population
            (`rollouts`), the length budget and a cap on the generations (`iterations`).
        existing: the paths to beat (rule 1), {label: (N, 2)}; None plans them
            (`existing_paths`: several DUBIOUS optimisations).
        starts: more starting paths (N', 2) from S to G_R, e.g. one per homotopy class around
            obstacles: each seeds its own coarse search.
        violation: a further constraint on the waypoints, e.g. collision with obstacles.
        callback: called with a `DirectLog` after every generation.

    Returns:
        The path, its objective, status, robustness, trace and the existing paths compared.

    Raises:
        ScenarioError: no candidate and no existing path meets the constraints (possible only
            through `violation`: the straight line always fits the budget).
    """
    if existing is None:
        existing = existing_paths(scenario)
    began = time.perf_counter()
    problem = _Problem(scenario, violation)
    rng = np.random.default_rng(scenario.planner.seed)
    compared = problem.existing(existing)
    seeds = [p.waypoints for p in compared] + [np.asarray(p, dtype=float) for p in starts]
    searches = [seeds] + [[np.asarray(p, dtype=float)] for p in starts]
    trace: list[float] = []
    best: tuple[float, np.ndarray, float] | None = None
    for group in searches:
        found = _search(problem, group, rng, trace, callback)
        if found is not None and (best is None or found[0] > best[0]):
            best = found
    feasible = [p for p in compared if p.feasible]
    champion = max(feasible, key=lambda p: p.objective) if feasible else None
    if best is None or (champion is not None and champion.objective > best[0]):
        if champion is None:
            raise ScenarioError(f"{scenario.name}: the direct planner found no path within "
                                f"planner.max_length_ratio = {problem.budget} that meets "
                                "its constraints")
        path, source, status = champion.waypoints, champion.label, Status.KEPT_EXISTING
        robustness = problem.robustness(path)
    else:
        path, source, status, robustness = best[1], "direct", Status.IMPROVED, best[2]
    value, ratio = problem.objective(path[None])
    return DirectResult(path=path, objective=float(value[0]), objective_name=problem.name,
                        status=status, source=source, robustness=robustness,
                        length_ratio=float(ratio[0]), trace=np.array(trace),
                        existing=tuple(compared), elapsed_s=time.perf_counter() - began)


def plan(scenario: Scenario, *, existing: Mapping[str, np.ndarray] | None = None
         ) -> planner.Plan:
    """`optimise`, as the `planner.Plan` every command handles (label "direct")."""
    began = time.perf_counter()
    found = optimise(scenario, existing=existing)
    return planner.Plan(label="direct", waypoints=found.path, strategy=scenario.strategy,
                        decoy_goal=scenario.decoy_goal, result=None,
                        elapsed_s=time.perf_counter() - began)


class _Problem:
    """The scenario as the search sees it: frame, time laws, objective and constraints."""

    def __init__(self, scenario: Scenario, violation: Violation | None) -> None:
        self.scenario = scenario
        self.name = OBJECTIVE_OF_STRATEGY[scenario.strategy]
        self.frame = curves.frame(scenario.start, scenario.goal_position, scenario.bounds)
        self.n_waypoints = scenario.planner.waypoints
        self.budget = scenario.planner.max_length_ratio
        self.violation = violation
        # On a schedule (docs/method.md section 10) the robot must drive the curve in T: a
        # curve whose speed profile takes longer would slip.
        self.duration = (scenario.duration if scenario.moving_observers
                         and scenario.duration is not None else None)

    def objective(self, paths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The strategy's objective and the length ratio of paths (K, N, 2)."""
        e = scores.evaluate(self.scenario, paths)
        return e.objectives.of_strategy(self.scenario.strategy), e.length_ratio

    def constraint(self, paths: np.ndarray, ratio: np.ndarray) -> np.ndarray:
        """Violation of the budget and the hook, (K,) >= 0."""
        out = np.maximum(ratio - self.budget, 0.0)
        if self.violation is not None:
            out = out + np.asarray(self.violation(paths), dtype=float)
        return out

    def assess(self, coordinates: np.ndarray, wanted: int
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Waypoints (K, N, 2), objective (K,), violation (K,) and spread under the other time
        laws (K,) of candidate curves (K, C, 2).

        The other time laws are scored only for the best candidates by their own objective,
        in that order, until `wanted` of them are feasible: the best `wanted` feasible
        candidates are then exactly those of a full assessment. A feasible candidate left
        unassessed has an infinite spread.
        """
        n, limits = self.n_waypoints, self.scenario.robot
        dense = curves.curves(self.frame, coordinates, SAMPLES_PER_WAYPOINT * n)
        timed, durations, deviation = pacing.uniform_time_waypoints(dense, limits, n,
                                                                    laws=TIME_LAWS[:1])
        # On the chords of a curve inside E, and exactly inside despite rounding.
        bounds = self.scenario.bounds
        waypoints = np.clip(timed[0], bounds[:2], bounds[2:])
        value, ratio = self.objective(waypoints)
        violation = self.constraint(waypoints, ratio)
        if self.duration is not None:
            violation = violation + np.maximum(durations - self.duration, 0.0)
        # Unassessed: a candidate infeasible anyway ranks by its other violations, a feasible
        # one below every assessed one.
        spread = np.where(violation <= 0.0, np.inf, 0.0)
        order = np.argsort(-value, kind="stable")
        order = order[violation[order] <= 0.0]
        found = 0
        for begin in range(0, len(order), max(wanted, 1)):
            if found >= wanted:
                break
            chunk = order[begin:begin + max(wanted, 1)]
            spread[chunk] = self.spread(dense[chunk], waypoints[chunk], deviation[chunk],
                                        value[chunk])
            found += int((spread[chunk] <= ROBUSTNESS).sum())
        return waypoints, value, violation + np.maximum(spread - ROBUSTNESS, 0.0), spread

    def spread(self, dense: np.ndarray, waypoints: np.ndarray, deviation: np.ndarray,
               value: np.ndarray) -> np.ndarray:
        """Largest change of the objective `value` (K,) of curves (K, M, 2), whose uniform-time
        waypoints are `waypoints`, under the other time laws, (K,)."""
        n, limits = self.n_waypoints, self.scenario.robot
        timed, _, _ = pacing.uniform_time_waypoints(dense, limits, n, laws=TIME_LAWS[1:])
        laws = [*timed, pacing.arc_length_waypoints(dense, n),
                pacing.executed_samples(waypoints, deviation, limits),
                *_sideways(waypoints, LATERAL_MARGIN)]
        others, _ = self.objective(np.concatenate(laws))
        return np.abs(others.reshape(len(laws), len(value)) - value).max(axis=0)

    def existing(self, paths: Mapping[str, np.ndarray]) -> list[ExistingPath]:
        """Each existing path scored by the objective, with its feasibility."""
        out = []
        for label, path in paths.items():
            path = np.asarray(path, dtype=float)
            value, ratio = self.objective(path[None])
            feasible = self.constraint(path[None], ratio)[0] <= 0.0
            if self.duration is not None:  # it must keep the schedule too
                dt = self.duration / (self.n_waypoints - 1)
                feasible = feasible and planner.schedule_feasible(path, dt, self.scenario.robot)
            out.append(ExistingPath(label, path, float(value[0]), float(ratio[0]),
                                    bool(feasible)))
        return out

    def robustness(self, path: np.ndarray) -> float:
        """A bound on how much a path's objective moves when the robot runs along its
        polyline: |uniform time - its own waypoints| + the spread under the other time laws."""
        value, _ = self.objective(path[None])
        dense = _polyline_samples(path, SAMPLES_PER_WAYPOINT)[None]
        timed, _, deviation = pacing.uniform_time_waypoints(dense, self.scenario.robot,
                                                            self.n_waypoints, laws=TIME_LAWS[:1])
        own, _ = self.objective(timed[0])
        laws = self.spread(dense, timed[0], deviation, own)
        return float(abs(own[0] - value[0]) + laws[0])


def _sideways(paths: np.ndarray, distance: float) -> tuple[np.ndarray, np.ndarray]:
    """Paths (K, N, 2) with every interior waypoint moved `distance` [m] to the left and to
    the right of the path (along the normal of the chord between its neighbours)."""
    tangent = paths[:, 2:] - paths[:, :-2]
    norm = np.sqrt((tangent**2).sum(axis=-1, keepdims=True))
    normal = np.stack([-tangent[..., 1], tangent[..., 0]], axis=-1) / np.maximum(norm, 1e-12)
    left, right = paths.copy(), paths.copy()
    left[:, 1:-1] += distance * normal
    right[:, 1:-1] -= distance * normal
    return left, right


def _polyline_samples(path: np.ndarray, per_chord: int) -> np.ndarray:
    """The polyline of `path` (N, 2) with `per_chord` evenly spaced samples per chord,
    shape ((N - 1) * per_chord + 1, 2)."""
    s = np.linspace(0.0, 1.0, per_chord + 1)[:-1, None]
    inner = (path[:-1, None] * (1 - s) + path[1:, None] * s).reshape(-1, 2)
    return np.vstack([inner, path[-1:]])


def _rank(value: np.ndarray, violation: np.ndarray) -> np.ndarray:
    """Feasible candidates by objective, then infeasible ones by violation (objectives are
    >= 0, so -1 - violation ranks below every feasible one)."""
    return np.where(violation <= 0.0, value, -1.0 - violation)


def _search(problem: _Problem, seeds: list[np.ndarray], rng: np.random.Generator,
            trace: list[float], callback: Callable[[DirectLog], None] | None
            ) -> tuple[float, np.ndarray, float] | None:
    """The coarse-to-fine cross-entropy search from seed paths: the best feasible objective,
    its waypoints and its spread under the other time laws; None if nothing was feasible."""
    population = problem.scenario.planner.rollouts
    cap = problem.scenario.planner.iterations
    n_elite = max(2, int(ELITE_SHARE * population))
    best_x: np.ndarray | None = None
    best_key, best = -np.inf, None
    for n_control, generations, sigma in LEVELS:
        candidates = np.array([curves.fit(problem.frame, p, n_control) for p in seeds])
        if best_x is not None:
            candidates = np.concatenate([curves.refine(problem.frame, best_x, n_control)[None],
                                         candidates])
        waypoints, value, violation, laws = problem.assess(candidates, n_elite)
        key = _rank(value, violation)
        i = int(np.argmax(key))
        mean, spread = candidates[i], np.full(candidates[i].shape, sigma)
        level_x, level_key = candidates[i], key[i]
        if key[i] > best_key and violation[i] <= 0.0:
            best_key, best = key[i], (float(value[i]), waypoints[i], float(laws[i]))
        for _ in range(generations):
            if len(trace) >= cap:
                break
            x = mean + spread * rng.standard_normal((population, *mean.shape))
            x[0] = level_x  # the best so far stays in: the level never loses it
            waypoints, value, violation, laws = problem.assess(x, n_elite)
            key = _rank(value, violation)
            order = np.argsort(-key, kind="stable")
            top = order[0]
            if key[top] > level_key:
                level_x, level_key = x[top], key[top]
            if violation[top] <= 0.0 and key[top] > best_key:
                best_key, best = key[top], (float(value[top]), waypoints[top], float(laws[top]))
            elite = x[order[:n_elite]]
            mean = SMOOTHING * elite.mean(axis=0) + (1 - SMOOTHING) * mean
            spread = SMOOTHING * elite.std(axis=0) + (1 - SMOOTHING) * spread
            trace.append(-np.inf if best is None else best[0])
            if callback is not None:
                callback(DirectLog(len(trace), n_control, trace[-1],
                                   int((violation <= 0.0).sum())))
        best_x = level_x
    return best


# ----------------------------------------------------------------------------------------------
# Replanning in the closed loop (docs/method.md section 10)

REPLAN_GENERATIONS = 8
"""Generations of a replan's cross-entropy search (each scores `rollouts` whole paths)."""
REPLAN_SHRINK = 0.7
"""A replan's sampling spread is multiplied by this after every generation."""


@dataclass(frozen=True)
class DirectReplan:
    """Outcome of one `replan`."""

    path: np.ndarray
    """Waypoints, shape (N, 2), [m]: the warm start's 0..m and last waypoint, bit for bit."""
    objective: float
    """The strategy's objective of `path` on the scenario as known at planning time."""
    improved: bool
    """False when no candidate beat the warm start (then `path` is the warm start)."""


def replan(scenario: Scenario, warm: np.ndarray, *, fixed: int, rng: np.random.Generator,
           generations: int = REPLAN_GENERATIONS) -> DirectReplan:
    """Re-optimise the remainder of a plan by the strategy's objective (docs/method.md sections
    8, 10): a cross-entropy search over smooth displacements of waypoints m+1..N-2 from the
    warm start, each candidate scored as a whole path (`scores.evaluate`: what each observer
    has already seen counts).

    The displacements are STOMP's noise on the free block, conditioned on the fixed prefix
    (`stomp.smoothing_matrices(N - m)`), scaled so that a free waypoint moves at most as much
    as the whole plan's noise moves it; the spread shrinks by `REPLAN_SHRINK` per generation.
    A candidate is feasible inside E, within the length budget, collision-free around
    obstacles (with `free_space.EXECUTION_MARGIN`) and, on a schedule, drivable on time
    (`planner.schedule_feasible`). Never worse than the warm start when that is feasible.

    Args:
        scenario: as known at planning time (`planner.known_scenario`).
        warm: shape (N, 2), [m]: the previous plan with the executed prefix.
        fixed: m, the last fixed waypoint, in [0, N - 3].
        rng: the replan's generator.
        generations: the search's generations.
    """
    warm = np.asarray(warm, dtype=float)
    n_waypoints = len(warm)
    if not 0 <= fixed <= n_waypoints - 3:
        raise ValueError(f"fixed = {fixed}: must be in [0, {n_waypoints - 3}]")
    problem = _Problem(scenario, None)
    free = slice(fixed + 1, n_waypoints - 1)
    factor = stomp.smoothing_matrices(n_waypoints - fixed).noise_factor  # (n_f, n_f)
    # The block's noise scaled as planner.replan scales it: its largest standard deviation is
    # the largest the whole plan's noise gives those waypoints.
    whole = float(np.diag(stomp.smoothing_matrices(n_waypoints).R_inv)[fixed:].max())
    block = float(np.sqrt((factor**2).sum(axis=1)).max())
    scale = np.sqrt(whole / scenario.planner.noise_divisor) / block
    feasible = _replan_feasibility(scenario, fixed)
    bounds = scenario.bounds
    population = scenario.planner.rollouts
    n_elite = max(2, int(ELITE_SHARE * population))

    def assess(paths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        value, ratio = problem.objective(paths)
        violation = problem.constraint(paths, ratio) + feasible(paths)
        return value, violation

    value, violation = assess(warm[None])
    best_path, best_value = warm, (float(value[0]) if violation[0] <= 0.0 else -np.inf)
    mean = warm[free].copy()
    spread = scale
    for _ in range(generations):
        z = rng.standard_normal((population, 2, factor.shape[0]))
        displacement = np.einsum("ij,kdj->kid", factor, z) * spread  # (K, n_f, 2)
        paths = np.broadcast_to(warm, (population, *warm.shape)).copy()
        paths[:, free] = np.clip(mean + displacement, bounds[:2], bounds[2:])
        paths[0, free] = mean  # the mean itself competes
        value, violation = assess(paths)
        key = _rank(value, violation)
        order = np.argsort(-key, kind="stable")
        top = order[0]
        if violation[top] <= 0.0 and value[top] > best_value:
            best_path, best_value = paths[top].copy(), float(value[top])
        mean = SMOOTHING * paths[order[:n_elite], free].mean(axis=0) + (1 - SMOOTHING) * mean
        spread *= REPLAN_SHRINK
    improved = best_path is not warm
    if not improved:
        value, _ = problem.objective(warm[None])
        best_value = float(value[0])
    return DirectReplan(path=best_path, objective=best_value, improved=improved)


def _replan_feasibility(scenario: Scenario, fixed: int) -> Callable[[np.ndarray], np.ndarray]:
    """The violations of a replan's candidates (K, N, 2) beyond the budget, (K,) >= 0: the
    shortfall of clearance around obstacles and, on a schedule, what the path asks beyond the
    robot's limits (`planner.schedule_cost`), from waypoint `fixed` on."""
    space = free_space.free_space(scenario) if scenario.obstacles else None
    on_schedule = scenario.moving_observers and scenario.duration is not None
    dt = float(scenario.duration or 0.0) / (scenario.planner.waypoints - 1)

    def violation(paths: np.ndarray) -> np.ndarray:
        out = np.zeros(len(paths))
        if space is not None:
            need = space.radius + free_space.EXECUTION_MARGIN
            for k, path in enumerate(paths):
                room = free_space.segment_clearances(space, path[fixed:]).min()
                out[k] += max(need - room, 0.0)
        if on_schedule:
            out += planner.schedule_cost(paths, dt, scenario.robot, junction=fixed,
                                         shares=planner.SCHEDULE_FEASIBLE_SHARES).sum(axis=1)
        return out

    return violation

