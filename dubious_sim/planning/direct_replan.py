"""The direct planner's replan in the closed loop (docs/method.md sections 8, 10): the
remainder of a plan re-optimised by the strategy's objective, the executed prefix fixed."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dubious_sim.planning import planner, stomp

# The search's problem and ranking, shared with the direct planner's own search.
from dubious_sim.planning.direct import ELITE_SHARE, SMOOTHING, _Problem, _rank
from dubious_sim.world import free_space, precomputed
from dubious_sim.world.precomputed import WorldData
from dubious_sim.world.scenario import Scenario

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
           generations: int = REPLAN_GENERATIONS, world: WorldData | None = None
           ) -> DirectReplan:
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
        world: the scenario's record (default: the store's).
    """
    world = precomputed.given(scenario, world)
    warm = np.asarray(warm, dtype=float)
    n_waypoints = len(warm)
    if not 0 <= fixed <= n_waypoints - 3:
        raise ValueError(f"fixed = {fixed}: must be in [0, {n_waypoints - 3}]")
    problem = _Problem(scenario, None, world)
    # The executed prefix is what it is: clearance is checked from waypoint m on (below).
    problem.collision = None
    free = slice(fixed + 1, n_waypoints - 1)
    factor = stomp.smoothing_matrices(n_waypoints - fixed).noise_factor  # (n_f, n_f)
    # The block's noise scaled as planner.replan scales it: its largest standard deviation is
    # the largest the whole plan's noise gives those waypoints.
    whole = float(np.diag(stomp.smoothing_matrices(n_waypoints).R_inv)[fixed:].max())
    block = float(np.sqrt((factor**2).sum(axis=1)).max())
    scale = np.sqrt(whole / scenario.planner.noise_divisor) / block
    feasible = _replan_feasibility(scenario, fixed, world)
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


def _replan_feasibility(scenario: Scenario, fixed: int, world: WorldData
                        ) -> Callable[[np.ndarray], np.ndarray]:
    """The violations of a replan's candidates (K, N, 2) beyond the budget, (K,) >= 0: the
    shortfall of clearance around obstacles and, on a schedule, what the path asks beyond the
    robot's limits (`planner.schedule_cost`), from waypoint `fixed` on."""
    space = world.space if scenario.obstacles else None
    dt = scenario.waypoint_step

    def violation(paths: np.ndarray) -> np.ndarray:
        out = np.zeros(len(paths))
        if space is not None:
            need = space.radius + free_space.EXECUTION_MARGIN
            for k, path in enumerate(paths):
                room = free_space.segment_clearances(space, path[fixed:]).min()
                out[k] += max(need - room, 0.0)
        if dt is not None:
            out += planner.schedule_cost(paths, dt, scenario.robot, junction=fixed,
                                         shares=planner.SCHEDULE_FEASIBLE_SHARES).sum(axis=1)
        return out

    return violation

