"""How far a trajectory strays from the polyline it follows: the distance of every sampled point
to the polyline, and its maximum without measuring every point against every segment
(docs/method.md section 11). numpy only: the timing, the tracking and the closed loop ask it."""

from __future__ import annotations

import numpy as np

_DEVIATION_BLOCK = 1 << 18  # points x segments per block of deviation_from_polyline


def deviation_from_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance of each point (T, 2) to the polyline (N, 2), N >= 1, shape (T,), [m].

    In blocks of points, so that the (block, N - 1, 2) temporaries stay small however long
    the trajectory (600 000 samples against 999 segments would otherwise take 10 GB).
    """
    points = np.asarray(points, dtype=float)
    a, d = polyline[:-1], np.diff(polyline, axis=0)
    if len(d) == 0:
        return np.linalg.norm(points - polyline[0], axis=1)
    length2 = np.maximum(np.einsum("sk,sk->s", d, d), 1e-300)
    out = np.empty(len(points))
    block = max(1, _DEVIATION_BLOCK // len(d))
    for start in range(0, len(points), block):
        rel = points[start:start + block, None, :] - a[None]  # (B, S, 2)
        s = np.einsum("tsk,sk->ts", rel, d) / length2
        gap = rel - np.clip(s, 0.0, 1.0)[..., None] * d[None]
        out[start:start + block] = np.sqrt(np.einsum("tsk,tsk->ts", gap, gap).min(axis=1))
    return out


def max_deviation_from_polyline(points: np.ndarray, times: np.ndarray, polyline: np.ndarray,
                                polyline_times: np.ndarray) -> float:
    """max_i of `deviation_from_polyline(points, polyline)`, exactly, without measuring every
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
        return float(deviation_from_polyline(points, polyline).max())
    segment = np.clip(np.searchsorted(polyline_times, times, side="right") - 1, 0,
                      len(polyline) - 2)
    a, d = polyline[segment], polyline[segment + 1] - polyline[segment]
    rel = points - a
    s = np.clip(np.einsum("tk,tk->t", rel, d) / np.maximum(np.einsum("tk,tk->t", d, d), 1e-300),
                0.0, 1.0)
    bound = np.linalg.norm(rel - s[:, None] * d, axis=1)  # >= each point's deviation
    order = np.argsort(-bound, kind="stable")
    best = 0.0
    block = max(1, _DEVIATION_BLOCK // (len(polyline) - 1))
    for start in range(0, len(order), block):
        chosen = order[start:start + block]
        if bound[chosen[0]] <= best:
            break
        best = max(best, float(deviation_from_polyline(points[chosen], polyline).max()))
    return best
