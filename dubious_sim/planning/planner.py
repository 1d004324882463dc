"""DUBIOUS strategies (decoy, ambiguous, auto) and the paper's baselines on STOMP (docs/method.md
section 7).

Around obstacles (docs/method.md section 9) STOMP starts from the shortest path in free space,
minimises the DUBIOUS cost plus a collision cost, and the plan is the final path if it is
collision-free, else the best collision-free iterate; the straight-line baseline becomes
`shortest`. Without obstacles every step is the paper's, bit for bit.

When observers move (docs/method.md section 10) the plan keeps a schedule: STOMP starts from
the initial path paced so that the robot can pass waypoint j at t_j = j dt, the cost sees each
observer where it is at t_j (as `known_scenario` says the planner knows it), and `replan`
re-optimises a plan's remainder from a warm start with the executed prefix fixed.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from dubious_sim.errors import InputError
from dubious_sim.observers import forecast, scores, teams, uncertain_views, visibility
from dubious_sim.planning import collision, cost, pacing, schedule_kernels, stomp
from dubious_sim.world import distances, free_space, precomputed
from dubious_sim.world.precomputed import WorldData
from dubious_sim.world.scenario import (
    BASELINES,
    WORLD_BASELINES,
    Keyframe,
    Observer,
    PlannerSettings,
    RobotLimits,
    Scenario,
)

ALPHA = {"decoy": 1.0, "ambiguous": -1.0}
"""alpha_neg of paper eq. 10 per strategy (docs/method.md section 5)."""

FINAL = "final"
"""`Plan.status`: STOMP's final path (collision-free, or there are no obstacles)."""
PACED_SAMPLES_PER_CHORD = 4
"""Samples per chord of the initial path that the speed profile paces (`initial_path`)."""
BEST_ITERATE = "best collision-free iterate"
"""`Plan.status`: the final path collided (or, on a schedule, asked more than the robot can
drive on time: docs/method.md section 10); the plan is the iterate of lowest cost that passes
the checks (`Plan.iteration`). The name is kept from when collisions were the only check."""


@dataclass(frozen=True)
class Candidate:
    """One (strategy, decoy goal) tried by `auto`, with its objective."""

    strategy: str
    """"decoy" or "ambiguous"."""
    decoy_goal: str | None
    """The decoy goal used."""
    objective: float
    """J of the resulting path (docs/method.md section 4)."""


@dataclass(frozen=True)
class Plan:
    """A planned path and how it was made."""

    label: str
    """The planner's registered name ("dubious", "direct", a plug-in's) or a baseline's."""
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
    """`FINAL`, or `BEST_ITERATE` when STOMP's final path failed its checks."""
    iteration: int | None = None
    """The STOMP iteration whose path `waypoints` is (0: the initial path); None for a path
    STOMP did not make."""
    details: Any = None
    """The planner's own record of how it planned (the direct planner's `DirectResult`);
    None for DUBIOUS and the baselines."""


@dataclass(frozen=True)
class Search:
    """One DUBIOUS optimisation and the collision-free path it yields."""

    result: stomp.StompResult
    """STOMP's result and trace (its final path may collide)."""
    waypoints: np.ndarray
    """The path kept, shape (N, 2), [m]: the final one, or the best iterate that passes the
    checks (collision-free; on a schedule drivable on time)."""
    iteration: int
    """The iteration `waypoints` comes from."""

    @property
    def status(self) -> str:
        """`FINAL` or `BEST_ITERATE`."""
        return FINAL if self.iteration == self.result.iterations else BEST_ITERATE


def optimise(scenario: Scenario, *, strategy: str, decoy_goal: str | None,
             snapshots: Sequence[int] = (),
             callback: Callable[[stomp.IterLog], None] | None = None,
             world: WorldData | None = None) -> stomp.StompResult:
    """One DUBIOUS optimisation for a fixed strategy and decoy (docs/method.md sections 5, 6).

    Starts from the straight line S -> G_R (the shortest path in free space around
    obstacles); the randomness comes only from `numpy.random.default_rng(scenario.planner.seed)`.
    `world`: the scenario's record (default: the store's), as in `search`.
    """
    return search(scenario, strategy=strategy, decoy_goal=decoy_goal, snapshots=snapshots,
                  callback=callback, world=world).result


def dubious_cost_function(scenario: Scenario, *, strategy: str, decoy_goal: str | None,
                          prefix: np.ndarray | None = None, world: WorldData | None = None
                          ) -> Callable[[np.ndarray], np.ndarray]:
    """The per-waypoint DUBIOUS cost STOMP minimises, as a function of paths (K, N, 2) [m]
    -> (K, N): the visibility stage's masks (at the schedule's times when observers move) and
    the goal distances, then the compiled cost (docs/method.md section 5).

    `prefix` (P, 2), 1 <= P < N - 1: waypoints 0..P-1 that every path given shares, bit for bit
    (a replan's fixed prefix): their masks, goal distances and beliefs are computed once here,
    and each call computes only those of waypoints P.. (the same numbers, bit for bit).
    `world`: the scenario's record (default: the store's), whose view model and field it uses."""
    world = precomputed.given(scenario, world)
    target = dataclasses.replace(scenario, decoy_goal=decoy_goal)
    model = cost.cost_model(target, alpha=ALPHA[strategy], normalize=scenario.planner.normalize)
    view = visibility.view_model(target, world=world)
    times = visibility.waypoint_times(scenario, scenario.planner.waypoints)
    poses = None if times is None else visibility.schedule_poses(view, times)

    weight = scenario.planner.path_length_weight
    if uncertain_views.uncertain(target):
        return _expected_cost_function(target, model, view, times, poses, weight, world)

    def combined(masks: np.ndarray) -> np.ndarray:
        # One row per scored party (docs/method.md section 18).
        return teams.team_masks(target, masks) if target.teams else masks

    def dubious(paths: np.ndarray) -> np.ndarray:
        masks = combined(visibility.model_masks(view, paths, times=times, poses=poses))
        F = cost.dubious_cost(model, masks, distances.goal_sq_distances(target, paths, world=world))
        if weight == 0.0:  # the paper's cost, untouched
            return F
        return F + cost.path_length_cost(model, masks, paths, weight)

    if prefix is None:
        return dubious
    fixed = np.array(prefix, dtype=float)
    n, p = scenario.planner.waypoints, len(fixed)
    if fixed.shape != (p, 2) or not 1 <= p < n - 1:
        raise ValueError(f"prefix: shape {fixed.shape}; expected (P, 2), 1 <= P < {n - 1}")
    # The prefix's masks as `model_masks` gives them on whole paths (a point's mask depends
    # on the point and its time only), its distances and its beliefs.
    prefix_times = None if times is None else times[:p]
    prefix_poses = None if poses is None else np.ascontiguousarray(poses[:, :, :p])
    free_times = None if times is None else times[p:]
    free_poses = None if poses is None else np.ascontiguousarray(poses[:, :, p:])
    raw_prefix = visibility.model_masks(view, fixed[None], times=prefix_times,
                                        poses=prefix_poses)
    known = cost.known_prefix(model, combined(raw_prefix)[:, 0],
                              distances.goal_sq_distances(target, fixed, world=world), n)

    def dubious_after_prefix(paths: np.ndarray) -> np.ndarray:
        free = paths[:, p:]
        raw = np.empty((view.n_observers, paths.shape[0], n), dtype=bool)
        raw[:, :, :p] = raw_prefix
        raw[:, :, p:] = visibility.model_masks(view, free, times=free_times, poses=free_poses)
        masks = combined(raw)
        F = cost.dubious_cost(model, masks, distances.goal_sq_distances(target, free, world=world),
                              prefix=known)
        if weight == 0.0:
            return F
        return F + cost.path_length_cost(model, masks, paths, weight)

    return dubious_after_prefix


def _expected_cost_function(target: Scenario, model: cost.CostModel,
                            view: visibility.ViewModel, times: np.ndarray | None,
                            poses: np.ndarray | None, weight: float, world: WorldData
                            ) -> Callable[[np.ndarray], np.ndarray]:
    """The DUBIOUS cost with uncertain views (docs/method.md section 20): the mean of the
    cost over `uncertain_views.PLAN_DRAWS` seeded masks (step j of observer o seen iff
    u < p), the same draws for every rollout and iteration."""
    draws = uncertain_views.PLAN_DRAWS

    def expected(paths: np.ndarray) -> np.ndarray:
        paths = np.asarray(paths, dtype=float)
        n_paths, n_steps = paths.shape[:2]
        certain = visibility.model_masks(view, paths, times=times, poses=poses)
        p = uncertain_views.probabilities(view, target, paths, certain, times)
        masks = uncertain_views.draw_masks(p, target.planner.seed, 0, draws)  # (O, M, K, N)
        masks = masks.reshape(len(p), draws * n_paths, n_steps)
        if target.teams:
            masks = teams.team_masks(target, masks)
        sq = distances.goal_sq_distances(target, paths, world=world)
        F = cost.dubious_cost(model, masks, np.broadcast_to(sq, (draws, *sq.shape)).reshape(
            draws * n_paths, n_steps, sq.shape[-1]))
        if weight != 0.0:  # the paths repeated per draw (a copy) only for this term
            many = np.broadcast_to(paths, (draws, n_paths, n_steps, 2)).reshape(-1, n_steps, 2)
            F = F + cost.path_length_cost(model, masks, many, weight)
        return F.reshape(draws, n_paths, n_steps).mean(axis=0)

    return expected


def search(scenario: Scenario, *, strategy: str, decoy_goal: str | None,
           snapshots: Sequence[int] = (),
           callback: Callable[[stomp.IterLog], None] | None = None,
           initial: np.ndarray | None = None, fixed: int = 0,
           settings: PlannerSettings | None = None,
           rng: np.random.Generator | None = None,
           world: WorldData | None = None) -> Search:
    """`optimise`, and around obstacles the collision cost and the collision check: the path
    kept is STOMP's final one if it is collision-free (with `free_space.EXECUTION_MARGIN`),
    else the collision-free iterate of lowest cost (docs/method.md section 9).

    The keyword options after `callback` are the replan's (`replan`): a warm start `initial`
    (default `initial_path`), its waypoints 0..`fixed` kept, other `settings` and `rng`
    (default the scenario's, and `default_rng(planner.seed)`). Only the segments from waypoint
    `fixed` on are checked for collisions: the prefix is where the robot has been. `world`
    is the scenario's record (`precomputed`; default: the store's): its free space, starting
    path, view model and field.
    """
    world = precomputed.given(scenario, world)
    settings = scenario.planner if settings is None else settings
    rng = np.random.default_rng(scenario.planner.seed) if rng is None else rng
    start = (initial_path(scenario, world=world) if initial is None
             else np.asarray(initial, dtype=float))
    # A replan's prefix (waypoints 0..fixed) is every rollout's: its part is computed once.
    dubious = dubious_cost_function(scenario, strategy=strategy, decoy_goal=decoy_goal,
                                    prefix=start[:fixed + 1] if fixed > 0 else None,
                                    world=world)
    checks = _feasibility_checks(scenario, fixed, world)
    if not checks:
        result = stomp.optimise(start, dubious, settings, rng, bounds=scenario.bounds,
                                fixed=fixed, snapshots=snapshots, callback=callback)
        return Search(result, result.path, result.iterations)
    cost_function = dubious
    if scenario.obstacles:
        space = world.space

        def world_cost(paths: np.ndarray) -> np.ndarray:
            return dubious(paths) + collision.collision_cost(space, paths)

        cost_function = world_cost
    if scenario.on_schedule:
        cost_function = _on_schedule(cost_function, scenario, fixed,
                                     prefix=start if fixed > 0 else None)

    def feasible(path: np.ndarray) -> bool:
        return all(check(path) for check in checks)

    best = _BestIterate(feasible, start, callback)
    result = stomp.optimise(start, cost_function, settings, rng, bounds=scenario.bounds,
                            fixed=fixed, snapshots=snapshots, callback=best.update)
    if feasible(result.path):
        return Search(result, result.path, result.iterations)
    if best.path is None:
        # Only a warm start can fail the checks (the initial path passes them by
        # construction): the robot is then too close to an obstacle or behind its schedule,
        # and no iterate got away; the last iterate is the best guess.
        assert initial is not None
        return Search(result, result.path, result.iterations)
    return Search(result, best.path, best.iteration)


def _feasibility_checks(scenario: Scenario, fixed: int, world: WorldData
                        ) -> list[Callable[[np.ndarray], bool]]:
    """What a kept iterate must pass, from waypoint `fixed` on (the prefix is where the robot
    has been): collision-free with `free_space.EXECUTION_MARGIN` around obstacles, and on a
    schedule drivable on time (`schedule_feasible`)."""
    checks: list[Callable[[np.ndarray], bool]] = []
    if scenario.obstacles:
        space = world.space
        checks.append(lambda path: free_space.collision_free(
            space, path[fixed:], margin=free_space.EXECUTION_MARGIN))
    dt = scenario.waypoint_step
    if dt is not None:
        limits = scenario.robot
        checks.append(lambda path: schedule_feasible(path, dt, limits, junction=fixed))
    return checks


SCHEDULE_SPEED_WEIGHT = 1.0
"""Cost per m/s a segment asks beyond `SCHEDULE_COST_SHARES`' share of an axis' velocity
limit, shared by its two ends. Kept small: STOMP weighs rollouts waypoint by waypoint, and a
cost on the difference of neighbours that dominates the DUBIOUS cost (10 per m/s was tried)
makes each waypoint follow another rollout, so the path climbs into the limits instead of
away from them; `schedule_feasible` is what keeps the plan drivable."""
SCHEDULE_ACCELERATION_WEIGHT = 0.1
"""Cost per m/s^2 a waypoint asks beyond that share of an axis' acceleration limit."""
SCHEDULE_COST_SHARES = (0.9, 0.8, 0.4)
"""Shares of the velocity, acceleration and (at a replan's junction) jerk limits beyond which
`schedule_cost` charges: below `SCHEDULE_FEASIBLE_SHARES`, so that STOMP is pushed back before
an iterate stops being kept."""
SCHEDULE_FEASIBLE_SHARES = (pacing.SPEED_MARGIN, 0.9, 0.5)
"""Shares beyond which an iterate is not kept (`schedule_feasible`): the timing's own margins
(waypoint speeds within 0.95 and accelerations within 0.9 of the limits) and half the jerk
limit for the first step of a replan."""


def schedule_cost(paths: np.ndarray, dt: float, limits: RobotLimits, *, junction: int = 0,
                  shares: tuple[float, float, float] = SCHEDULE_COST_SHARES) -> np.ndarray:
    """What a path on a schedule asks beyond the robot's limits, per waypoint (docs/method.md
    section 10), shape (K, N), >= 0: a hinge on each segment's mean speed |q_{j+1} - q_j| / dt
    per axis beyond `shares[0]` of its velocity limit (charged to waypoint j + 1) and on each
    waypoint's second difference / dt^2 beyond `shares[1]` of the acceleration limit (the last
    one with the goal repeated: the robot stops there), so that STOMP keeps the schedule
    drivable: the timing slips where a plan asks more.

    With `junction` = m > 1 (a replan, waypoints 0..m fixed), also the jerk of the first free
    step: moving with the velocity and acceleration the prefix's last differences give, the
    robot would be at q_m + v dt + a dt^2 / 2 at t_{m+1}; reaching q_{m+1} instead in one step
    takes a jerk of 6 |miss| / dt^3 at least, hinged beyond `shares[2]` of the limit (inside a
    path the spline spreads such changes over several steps; at the junction the robot is
    already moving).

    Args:
        paths: shape (K, N, 2), [m].
        dt: the schedule's step, [s].
        limits: the robot's per-axis limits.
        junction: m, the last fixed waypoint; 0 or 1: no junction term.
        shares: of the velocity, acceleration and jerk limits.
    """
    paths = np.ascontiguousarray(paths, dtype=float)
    out = np.zeros(paths.shape[:2])
    schedule_kernels.schedule_cost(
        paths, float(dt), shares[0] * np.asarray(limits.max_velocity, dtype=float),
        shares[1] * np.asarray(limits.max_acceleration, dtype=float),
        shares[2] * np.asarray(limits.max_jerk, dtype=float), SCHEDULE_SPEED_WEIGHT,
        SCHEDULE_ACCELERATION_WEIGHT, int(junction), out)
    return out


def schedule_feasible(path: np.ndarray, dt: float, limits: RobotLimits, *, junction: int = 0
                      ) -> bool:
    """True when the robot can pass the waypoints (N, 2) on a schedule of step `dt` [s]: no
    `schedule_cost` at `SCHEDULE_FEASIBLE_SHARES` of the limits."""
    return not schedule_cost(np.asarray(path, dtype=float)[None], dt, limits,
                             junction=junction, shares=SCHEDULE_FEASIBLE_SHARES).any()


def _on_schedule(cost_function: Callable[[np.ndarray], np.ndarray], scenario: Scenario,
                 fixed: int = 0, prefix: np.ndarray | None = None
                 ) -> Callable[[np.ndarray], np.ndarray]:
    """The cost plus `schedule_cost` at the scenario's step (with the junction at `fixed`).

    With `prefix`, waypoints 0..`fixed` that every path given shares (a replan's, `fixed` >=
    3): columns 0..fixed-2 of the schedule cost involve only them, so they are computed once,
    and each call computes the rest on the paths from waypoint fixed-2 on (the same numbers,
    bit for bit: every column is the same sum of the same terms)."""
    dt = scenario.waypoint_step
    assert dt is not None
    limits = scenario.robot

    def scheduled(paths: np.ndarray) -> np.ndarray:
        return cost_function(paths) + schedule_cost(paths, dt, limits, junction=fixed)

    if prefix is None or fixed < 3:
        return scheduled
    low = fixed - 2  # the junction's jerk reaches back to waypoint fixed - 2
    n = scenario.planner.waypoints
    head = np.empty((1, n, 2))
    head[0, :fixed + 1] = prefix[:fixed + 1]
    head[0, fixed + 1:] = prefix[fixed]  # any: columns 0..low do not depend on them
    constant = schedule_cost(head, dt, limits, junction=fixed)[:, :low + 1]

    def scheduled_after_prefix(paths: np.ndarray) -> np.ndarray:
        charged = np.empty(paths.shape[:2])
        charged[:, :low + 1] = constant
        charged[:, low + 1:] = schedule_cost(paths[:, low:], dt, limits, junction=2)[:, 1:]
        return cost_function(paths) + charged

    return scheduled_after_prefix


class _BestIterate:
    """A STOMP callback that keeps the iterate of lowest cost that passes `feasible`.

    `IterLog.cost` is the cost of the path before the update, so each call scores the path
    the previous call saw (the initial one first)."""

    def __init__(self, feasible: Callable[[np.ndarray], bool], initial: np.ndarray,
                 callback: Callable[[stomp.IterLog], None] | None) -> None:
        self.feasible, self.callback = feasible, callback
        self.previous, self.previous_iteration = initial.copy(), 0
        self.path: np.ndarray | None = None
        self.iteration, self.cost = 0, np.inf

    def update(self, log: stomp.IterLog) -> None:
        if log.cost < self.cost and self.feasible(self.previous):
            self.path, self.iteration, self.cost = (self.previous, self.previous_iteration,
                                                    log.cost)
        self.previous, self.previous_iteration = log.path, log.iteration
        if self.callback is not None:
            self.callback(log)


def initial_path(scenario: Scenario, *, world: WorldData | None = None) -> np.ndarray:
    """Where STOMP starts (docs/method.md sections 6, 9, 10), shape (N, 2), [m]: the straight
    line S -> G_R evenly spaced (the shortest path in free space around obstacles); when an
    observer moves, the same path paced by the robot's speed profile (`pacing`), so that the
    schedule t_j = j dt can be kept from rest (evenly spaced waypoints would ask for full speed
    at once). A paced path that would cut a corner too close to an obstacle stays evenly spaced.
    """
    n = scenario.planner.waypoints
    if scenario.obstacles:
        world = precomputed.given(scenario, world)
        path = precomputed.initial_path(scenario, world=world)
    else:
        path = straight_line(scenario.start, scenario.goal_position, n)
    if not scenario.moving_observers:
        return path
    dense = _polyline_samples(path, PACED_SAMPLES_PER_CHORD)
    paced = pacing.uniform_time_waypoints(dense[None], scenario.robot, n)[0][0, 0]
    if scenario.obstacles and not free_space.collision_free(
            world.space, paced, margin=free_space.EXECUTION_MARGIN):
        return path
    return paced


def _polyline_samples(path: np.ndarray, per_chord: int) -> np.ndarray:
    """The polyline of `path` (N, 2) with `per_chord` evenly spaced samples per chord."""
    s = np.linspace(0.0, 1.0, per_chord + 1)[:-1, None]
    inner = (path[:-1, None] * (1 - s) + path[1:, None] * s).reshape(-1, 2)
    return np.vstack([inner, path[-1:]])


def known_scenario(scenario: Scenario, at: float) -> Scenario:
    """The scenario as the planner knows it at planning time `at` [s] (docs/method.md section
    10): with `observer_knowledge = "full"` the scenario itself (every keyframe); with
    "current", each moving sensor's keyframes before `at`, then its pose at `at`, held from
    then on (its past is known: it was watched; its future is assumed); with "forecast", its
    motion fitted from the poses seen before `at` (`forecast.forecast_observer`; at `at` = 0
    nothing is seen yet: held, as "current")."""
    if scenario.observer_knowledge == "full" or not scenario.moving_observers:
        return scenario
    if scenario.observer_knowledge == "forecast":
        until = at if scenario.duration is None else scenario.duration
        return dataclasses.replace(scenario, observers=tuple(
            forecast.forecast_observer(o, at, until, scenario.bounds) if o.moving else o
            for o in scenario.observers))
    return dataclasses.replace(scenario, observers=tuple(
        _held_from(o, at) if o.moving else o for o in scenario.observers))


def _held_from(observer: Observer, at: float) -> Observer:
    """A moving sensor that holds its pose at time `at` from then on: its keyframes before
    `at`, and its pose at `at` twice (at `at` and a second later), so that it still counts as
    moving and the plan keeps the schedule of the world it is made for."""
    sensor = observer.sensor
    assert sensor is not None
    kept = [k for k in sensor.path if k.t < at]
    position, heading = sensor.poses(np.array([float(at)]))
    pose = (float(position[0, 0]), float(position[0, 1]))
    degrees = float(np.degrees(heading[0]))
    kept += [Keyframe(float(at), pose, degrees), Keyframe(float(at) + 1.0, pose, degrees)]
    return dataclasses.replace(observer, sensor=dataclasses.replace(sensor, path=tuple(kept)))


def replan(scenario: Scenario, warm: np.ndarray, *, fixed: int, strategy: str,
           decoy_goal: str | None, iterations: int, rng: np.random.Generator,
           world: WorldData | None = None) -> Search:
    """Re-optimise a plan's remainder (docs/method.md section 10): STOMP from the warm start
    `warm` (N, 2) (the previous plan with the executed prefix), waypoints 0..`fixed` kept, the
    DUBIOUS cost on whole paths (what each observer has already seen counts), `iterations`
    iterations.

    A short free block explores little at the plan's noise (conditioned on the fixed prefix,
    its largest variance grows as the fourth power of its length), so the noise divisor is
    lowered until the block's largest noise variance, diag(R_f^-1), equals the largest the
    whole plan's noise gives those waypoints, diag(R^-1): a free waypoint is shaken at most as
    much as it was when the whole path was planned.

    Args:
        scenario: the scenario as known at planning time (`known_scenario`).
        warm: shape (N, 2), [m], inside the bounds.
        fixed: m, the last fixed waypoint, in [0, N - 3].
        strategy, decoy_goal: the plan's (a replan does not switch them).
        iterations: STOMP iterations, >= 1.
        rng: the replan's generator.
        world: the scenario's record (default: the store's).
    """
    n = scenario.planner.waypoints
    # Interior index i is waypoint i + 1: the free waypoints m+1..N-2 are indices m..N-3.
    whole = float(np.diag(stomp.smoothing_matrices(n).R_inv)[fixed:].max())
    block = float(np.diag(stomp.smoothing_matrices(n - fixed).R_inv).max())
    settings = dataclasses.replace(scenario.planner, iterations=iterations,
                                   noise_divisor=scenario.planner.noise_divisor * block / whole)
    return search(scenario, strategy=strategy, decoy_goal=decoy_goal, initial=warm, fixed=fixed,
                  settings=settings, rng=rng, world=world)


def straight_line(start: ArrayLike, goal: ArrayLike, n_waypoints: int) -> np.ndarray:
    """Evenly spaced straight line from start to goal, shape (N, 2), [m]."""
    s = np.linspace(0.0, 1.0, n_waypoints)[:, None]
    return (1.0 - s) * np.asarray(start, dtype=float) + s * np.asarray(goal, dtype=float)


def candidates(scenario: Scenario) -> list[tuple[str, str | None]]:
    """The (strategy, decoy) pairs a plan tries: one, or all of them for "auto" (docs/method.md
    section 7)."""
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
    """The DUBIOUS plan with the scenario's strategy and settings, seeded by its
    `planner.seed` (`planned`); "auto" keeps the candidate with the highest J. Moving
    observers are planned with as `[task] observer_knowledge` says the planner knows them at
    t = 0 (`known_scenario`). Whatever `planner.method` says: the registry chooses the planner
    (`registry.planner_for`), this is DUBIOUS."""
    return planned(known_scenario(scenario, 0.0), scenario.planner,
                   np.random.default_rng(scenario.planner.seed), snapshots=snapshots,
                   callback=callback)


def planned(scenario: Scenario, settings: PlannerSettings, rng: np.random.Generator, *,
            snapshots: Sequence[int] = (),
            callback: Callable[[stomp.IterLog], None] | None = None,
            world: WorldData | None = None) -> Plan:
    """The DUBIOUS plan of `scenario` (as the planner knows it) with `settings`: one search per
    candidate (`candidates`), each from the state `rng` is in (so auto's candidates are
    compared on the same noise, and `default_rng(seed)` gives the paper's plans). `world`:
    the scenario's record (default: the store's)."""
    world = precomputed.given(scenario, world)
    start = time.perf_counter()
    tried = []
    for strategy, decoy in candidates(scenario):
        found = search(scenario, strategy=strategy, decoy_goal=decoy, snapshots=snapshots,
                       callback=callback, settings=settings, rng=_same_state(rng), world=world)
        tried.append((strategy, decoy, found))
    # J chooses among auto's candidates; the one candidate of another strategy is left to the
    # caller to score, so that `run`'s planning process compiles no scoring kernels on a
    # fresh cache (README, the first run).
    best, scored = best_candidate(scenario, [(s, d, f.waypoints) for s, d, f in tried],
                                  world=world)
    strategy, decoy, found = tried[best]
    return Plan(label="dubious", waypoints=found.waypoints, strategy=strategy,
                decoy_goal=decoy, result=found.result, elapsed_s=time.perf_counter() - start,
                candidates=scored, status=found.status, iteration=found.iteration)


def _same_state(rng: np.random.Generator) -> np.random.Generator:
    """A generator in the state `rng` is in, drawing the same numbers from here on."""
    bit_generator = type(rng.bit_generator)()
    bit_generator.state = rng.bit_generator.state
    return np.random.Generator(bit_generator)


def best_candidate(scenario: Scenario, tried: Sequence[tuple[str, str | None, np.ndarray]], *,
                   world: WorldData | None = None) -> tuple[int, tuple[Candidate, ...]]:
    """Auto's choice (docs/method.md section 7): of the (strategy, decoy, waypoints) tried, in
    `candidates` order, the index of the one of highest J (the first on a tie) and every
    candidate with its J; for another strategy, its one candidate and no record."""
    if scenario.strategy != "auto":
        return 0, ()
    scored = tuple(Candidate(strategy, decoy,
                             float(scores.evaluate(scenario, path, world=world).objective))
                   for strategy, decoy, path in tried)
    best = 0
    for k, c in enumerate(scored):
        if c.objective > scored[best].objective:
            best = k
    return best, scored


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
    """The single-observer scenario a baseline is planned in (docs/method.md section 7); None if
    undefined."""
    if label == "max-legible":
        observer = full_observer(scenario, "all", 1.0)
    elif label == "max-decoy":
        if scenario.decoy_goal is None:
            return None  # no decoy to be legible to
        observer = full_observer(scenario, "all", -1.0)
    else:
        raise InputError(f"no planned baseline {label!r} (planned: max-legible, max-decoy)")
    return dataclasses.replace(scenario, observers=(observer,), strategy="decoy", teams=())


def baseline_labels(scenario: Scenario) -> tuple[str, ...]:
    """The baselines of a scenario: `BASELINES`, or `WORLD_BASELINES` around obstacles."""
    return WORLD_BASELINES if scenario.obstacles else BASELINES


def baseline(scenario: Scenario, label: str, *, world: WorldData | None = None) -> Plan | None:
    """A baseline path, scored later on the scenario's own observers; None if undefined.

    "straight" is the straight line (refused around obstacles, which it may cross);
    "shortest" the shortest collision-free path (the straight line without obstacles);
    "max-legible" and "max-decoy" are DUBIOUS with one +1 or one -1 full-observability
    observer (decoy strategy), with the scenario's settings, seed and obstacles.

    `world`: the scenario's record (default: the store's); a baseline's own scenario shares
    it (the same world).

    Raises:
        InputError: "straight" in a scenario with obstacles, or an unknown label.
    """
    start = time.perf_counter()
    if label in ("straight", "shortest"):
        if label == "straight" and scenario.obstacles:
            raise InputError(f"scenario {scenario.name} has obstacles: its efficient baseline "
                             "is \"shortest\", not \"straight\"")
        if scenario.obstacles:
            path = precomputed.initial_path(scenario, world=world)
        else:
            path = straight_line(scenario.start, scenario.goal_position,
                                 scenario.planner.waypoints)
        return Plan(label=label, waypoints=path, strategy=label, decoy_goal=None,
                    result=None, elapsed_s=time.perf_counter() - start)
    target = baseline_scenario(scenario, label)
    if target is None:
        return None
    found = planned(known_scenario(target, 0.0), target.planner,
                    np.random.default_rng(target.planner.seed), world=world)
    return dataclasses.replace(found, label=label, elapsed_s=time.perf_counter() - start)


def planned_baselines(scenario: Scenario) -> dict[str, Plan]:
    """Every baseline defined for the scenario, {label: Plan}."""
    found = {label: baseline(scenario, label) for label in baseline_labels(scenario)}
    return {label: p for label, p in found.items() if p is not None}
