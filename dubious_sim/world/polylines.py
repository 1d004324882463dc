"""The distance of points to a polyline, numpy only: how far a timed trajectory strays from its
waypoints (execution), the depth of a point inside a region (observers' uncertain views), how
far a label's place is from the other paths (review)."""

from __future__ import annotations

import numpy as np

BLOCK = 1 << 18
"""Points x segments per block of `distance_to_polyline`."""


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Distance of each point (T, 2) to the polyline (N, 2), N >= 1, shape (T,), [m]
    (a closed ring: its first vertex repeated at the end).

    In blocks of points, so that the (block, N - 1, 2) temporaries stay small however many
    points (600 000 samples against 999 segments would otherwise take 10 GB).
    """
    points = np.asarray(points, dtype=float)
    a, d = polyline[:-1], np.diff(polyline, axis=0)
    if len(d) == 0:
        return np.linalg.norm(points - polyline[0], axis=1)
    length2 = np.maximum(np.einsum("sk,sk->s", d, d), 1e-300)
    out = np.empty(len(points))
    block = max(1, BLOCK // len(d))
    for start in range(0, len(points), block):
        rel = points[start:start + block, None, :] - a[None]  # (B, S, 2)
        s = np.einsum("tsk,sk->ts", rel, d) / length2
        gap = rel - np.clip(s, 0.0, 1.0)[..., None] * d[None]
        out[start:start + block] = np.sqrt(np.einsum("tsk,tsk->ts", gap, gap).min(axis=1))
    return out
