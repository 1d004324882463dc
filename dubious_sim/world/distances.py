"""Distances to the goals that goal inference uses (docs/method.md sections 3, 9).

Without obstacles the Euclidean distance; with obstacles the geodesic one, the length of the
shortest path in free space (`geodesic`: a precomputed field per goal, cached per world).
"""

from __future__ import annotations

import numpy as np

from dubious_sim.world import geodesic, shortest_paths
from dubious_sim.world.scenario import Scenario


def goal_sq_distances(scenario: Scenario, points: np.ndarray) -> np.ndarray:
    """Squared distance d_G(q)^2 from every point to every goal.

    Args:
        scenario: the goals (and obstacles).
        points: shape (..., N, 2), [m].

    Returns:
        Shape (..., N, n), [m^2]; dx * dx + dy * dy exactly when there are no obstacles (and
        where a goal is in plain sight of the point); around obstacles within max(1 %, 2 cm)
        of the visibility graph's shortest path (docs/method.md section 9).
    """
    points = np.asarray(points, dtype=float)
    if scenario.obstacles:
        return geodesic.field_sq_distances(scenario, points)
    goals = scenario.goal_positions
    dx = points[..., :, 0, None] - goals[:, 0]
    dy = points[..., :, 1, None] - goals[:, 1]
    return dx * dx + dy * dy


def reference_length(scenario: Scenario) -> float:
    """L_0, the length of the shortest path S -> G_R in free space, [m] (docs/method.md
    section 4): the straight line's without obstacles, else that of the shortest path keeping
    `shortest_paths.PATH_MARGIN` beyond the robot's radius. A plan's length_ratio is L / L_0.

    Raises:
        ScenarioError: the obstacles separate S from G_R.
    """
    if scenario.obstacles:
        return shortest_paths.polyline_length(shortest_paths.shortest_path(scenario))
    return float(np.hypot(*(scenario.goal_position - np.asarray(scenario.start, dtype=float))))
