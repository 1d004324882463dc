"""How far a trajectory strays from the polyline it follows, at most: the largest distance of a
sampled point to the polyline without measuring every point against every segment
(docs/method.md section 11). numpy only: the tracking asks it."""

from __future__ import annotations

import numpy as np

from dubious_sim.world.polylines import BLOCK, distance_to_polyline


def max_deviation_from_polyline(points: np.ndarray, times: np.ndarray, polyline: np.ndarray,
                                polyline_times: np.ndarray) -> float:
    """max_i of `distance_to_polyline(points, polyline)`, exactly, without measuring every
    point against every segment: a point passed at time t lies near the segment whose
    vertices are passed around t, so its distance to that segment bounds its deviation from
    above; points are then measured exactly in order of that bound, until the bound of the
    rest cannot beat the largest deviation found (usually after one block).

    Args:
        points: shape (T, 2), [m].
        times: when each point is passed, shape (T,), [s].
        polyline: shape (N, 2), [m], N >= 1.
        polyline_times: when each vertex is passed, shape (N,), non-decreasing, [s].

    Returns:
        The largest distance of a point to the polyline, [m] (0 for no points).
    """
    points = np.asarray(points, dtype=float)
    polyline = np.asarray(polyline, dtype=float)
    if len(points) == 0:
        return 0.0
    if len(polyline) < 3:
        return float(distance_to_polyline(points, polyline).max())
    segment = np.clip(np.searchsorted(polyline_times, times, side="right") - 1, 0,
                      len(polyline) - 2)
    a, d = polyline[segment], polyline[segment + 1] - polyline[segment]
    rel = points - a
    s = np.clip(np.einsum("tk,tk->t", rel, d) / np.maximum(np.einsum("tk,tk->t", d, d), 1e-300),
                0.0, 1.0)
    bound = np.linalg.norm(rel - s[:, None] * d, axis=1)  # >= each point's deviation
    order = np.argsort(-bound, kind="stable")
    best = 0.0
    block = max(1, BLOCK // (len(polyline) - 1))
    for start in range(0, len(order), block):
        chosen = order[start:start + block]
        if bound[chosen[0]] <= best:
            break
        best = max(best, float(distance_to_polyline(points[chosen], polyline).max()))
    return best
