"""DUBIOUS strategies (decoy, ambiguous, auto) and the paper's baselines on STOMP (SPEC 6).

Around obstacles (docs/method.md section 9) STOMP starts from the shortest path in free space,
minimises the DUBIOUS cost plus a collision cost, and the plan is the final path if it is
collision-free, else the best collision-free iterate; the straight-line baseline becomes
`shortest`. Without obstacles every step is the paper's, bit for bit.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from dubious_sim.observers import scores, visibility
from dubious_sim.planning import collision, cost, stomp
from dubious_sim.world import distances, free_space, shortest_paths
from dubious_sim.world.scenario import Observer, Scenario

ALPHA = {"decoy": 1.0, "ambiguous": -1.0}
"""alpha_neg of paper eq. 12 per strategy (SPEC 4)."""

BASELINES = ("straight", "max-legible", "max-decoy")
"""Baselines of a scenario without obstacles (SPEC 6)."""
WORLD_BASELINES = ("shortest", "max-legible", "max-decoy")
"""Baselines around obstacles: the shortest path in free space replaces the straight line."""
FINAL = "final"
"""`Plan.status`: STOMP's final path (collision-free, or there are no obstacles)."""
BEST_ITERATE = "best collision-free iterate"
"""`Plan.status`: the final path collided; the plan is the collision-free iterate of lowest
cost (`Plan.iteration`)."""


@dataclass(frozen=True)
class Candidate:
    """One (strategy, decoy goal) tried by `auto`, with its objective."""

    strategy: str
    """"decoy" or "ambiguous"."""
    decoy_goal: str | None
    """The decoy goal used."""
    objective: float
    """J of the resulting path (SPEC 3)."""


@dataclass(frozen=True)
class Plan:
    """A planned path and how it was made."""

    label: str
    """"dubious" or a baseline name."""
    waypoints: np.ndarray
    """Waypoints, shape (N, 2), [m]; q_0 = S, q_{N-1} = G_R."""
    strategy: str
    """Strategy used: "decoy", "ambiguous", or "straight" / "shortest" for that baseline."""
    decoy_goal: str | None
    """Decoy goal used."""
    result: stomp.StompResult | None
    """STOMP's result and trace; None for the straight line."""
    elapsed_s: float
    """Wall time of planning, [s] (all candidates for auto)."""
    candidates: tuple[Candidate, ...] = ()
    """For strategy "auto": every candidate tried, in order; the kept one has the highest J."""
    status: str = FINAL
    """`FINAL`, or `BEST_ITERATE` when STOMP's final path collided."""
    iteration: int | None = None
    """The STOMP iteration whose path `waypoints` is (0: the initial path); None for a path
    STOMP did not make."""


@dataclass(frozen=True)
class Search:
    """One DUBIOUS optimisation and the collision-free path it yields."""

    result: stomp.StompResult
    """STOMP's result and trace (its final path may collide)."""
    waypoints: np.ndarray
    """The path kept, shape (N, 2), [m]: the final one, or the best collision-free iterate."""
    iteration: int
    """The iteration `waypoints` comes from."""

    @property
    def status(self) -> str:
        """`FINAL` or `BEST_ITERATE`."""
        return FINAL if self.iteration == self.result.iterations else BEST_ITERATE


def optimise(scenario: Scenario, *, strategy: str, decoy_goal: str | None,
             snapshots: Sequence[int] = (),
             callback: Callable[[stomp.IterLog], None] | None = None) -> stomp.StompResult:
    """One DUBIOUS optimisation for a fixed strategy and decoy (SPEC 4, 5).

    Starts from the straight line S -> G_R (the shortest path in free space around
    obstacles); the randomness comes only from `numpy.random.default_rng(scenario.planner.seed)`.
    """
    return search(scenario, strategy=strategy, decoy_goal=decoy_goal, snapshots=snapshots,
                  callback=callback).result


def dubious_cost_function(scenario: Scenario, *, strategy: str, decoy_goal: str | None
                          ) -> Callable[[np.ndarray], np.ndarray]:
    """The per-waypoint DUBIOUS cost STOMP minimises, as a function of paths (K, N, 2) [m]
    -> (K, N): the visibility stage's masks (at the schedule's times when observers move) and
    the goal distances, then the compiled cost (docs/method.md section 5)."""
    target = dataclasses.replace(scenario, decoy_goal=decoy_goal)
    model = cost.cost_model(target, alpha=ALPHA[strategy], normalize=scenario.planner.normalize)
    view = visibility.view_model(target)
    times = visibility.waypoint_times(scenario, scenario.planner.waypoints)

    def dubious(paths: np.ndarray) -> np.ndarray:
        return cost.dubious_cost(model, visibility.model_masks(view, paths, times=times),
                                 distances.goal_sq_distances(target, paths))

    return dubious


def search(scenario: Scenario, *, strategy: str, decoy_goal: str | None,
           snapshots: Sequence[int] = (),
           callback: Callable[[stomp.IterLog], None] | None = None) -> Search:
    """`optimise`, and around obstacles the collision cost and the collision check: the path
    kept is STOMP's final one if it is collision-free (with `free_space.EXECUTION_MARGIN`),
    else the collision-free iterate of lowest cost (docs/method.md section 9)."""
    dubious = dubious_cost_function(scenario, strategy=strategy, decoy_goal=decoy_goal)
    rng = np.random.default_rng(scenario.planner.seed)
    if not scenario.obstacles:
        initial = straight_line(scenario.start, scenario.goal_position,
                                scenario.planner.waypoints)
        result = stomp.optimise(initial, dubious, scenario.planner, rng, bounds=scenario.bounds,
                                snapshots=snapshots, callback=callback)
        return Search(result, result.path, result.iterations)
    space = free_space.free_space(scenario)

    def world_cost(paths: np.ndarray) -> np.ndarray:
        return dubious(paths) + collision.collision_cost(space, paths)

    initial = shortest_paths.initial_path(scenario)
    best = _BestIterate(space, initial, callback)
    result = stomp.optimise(initial, world_cost, scenario.planner, rng, bounds=scenario.bounds,
                            snapshots=snapshots, callback=best.update)
    if free_space.collision_free(space, result.path, margin=free_space.EXECUTION_MARGIN):
        return Search(result, result.path, result.iterations)
    # The initial path is collision-free by construction: there always is a best iterate.
    assert best.path is not None
    return Search(result, best.path, best.iteration)


class _BestIterate:
    """A STOMP callback that keeps the collision-free iterate of lowest cost.

    `IterLog.cost` is the cost of the path before the update, so each call scores the path
    the previous call saw (the initial one first)."""

    def __init__(self, space: free_space.FreeSpace, initial: np.ndarray,
                 callback: Callable[[stomp.IterLog], None] | None) -> None:
        self.space, self.callback = space, callback
        self.previous, self.previous_iteration = initial.copy(), 0
        self.path: np.ndarray | None = None
        self.iteration, self.cost = 0, np.inf

    def update(self, log: stomp.IterLog) -> None:
        if log.cost < self.cost and free_space.collision_free(
                self.space, self.previous, margin=free_space.EXECUTION_MARGIN):
            self.path, self.iteration, self.cost = (self.previous, self.previous_iteration,
                                                    log.cost)
        self.previous, self.previous_iteration = log.path, log.iteration
        if self.callback is not None:
            self.callback(log)


def straight_line(start: ArrayLike, goal: ArrayLike, n_waypoints: int) -> np.ndarray:
    """Evenly spaced straight line from start to goal, shape (N, 2), [m]."""
    s = np.linspace(0.0, 1.0, n_waypoints)[:, None]
    return (1.0 - s) * np.asarray(start, dtype=float) + s * np.asarray(goal, dtype=float)


def candidates(scenario: Scenario) -> list[tuple[str, str | None]]:
    """The (strategy, decoy) pairs a plan tries: one, or all of them for "auto" (SPEC 6)."""
    if scenario.strategy != "auto":
        return [(scenario.strategy, scenario.decoy_goal)]
    if all(o.positive for o in scenario.observers):
        return [("decoy", scenario.decoy_goal)]  # neither alpha nor G_D enters the cost
    decoys = [g for g in scenario.goal_names if g != scenario.true_goal]
    if scenario.decoy_goal in decoys:  # the file's decoy first: it wins ties
        decoys.remove(scenario.decoy_goal)
        decoys.insert(0, scenario.decoy_goal)
    return [(s, d) for s in ("decoy", "ambiguous") for d in decoys]


def plan(scenario: Scenario, *, snapshots: Sequence[int] = (),
         callback: Callable[[stomp.IterLog], None] | None = None) -> Plan:
    """Plan with the scenario's strategy; "auto" keeps the candidate with the highest J.
    `[planner] method = "direct"` plans with the direct planner instead (docs/method.md
    section 8)."""
    if scenario.planner.method == "direct":
        from dubious_sim.planning import direct  # direct builds on this module's plans
        return direct.plan(scenario)
    start = time.perf_counter()
    best: tuple[float, str, str | None, Search] | None = None
    tried = []
    for strategy, decoy in candidates(scenario):
        found = search(scenario, strategy=strategy, decoy_goal=decoy, snapshots=snapshots,
                       callback=callback)
        # J chooses among auto's candidates; the one candidate of another strategy is left to
        # the caller to score, so that `run`'s planning process compiles no scoring kernels on
        # a fresh cache (README, the first run).
        j = float(scores.evaluate(scenario, found.waypoints).objective) \
            if scenario.strategy == "auto" else 0.0
        tried.append(Candidate(strategy, decoy, j))
        if best is None or j > best[0]:
            best = (j, strategy, decoy, found)
    assert best is not None
    _, strategy, decoy, found = best
    return Plan(label="dubious", waypoints=found.waypoints, strategy=strategy,
                decoy_goal=decoy, result=found.result, elapsed_s=time.perf_counter() - start,
                candidates=tuple(tried) if scenario.strategy == "auto" else (),
                status=found.status, iteration=found.iteration)


def as_planned(scenario: Scenario, found: Plan) -> Scenario:
    """The scenario with the decoy goal the plan used ("auto" may pick another), so that
    illeg_decoy and the "(decoy)" labels refer to the goal the robot actually used."""
    if found.strategy not in ALPHA:  # the straight or shortest path: nothing was chosen
        return scenario
    return dataclasses.replace(scenario, decoy_goal=found.decoy_goal)


def full_observer(scenario: Scenario, name: str, motive: float) -> Observer:
    """An observer whose region is all of E."""
    xmin, ymin, xmax, ymax = scenario.bounds
    return Observer(name=name, motive=motive,
                    region=((xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)))


def baseline_scenario(scenario: Scenario, label: str) -> Scenario | None:
    """The single-observer scenario a baseline is planned in (SPEC 6); None if undefined."""
    if label == "max-legible":
        observer = full_observer(scenario, "all", 1.0)
    elif label == "max-decoy":
        if scenario.decoy_goal is None:
            return None  # no decoy to be legible to
        observer = full_observer(scenario, "all", -1.0)
    else:
        raise ValueError(f"no planned baseline {label!r}")
    return dataclasses.replace(scenario, observers=(observer,), strategy="decoy")


def baseline_labels(scenario: Scenario) -> tuple[str, ...]:
    """The baselines of a scenario: `BASELINES`, or `WORLD_BASELINES` around obstacles."""
    return WORLD_BASELINES if scenario.obstacles else BASELINES


def baseline(scenario: Scenario, label: str) -> Plan | None:
    """A baseline path, scored later on the scenario's own observers; None if undefined.

    "straight" is the straight line (refused around obstacles, which it may cross);
    "shortest" the shortest collision-free path (the straight line without obstacles);
    "max-legible" and "max-decoy" are DUBIOUS with one +1 or one -1 full-observability
    observer (decoy strategy), with the scenario's settings, seed and obstacles.

    Raises:
        ValueError: "straight" in a scenario with obstacles, or an unknown label.
    """
    start = time.perf_counter()
    if label in ("straight", "shortest"):
        if label == "straight" and scenario.obstacles:
            raise ValueError(f"scenario {scenario.name} has obstacles: its efficient baseline "
                             "is \"shortest\", not \"straight\"")
        if scenario.obstacles:
            path = shortest_paths.initial_path(scenario)
        else:
            path = straight_line(scenario.start, scenario.goal_position,
                                 scenario.planner.waypoints)
        return Plan(label=label, waypoints=path, strategy=label, decoy_goal=None,
                    result=None, elapsed_s=time.perf_counter() - start)
    target = baseline_scenario(scenario, label)
    if target is None:
        return None
    found = plan(target)
    return dataclasses.replace(found, label=label, elapsed_s=time.perf_counter() - start)


def planned_baselines(scenario: Scenario) -> dict[str, Plan]:
    """Every baseline defined for the scenario, {label: Plan}."""
    found = {label: baseline(scenario, label) for label in baseline_labels(scenario)}
    return {label: p for label, p in found.items() if p is not None}
