"""The direct planner: the strategy's own objective, maximised over smooth paths as they will
be executed (docs/method.md section 8).

DUBIOUS minimises a per-waypoint proxy; this planner maximises what the user asked for
(decoy -> J_decoy, ambiguous -> J_ambiguous, auto -> J), scored by `scores.evaluate` exactly
as every report scores a plan. The search is a cross-entropy method over the interior control
points of a clamped cubic B-spline from S to G_R (`curves`), coarse to fine (6, then 12, then
24 control points), from the straight line (around obstacles: the shortest path, and one more
search from each homotopy class of `homotopy.homotopy_starts`). Each candidate curve becomes N
waypoints where the robot will be at uniform times (`pacing`), so that a plan cannot gain by
bunching waypoints where an observer looks. Its rules:

1. never worse, by its objective, than any path the tool already makes that fits the length
   budget: the straight (or shortest) path, DUBIOUS for every strategy and decoy, max-legible,
   max-decoy (`decide` returns the best of them if the search does not beat it);
2. randomness only from `numpy.random.default_rng(seed)`: the same input gives the same path.
   The search does not depend on the existing paths, so they can be planned meanwhile in
   another process (`run` does) and the plan is the same;
3. what it gains survives execution: a candidate is feasible only if its objective moves by at
   most `ROBUSTNESS` when the same curve is executed with other time laws (a quarter or half
   a step early or late, much slower in turns as the stops the timing stage adds make it, at
   constant speed, and with those stops emulated), besides lying inside E, within the length
   budget and, around obstacles, collision-free with `free_space.EXECUTION_MARGIN` (and any
   further `violation` hook).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from dubious_sim.errors import ScenarioError
from dubious_sim.observers import outcomes, scores
from dubious_sim.planning import curves, global_search, pacing, planner, protocol, robust
from dubious_sim.world import free_space, homotopy, precomputed, shortest_paths
from dubious_sim.world.precomputed import WorldData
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
EXECUTION_TOLERANCE = 0.05
"""Rule 3 as the reports check it: the executed objective within this of the planned one
(`ROBUSTNESS` is what the search asks of its own candidates, with margin)."""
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
    shortfall: float = 0.0
    """How far its outcomes fall short (`outcomes.Margins.shortfall`; 0: they hold, or the
    planner does not require them)."""


@dataclass(frozen=True)
class DirectLog:
    """What the callback receives after each generation."""

    generation: int
    """Generations done so far, over all levels and searches, 1-based."""
    control_points: int
    """Interior control points of this level."""
    best: float
    """Best feasible objective so far (-inf if none yet)."""
    feasible: int
    """Feasible candidates in this generation."""
    path: np.ndarray | None = None
    """The best feasible waypoints so far, shape (N, 2), [m]; None if none yet."""


@dataclass(frozen=True)
class Search:
    """The search alone (`search`), before rule 1 compares it with the existing paths."""

    path: np.ndarray | None
    """Its best feasible waypoints, shape (N, 2), [m]; None if no candidate was feasible."""
    objective: float
    """The strategy's objective of `path` (-inf if None)."""
    robustness: float
    """Largest change of that objective under the other time laws (<= `ROBUSTNESS`)."""
    start: str
    """The starting path the best search began from: "straight", "shortest", a homotopy
    class such as "wall:left", or "start-<k>" for the k-th extra start given."""
    trace: np.ndarray
    """Best feasible objective after each generation, shape (generations,)."""
    elapsed_s: float
    """Wall time of the search, [s]."""
    shortfall: float = 0.0
    """How far the outcomes of `path` fall short (0: they hold or are not required)."""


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
    start: str = "straight"
    """The starting path of the search's best (see `Search.start`)."""
    shortfall: float = 0.0
    """How far the outcomes of `path` fall short (0: they hold, or `require_outcomes` is
    off); > 0: no path found within the budget meets them, and `path` maximises their margin
    first (docs/method.md section 16)."""


Violation = Callable[[np.ndarray], np.ndarray]
"""A constraint: paths (K, N, 2) [m] -> violation (K,) >= 0, 0 where satisfied (e.g. the
length of a path inside obstacles)."""


def existing_plans(scenario: Scenario, *, part: tuple[int, int] = (0, 1),
                   after_first: Callable[[], None] | None = None) -> dict[str, planner.Plan]:
    """Every path the tool already makes for the scenario (rule 1), as plans: DUBIOUS for
    every strategy and decoy, and the baselines (straight or shortest, max-legible,
    max-decoy), with the scenario's settings and seed. The baselines are those `run` shows.

    Args:
        scenario: the problem.
        part: (k, m): only the k-th of every m of them, in order, so that m processes can
            share the work (each plan seeds its own generator: the paths are the same).
        after_first: called once the first of them is planned.

    Returns:
        {label: Plan} in `existing_labels` order; DUBIOUS labels read
        "dubious-<strategy>-<decoy>", baselines keep theirs.
    """
    return protocol.existing_plans(existing_jobs(scenario), part=part, after_first=after_first)


def existing_labels(scenario: Scenario) -> list[str]:
    """The labels of `existing_plans`, in order: DUBIOUS for every strategy and decoy (as
    "auto" tries them), then the baselines (one undefined for the scenario, max-decoy
    without a decoy, is left out of the plans)."""
    return [label for label, _ in existing_jobs(scenario)]


def existing_jobs(scenario: Scenario, *, world: WorldData | None = None
                  ) -> list[tuple[str, Callable[[], planner.Plan | None]]]:
    """(label, how to plan it) of every existing path, in order; `world`: the scenario's
    record (default: the store's)."""
    world = precomputed.given(scenario, world)

    def dubious(strategy: str, decoy: str | None) -> planner.Plan:
        began = time.perf_counter()
        found = planner.search(scenario, strategy=strategy, decoy_goal=decoy, world=world)
        return planner.Plan(label="dubious", waypoints=found.waypoints, strategy=strategy,
                            decoy_goal=decoy, result=found.result,
                            elapsed_s=time.perf_counter() - began, status=found.status,
                            iteration=found.iteration)

    pairs = planner.candidates(dataclasses.replace(scenario, strategy="auto"))
    jobs: list[tuple[str, Callable[[], planner.Plan | None]]] = [
        (dubious_label(*pair), functools.partial(dubious, *pair)) for pair in pairs]
    jobs += [(label, functools.partial(planner.baseline, scenario, label, world=world))
             for label in planner.baseline_labels(scenario)]
    return jobs


def dubious_label(strategy: str, decoy: str | None) -> str:
    """The label of an existing DUBIOUS path, "dubious-<strategy>-<decoy>"."""
    return "dubious-" + strategy + ("" if decoy is None else f"-{decoy}")


def existing_paths(scenario: Scenario) -> dict[str, np.ndarray]:
    """The waypoints of `existing_plans`, {label: (N, 2)}."""
    return {label: p.waypoints for label, p in existing_plans(scenario).items()}


def dubious_of(scenario: Scenario, plans: Mapping[str, planner.Plan]) -> planner.Plan:
    """The plan DUBIOUS makes for the scenario's own strategy, picked from `existing_plans`:
    its strategy and decoy, or for "auto" the candidate of highest J (the first on a tie), as
    `planner.plan` keeps it. Bit for bit the same path."""
    pairs = planner.candidates(scenario)
    if scenario.strategy != "auto":
        return plans[dubious_label(*pairs[0])]
    found = [plans[dubious_label(*pair)] for pair in pairs]
    best, tried = planner.best_candidate(scenario, [(*pair, p.waypoints)
                                                    for pair, p in zip(pairs, found, strict=True)])
    return dataclasses.replace(found[best], candidates=tried,
                               elapsed_s=sum(p.elapsed_s for p in found))


def search(scenario: Scenario, *, starts: Sequence[np.ndarray] = (),
           violation: Violation | None = None,
           callback: Callable[[DirectLog], None] | None = None,
           rng: np.random.Generator | None = None, world: WorldData | None = None) -> Search:
    """The coarse-to-fine cross-entropy search alone (rules 2 and 3; rule 1 is `decide`'s).

    One search from the straight line (around obstacles: the shortest path), then one from
    each other homotopy class of `homotopy.homotopy_starts`, from each distinct route of the
    global search (`global_search.starts`: hidden, through a friend's view) and from each
    extra start; the best feasible result wins (outcomes met first, then the objective; the
    first on a tie). It depends only on the scenario, its seed
    and the arguments, not on the existing paths.

    Args:
        scenario: the problem; its planner settings give the seed, the population
            (`rollouts`), the length budget and a cap on the generations (`iterations`).
        starts: more starting paths (N', 2) from S to G_R: each seeds its own search.
        violation: a further constraint on the waypoints (collision with the obstacles is
            always one).
        callback: called with a `DirectLog` after every generation.
        rng: the search's generator; None: `numpy.random.default_rng(planner.seed)`.
        world: the scenario's record (default: the store's).
    """
    began = time.perf_counter()
    world = precomputed.given(scenario, world)
    problem = _Problem(scenario, violation, world)
    rng = np.random.default_rng(scenario.planner.seed) if rng is None else rng
    trace: list[float] = []
    best: _Best | None = None
    label = "straight"
    tracker = _Tracker(trace, callback)
    extra = detours(scenario)
    local = starting_paths(scenario, world=world)
    for k, (name, path) in enumerate([*local, *global_search.starts(
            scenario, [p for _, p in local], world=world),
                                      *((f"start-{k}", np.asarray(p, dtype=float))
                                        for k, p in enumerate(starts))]):
        # The detours widen the first search's first generation only.
        found = _search(problem, [path, *extra] if k == 0 else [path], rng, tracker)
        if found is not None and (best is None or found.key > best.key):
            best, label = found, name
    if best is None:
        return Search(None, -np.inf, np.inf, label, np.array(trace),
                      time.perf_counter() - began)
    return Search(best.path, best.value, best.spread, label, np.array(trace),
                  time.perf_counter() - began, shortfall=best.shortfall)


def starting_paths(scenario: Scenario, *, world: WorldData | None = None
                   ) -> list[tuple[str, np.ndarray]]:
    """Where the searches start: the straight line; around obstacles the shortest path and
    one path in each other homotopy class (`homotopy.homotopy_starts`)."""
    if not scenario.obstacles:
        return [("straight", planner.straight_line(scenario.start, scenario.goal_position,
                                                   scenario.planner.waypoints))]
    return [(s.label, s.waypoints) for s in homotopy.homotopy_starts(scenario, world=world)]


VIA_SHARE = 0.4
"""A detour towards a goal other than G_R passes this share of the way from S to it."""
AROUND_MARGIN = 0.05
"""A detour past a region passes this far outside it, [L_0]."""
VIA_BUDGET = 0.95
"""A detour is pulled towards the straight line until its length is at most this share of
the length budget."""


def detours(scenario: Scenario) -> list[np.ndarray]:
    """Extra members of the first generation (docs/method.md section 8): the polyline S -> p
    -> G_R for p the middle of each observer's region (a sensor: half its range ahead), just
    past either side of each region, and part of the way to each goal other than G_R, pulled
    towards the straight line until it fits the length budget. They only widen the search's
    first look: a local search from the straight line does not find a region 3 m away (where
    an observer may be deceived or reassured), nor the way round one (where it sees nothing).
    Shape (N, 2) each, [m]."""
    start = np.asarray(scenario.start, dtype=float)
    goal = scenario.goal_position
    f = curves.frame(start, goal, scenario.bounds)
    points = []
    for o in scenario.observers:
        if o.sensor is not None:
            position, heading = o.sensor.poses(np.zeros(1))
            points.append(position[0] + 0.5 * o.sensor.range
                          * np.array([np.cos(heading[0]), np.sin(heading[0])]))
            continue
        region = o.region_array
        points.append(region.mean(axis=0))
        # Past either side of the region, seen from S towards G_R: the way to stay unseen.
        along, across = ((region - start) @ f.axes.T / f.scale).T
        x = float(np.clip(along.mean(), 0.0, 1.0))
        for y in (across.min() - AROUND_MARGIN, across.max() + AROUND_MARGIN):
            points.append(start + f.scale * (np.array([x, y]) @ f.axes))
    points += [start + VIA_SHARE * (np.asarray(g.position, dtype=float) - start)
               for g in scenario.goals if g.name != scenario.true_goal]
    bounds = np.asarray(scenario.bounds, dtype=float)
    budget = VIA_BUDGET * scenario.planner.max_length_ratio * float(np.hypot(*(goal - start)))
    middle = 0.5 * (start + goal)
    out = []
    for p in points:
        p = np.clip(p, bounds[:2], bounds[2:])
        for _ in range(50):  # shrink the detour until it fits
            length = float(np.hypot(*(p - start)) + np.hypot(*(goal - p)))
            if length <= budget:
                break
            p = middle + 0.9 * (p - middle)
        out.append(shortest_paths.resample(np.array([start, p, goal]),
                                           scenario.planner.waypoints))
    return out


def decide(scenario: Scenario, found: Search, existing: Mapping[str, np.ndarray], *,
           violation: Violation | None = None, world: WorldData | None = None) -> DirectResult:
    """Rule 1: the search's path, unless an existing path within the budget (and the
    constraints) has a higher objective; then that one (`Status.KEPT_EXISTING`). `world`: the
    scenario's record (default: the store's).

    Raises:
        ScenarioError: neither the search nor any existing path meets the constraints
            (possible only around obstacles or through `violation`: the straight line always
            fits the budget).
    """
    problem = _Problem(scenario, violation, world)
    compared = problem.existing(existing)
    feasible = [p for p in compared if p.feasible]
    champion = max(feasible, key=lambda p: _key(p.objective, p.shortfall)) if feasible else None
    if found.path is None or (champion is not None and _key(champion.objective,
                                                            champion.shortfall)
                              > _key(found.objective, found.shortfall)):
        if champion is None:
            raise ScenarioError(f"{scenario.name}: the direct planner found no path within "
                                f"planner.max_length_ratio = {problem.budget} that meets "
                                "its constraints")
        path, source, status = champion.waypoints, champion.label, Status.KEPT_EXISTING
        robustness = problem.robustness(path)
    else:
        path, source, status, robustness = found.path, "direct", Status.IMPROVED, \
            found.robustness
    value, ratio, shortfall = problem.scored(path[None])
    return DirectResult(path=path, objective=float(value[0]), objective_name=problem.name,
                        status=status, source=source, robustness=robustness,
                        length_ratio=float(ratio[0]), trace=found.trace,
                        existing=tuple(compared), elapsed_s=found.elapsed_s, start=found.start,
                        shortfall=float(shortfall[0]))


def optimise(scenario: Scenario, *, existing: Mapping[str, np.ndarray] | None = None,
             starts: Sequence[np.ndarray] = (), violation: Violation | None = None,
             callback: Callable[[DirectLog], None] | None = None) -> DirectResult:
    """Maximise the strategy's objective over smooth paths (docs/method.md section 8):
    `search`, then `decide` against the existing paths.

    Args:
        scenario: the problem (see `search`).
        existing: the paths to beat (rule 1), {label: (N, 2)}; None plans them
            (`existing_paths`: several DUBIOUS optimisations).
        starts: more starting paths (N', 2) from S to G_R: each seeds its own search.
        violation: a further constraint on the waypoints (collision is always one).
        callback: called with a `DirectLog` after every generation.

    Returns:
        The path, its objective, status, robustness, trace and the existing paths compared.

    Raises:
        ScenarioError: no candidate and no existing path meets the constraints.
    """
    found = search(scenario, starts=starts, violation=violation, callback=callback)
    if existing is None:
        existing = existing_paths(scenario)
    return decide(scenario, found, existing, violation=violation)


def as_plan(scenario: Scenario, found: DirectResult, *, elapsed_s: float) -> planner.Plan:
    """A direct result as the `planner.Plan` every command handles (label "direct"; the
    strategy is the scenario's, "auto" included: the direct planner maximises J for it)."""
    return planner.Plan(label="direct", waypoints=found.path, strategy=scenario.strategy,
                        decoy_goal=scenario.decoy_goal, result=None, elapsed_s=elapsed_s)


def collision_violation(scenario: Scenario, world: WorldData | None = None
                        ) -> Violation | None:
    """How far each segment of paths (K, N, 2) falls short of the room
    `free_space.collision_free` asks with `free_space.EXECUTION_MARGIN`, summed, (K,) [m]:
    0 exactly for a collision-free path. None without obstacles. `world`: the scenario's
    record (default: the store's)."""
    if not scenario.obstacles:
        return None
    space = precomputed.given(scenario, world).space
    ends = np.array([scenario.start, scenario.goal_position], dtype=float)
    n = scenario.planner.waypoints
    line = np.linspace(0.0, 1.0, n)[:, None] * (ends[1] - ends[0]) + ends[0]
    # The room depends only on the endpoints, which every path shares.
    need = free_space.required_clearance(space, line, free_space.EXECUTION_MARGIN)

    def collides(paths: np.ndarray) -> np.ndarray:
        room = free_space.segment_clearances(space, paths)
        return np.maximum(need - room, 0.0).sum(axis=-1)

    return collides


class _Tracker:
    """The trace and the callback of every search of one plan."""

    def __init__(self, trace: list[float], callback: Callable[[DirectLog], None] | None
                 ) -> None:
        self.trace, self.callback = trace, callback
        self.best, self.key = -np.inf, -np.inf
        self.path: np.ndarray | None = None

    def log(self, control_points: int, best: _Best | None, feasible: int) -> None:
        if best is not None and (self.path is None or best.key > self.key):
            self.best, self.path, self.key = best.value, best.path, best.key
        self.trace.append(self.best)
        if self.callback is not None:
            self.callback(DirectLog(len(self.trace), control_points, self.best, feasible,
                                    self.path))


class _Problem:
    """The scenario as the search sees it: frame, time laws, objective and constraints."""

    def __init__(self, scenario: Scenario, violation: Violation | None,
                 world: WorldData | None = None) -> None:
        self.scenario = scenario
        self.name = robust.objective_label(scenario)
        self.frame = curves.frame(scenario.start, scenario.goal_position, scenario.bounds)
        self.n_waypoints = scenario.planner.waypoints
        self.budget = scenario.planner.max_length_ratio
        self.violation = violation
        self.world = world
        self.collision = collision_violation(scenario, world)
        self.require_outcomes = scenario.planner.require_outcomes
        # On a schedule (docs/method.md section 10) the robot must drive the curve in T: a
        # curve whose speed profile takes longer would slip.
        self.duration = scenario.duration if scenario.on_schedule else None

    def objective(self, paths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The strategy's objective (robust over `[planner] observer_models` when given) and
        the length ratio of paths (K, N, 2)."""
        value, ratio, _ = self.scored(paths)
        return value, ratio

    def scored(self, paths: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The objective (as `objective`), the length ratio and the outcomes' shortfall
        (`outcome_shortfall`; under the observers' own models, with `[planner]
        observer_models` under the first of them) of paths (K, N, 2), each (K,)."""
        value, e = robust.planning_objective(self.scenario, paths, world=self.world)
        return (value, e.length_ratio,
                outcome_shortfall(self.scenario, e, required=self.require_outcomes))

    def constraint(self, paths: np.ndarray, ratio: np.ndarray) -> np.ndarray:
        """Violation of the budget, of the room around obstacles and of the hook, (K,) >= 0."""
        out = np.maximum(ratio - self.budget, 0.0)
        if self.collision is not None:
            out = out + self.collision(paths)
        if self.violation is not None:
            out = out + np.asarray(self.violation(paths), dtype=float)
        return out

    def assess(self, coordinates: np.ndarray, wanted: int
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Waypoints (K, N, 2), objective (K,), violation (K,), spread under the other time
        laws (K,) and the outcomes' shortfall (K,) of candidate curves (K, C, 2).

        The other time laws are scored only for the best candidates by their own rank
        (outcomes met first, then the objective), in that order, until `wanted` of them are
        feasible: the best `wanted` feasible candidates are then exactly those of a full
        assessment. A feasible candidate left unassessed has an infinite spread.
        """
        n, limits = self.n_waypoints, self.scenario.robot
        dense = curves.curves(self.frame, coordinates, SAMPLES_PER_WAYPOINT * n)
        timed, durations, deviation = pacing.uniform_time_waypoints(dense, limits, n,
                                                                    laws=TIME_LAWS[:1])
        # On the chords of a curve inside E, and exactly inside despite rounding.
        bounds = self.scenario.bounds
        waypoints = np.clip(timed[0], bounds[:2], bounds[2:])
        value, ratio, shortfall = self.scored(waypoints)
        violation = self.constraint(waypoints, ratio)
        if self.duration is not None:
            violation = violation + np.maximum(durations - self.duration, 0.0)
        # Unassessed: a candidate infeasible anyway ranks by its other violations, a feasible
        # one below every assessed one.
        spread = np.where(violation <= 0.0, np.inf, 0.0)
        order = np.argsort(-_key(value, shortfall), kind="stable")
        order = order[violation[order] <= 0.0]
        found = 0
        for begin in range(0, len(order), max(wanted, 1)):
            if found >= wanted:
                break
            chunk = order[begin:begin + max(wanted, 1)]
            spread[chunk] = self.spread(dense[chunk], waypoints[chunk], deviation[chunk],
                                        value[chunk])
            found += int((spread[chunk] <= ROBUSTNESS).sum())
        return (waypoints, value, violation + np.maximum(spread - ROBUSTNESS, 0.0), spread,
                shortfall)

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
            value, ratio, shortfall = self.scored(path[None])
            feasible = self.constraint(path[None], ratio)[0] <= 0.0
            dt = self.scenario.waypoint_step
            if dt is not None:  # it must keep the schedule too
                feasible = feasible and planner.schedule_feasible(path, dt, self.scenario.robot)
            out.append(ExistingPath(label, path, float(value[0]), float(ratio[0]),
                                    bool(feasible), float(shortfall[0])))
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


def outcome_shortfall(scenario: Scenario, evaluation: scores.Evaluation, *,
                      required: bool = True) -> np.ndarray:
    """The outcomes as the direct planner's constraint (docs/method.md section 16): how far
    the outcomes of each evaluated path fall short, summed over observers, shape (...) >= 0;
    0 where every one holds, or everywhere when they are not `required`."""
    if not required:
        return np.zeros(np.shape(evaluation.length))
    return outcomes.evaluation_margins(scenario, evaluation).shortfall


OUTCOME_RANK = 1.0e3
"""Ranks below every path whose outcomes hold lie below -1, those outside the constraints
below -`OUTCOME_RANK` (a shortfall is at most 2 per observer, and observers <= 64)."""


def _key(value: np.ndarray | float, shortfall: np.ndarray | float) -> np.ndarray:
    """Paths whose outcomes hold by objective, then the others by their shortfall (objectives
    are >= 0, so -1 - shortfall ranks below every path whose outcomes hold)."""
    return np.where(np.asarray(shortfall) <= 0.0, value, -1.0 - np.asarray(shortfall))


def _rank(value: np.ndarray, violation: np.ndarray,
          shortfall: np.ndarray | None = None) -> np.ndarray:
    """Feasible candidates by `_key` (outcomes, then objective), then infeasible ones by
    violation (below -`OUTCOME_RANK`)."""
    key = value if shortfall is None else _key(value, shortfall)
    return np.where(violation <= 0.0, key, -OUTCOME_RANK - violation)


@dataclass(frozen=True)
class _Best:
    """The best feasible candidate of a search so far."""

    value: float
    path: np.ndarray
    spread: float
    shortfall: float
    key: float


def _search(problem: _Problem, seeds: list[np.ndarray], rng: np.random.Generator,
            tracker: _Tracker) -> _Best | None:
    """The coarse-to-fine cross-entropy search from seed paths: the best feasible candidate
    (its objective, waypoints, spread under the other time laws and outcomes' shortfall);
    None if nothing was feasible."""
    population = problem.scenario.planner.rollouts
    cap = problem.scenario.planner.iterations
    n_elite = max(2, int(ELITE_SHARE * population))
    best_x: np.ndarray | None = None
    best_key: float = -np.inf
    best: _Best | None = None
    for n_control, generations, sigma in LEVELS:
        candidates = np.array([curves.fit(problem.frame, p, n_control) for p in seeds])
        if best_x is not None:
            candidates = np.concatenate([curves.refine(problem.frame, best_x, n_control)[None],
                                         candidates])
        elif len(seeds) > 1:
            # The first look: each seed with neighbours, so that a seed whose own curve just
            # misses a constraint (the time laws' spread, say) still leads the search there.
            around = max(population // len(seeds) - 1, 1)
            noise = sigma * rng.standard_normal((len(seeds), around, *candidates.shape[1:]))
            candidates = np.concatenate([candidates, (candidates[:, None] + noise).reshape(
                -1, *candidates.shape[1:])])
        waypoints, value, violation, laws, short = problem.assess(candidates, n_elite)
        key = _rank(value, violation, short)
        i = int(np.argmax(key))
        mean, spread = candidates[i], np.full(candidates[i].shape, sigma)
        level_x, level_key = candidates[i], key[i]
        if key[i] > best_key and violation[i] <= 0.0:
            best_key = key[i]
            best = _Best(float(value[i]), waypoints[i], float(laws[i]), float(short[i]),
                         float(key[i]))
        for _ in range(generations):
            if len(tracker.trace) >= cap:
                break
            x = mean + spread * rng.standard_normal((population, *mean.shape))
            x[0] = level_x  # the best so far stays in: the level never loses it
            waypoints, value, violation, laws, short = problem.assess(x, n_elite)
            key = _rank(value, violation, short)
            order = np.argsort(-key, kind="stable")
            top = order[0]
            if key[top] > level_key:
                level_x, level_key = x[top], key[top]
            if violation[top] <= 0.0 and key[top] > best_key:
                best_key = key[top]
                best = _Best(float(value[top]), waypoints[top], float(laws[top]),
                             float(short[top]), float(key[top]))
            elite = x[order[:n_elite]]
            mean = SMOOTHING * elite.mean(axis=0) + (1 - SMOOTHING) * mean
            spread = SMOOTHING * elite.std(axis=0) + (1 - SMOOTHING) * spread
            tracker.log(n_control, best, int((violation <= 0.0).sum()))
        best_x = level_x
    return best
