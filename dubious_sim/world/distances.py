"""Distances to the goals that goal inference uses (docs/method.md sections 3, 9).

Without obstacles the Euclidean distance; with obstacles the geodesic one, the length of the
shortest path in free space (`geodesic`: a field per goal set, held by the world's record,
`precomputed`).
"""

from __future__ import annotations

import numba
import numpy as np

from dubious_sim.world import precomputed
from dubious_sim.world.precomputed import WorldData
from dubious_sim.world.scenario import Scenario


def goal_sq_distances(scenario: Scenario, points: np.ndarray, *,
                      world: WorldData | None = None) -> np.ndarray:
    """Squared distance d_G(q)^2 from every point to every goal.

    Args:
        scenario: the goals (and obstacles).
        points: shape (..., N, 2), [m].
        world: the scenario's record, around obstacles (default: the store's).

    Returns:
        Shape (..., N, n), [m^2]; dx * dx + dy * dy exactly when there are no obstacles (and
        where a goal is in plain sight of the point); around obstacles within max(1 %, 2 cm)
        of the visibility graph's shortest path (docs/method.md section 9).
    """
    points = np.asarray(points, dtype=float)
    if points.ndim < 2 or points.shape[-1] != 2:
        raise ValueError(f"points: shape {points.shape}; expected (..., N, 2)")
    if scenario.obstacles:
        return precomputed.field_sq_distances(scenario, points, world=world)
    goals = scenario.goal_positions
    flat = np.ascontiguousarray(points).reshape(-1, 2)
    return _euclidean_sq(flat, goals).reshape(*points.shape[:-1], len(goals))


def reference_length(scenario: Scenario, *, world: WorldData | None = None) -> float:
    """L_0, the length of the shortest path S -> G_R in free space, [m] (docs/method.md
    section 4): the straight line's without obstacles, else that of the shortest path keeping
    `shortest_paths.PATH_MARGIN` beyond the robot's radius (asked on every scoring: the
    world's record keeps the path). A plan's length_ratio is L / L_0.

    Raises:
        ScenarioError: the obstacles separate S from G_R.
    """
    if scenario.obstacles:
        return precomputed.shortest_length(scenario, world=world)
    return float(np.hypot(*(scenario.goal_position - np.asarray(scenario.start, dtype=float))))


@numba.njit(cache=True, nogil=True)
def _euclidean_sq(points, goals):  # pragma: no cover - compiled
    # Compiled because the planner asks at every iteration (K x N x n values); numpy's
    # broadcasting took several times as long. One goal at a time, so the loop over the points
    # runs in SIMD lanes; the same operations, in the same order, as before.
    out = np.empty((points.shape[0], goals.shape[0]))
    xs, ys = points[:, 0], points[:, 1]
    for g in range(goals.shape[0]):
        gx, gy = goals[g, 0], goals[g, 1]
        for i in range(points.shape[0]):
            dx = xs[i] - gx
            dy = ys[i] - gy
            out[i, g] = dx * dx + dy * dy
    return out
