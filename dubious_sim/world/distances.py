"""Distances to the goals that goal inference uses (docs/method.md section 2).

Without obstacles the Euclidean distance; with obstacles the geodesic one, the length of the
shortest path in free space.
"""

from __future__ import annotations

import numpy as np

from dubious_sim.world.scenario import Scenario


def goal_sq_distances(scenario: Scenario, points: np.ndarray) -> np.ndarray:
    """Squared distance d_G(q)^2 from every point to every goal.

    Args:
        scenario: the goals (and obstacles).
        points: shape (..., N, 2), [m].

    Returns:
        Shape (..., N, n), [m^2]; dx * dx + dy * dy exactly when there are no obstacles.
    """
    if scenario.obstacles:
        raise NotImplementedError("geodesic distances around obstacles: not built yet")
    points = np.asarray(points, dtype=float)
    goals = scenario.goal_positions
    dx = points[..., :, 0, None] - goals[:, 0]
    dy = points[..., :, 1, None] - goals[:, 1]
    return dx * dx + dy * dy


def reference_length(scenario: Scenario) -> float:
    """L_0, the length of the shortest path S -> G_R in free space, [m] (docs/method.md
    section 4): the straight line's without obstacles. A plan's length_ratio is L / L_0."""
    if scenario.obstacles:
        raise NotImplementedError("shortest path around obstacles: not built yet")
    return float(np.hypot(*(scenario.goal_position - np.asarray(scenario.start, dtype=float))))
