"""Distances from points and segments to the obstacles, compiled (docs/method.md section 9).

The planner asks these questions for every rollout at every iteration, so they are numba
kernels over plain arrays, with each obstacle's bounding box as a cheap lower bound that skips
obstacles farther away than the nearest one found so far. No shapely inside; tests check every
kernel against shapely's exact distances.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from dubious_sim.world.scenario import Obstacle


@dataclass(frozen=True, eq=False)  # identity: one per world record (`precomputed`)
class ObstacleArrays:
    """The obstacles packed for the kernels (read-only arrays)."""

    vertices: np.ndarray
    """Polygon vertices per obstacle, counter-clockwise, zero-padded, shape (M, V_max, 2), [m]."""
    counts: np.ndarray
    """Vertices used per obstacle, int, shape (M,)."""
    boxes: np.ndarray
    """Bounding box per obstacle [xmin, ymin, xmax, ymax], shape (M, 4), [m]."""

    @property
    def count(self) -> int:
        """Number of obstacles M."""
        return int(self.counts.shape[0])


def pack(obstacles: tuple[Obstacle, ...]) -> ObstacleArrays:
    """The obstacles as arrays, each ring turned counter-clockwise (made once per world,
    with its free space: `free_space.build`)."""
    v_max = max((len(o.polygon) for o in obstacles), default=1)
    vertices = np.zeros((len(obstacles), v_max, 2))
    counts = np.zeros(len(obstacles), dtype=np.int64)
    boxes = np.zeros((len(obstacles), 4))
    for k, obstacle in enumerate(obstacles):
        ring = obstacle.array
        x, y = ring[:, 0], ring[:, 1]
        # Shoelace: a negative signed area is a clockwise ring.
        if float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)) < 0.0:
            ring = ring[::-1]
        vertices[k, : len(ring)] = ring
        counts[k] = len(ring)
        boxes[k] = [x.min(), y.min(), x.max(), y.max()]
    return ObstacleArrays(vertices=vertices, counts=counts, boxes=boxes)


def point_clearance(arrays: ObstacleArrays, points: np.ndarray, *,
                    cutoff: float = np.inf) -> np.ndarray:
    """Signed distance from each point to the nearest obstacle, [m]: inside one, minus the
    depth into it (the deepest one where obstacles overlap).

    Args:
        arrays: from `pack`.
        points: shape (..., 2), [m].
        cutoff: distances above this are reported as `cutoff` (skips far obstacles), [m].

    Returns:
        Shape (...); `cutoff` (inf by default) when there are no obstacles.
    """
    p = np.ascontiguousarray(points, dtype=float)
    flat = p.reshape(-1, 2)
    out = _point_clearance(flat, arrays.vertices, arrays.counts, arrays.boxes, float(cutoff))
    return out.reshape(p.shape[:-1])


def segment_clearance(arrays: ObstacleArrays, starts: np.ndarray, ends: np.ndarray, *,
                      cutoff: float = np.inf) -> np.ndarray:
    """Distance from each segment [a, b] to the nearest obstacle, 0 if it touches one, [m].

    Args:
        arrays: from `pack`.
        starts: segment starts a, shape (..., 2), [m].
        ends: segment ends b, same shape, [m].
        cutoff: distances above this are reported as `cutoff`, [m].

    Returns:
        Shape (...).
    """
    a = np.ascontiguousarray(starts, dtype=float)
    b = np.ascontiguousarray(np.broadcast_to(ends, a.shape), dtype=float)
    out = _segment_clearance(a.reshape(-1, 2), b.reshape(-1, 2), arrays.vertices, arrays.counts,
                             arrays.boxes, float(cutoff))
    return out.reshape(a.shape[:-1])


def path_clearance(arrays: ObstacleArrays, paths: np.ndarray, *,
                   cutoff: float = np.inf) -> np.ndarray:
    """Distance of every segment [q_j, q_{j+1}] of paths to the obstacles.

    Args:
        arrays: from `pack`.
        paths: shape (..., N, 2), [m].
        cutoff: distances above this are reported as `cutoff`, [m].

    Returns:
        Shape (..., N - 1), [m].
    """
    p = np.asarray(paths, dtype=float)
    return segment_clearance(arrays, p[..., :-1, :], p[..., 1:, :], cutoff=cutoff)


# ----------------------------------------------------------------------------------------------
# Kernels
#
# Every helper is inlined into its caller and reads the packed arrays by index (no array views):
# a call boundary or a view per point costs more than the arithmetic it guards.


@numba.njit(cache=True, inline="always", error_model="numpy")
def _point_segment_sq(px, py, ax, ay, bx, by):  # pragma: no cover - compiled
    ex, ey = bx - ax, by - ay
    rx, ry = px - ax, py - ay
    length2 = ex * ex + ey * ey
    s = 0.0
    if length2 > 0.0:
        s = min(max((rx * ex + ry * ey) / length2, 0.0), 1.0)
    dx, dy = rx - s * ex, ry - s * ey
    return dx * dx + dy * dy


@numba.njit(cache=True, inline="always", error_model="numpy")
def _inside(px, py, vertices, k, count):  # pragma: no cover - compiled
    # Crossing number; on the boundary either answer is right, the distance there is 0.
    inside = False
    for e in range(count):
        f = e + 1 if e + 1 < count else 0
        ax, ay = vertices[k, e, 0], vertices[k, e, 1]
        bx, by = vertices[k, f, 0], vertices[k, f, 1]
        if (ay > py) != (by > py):
            if px - ax < (py - ay) * (bx - ax) / (by - ay):
                inside = not inside
    return inside


@numba.njit(cache=True, inline="always", error_model="numpy")
def may_be_nearer(lox, loy, hix, hiy, boxes, k, best):  # pragma: no cover - compiled
    """Whether obstacle k can lie nearer than `best` to anything inside the box [lo, hi]: its
    bounding box is a lower bound on the distance (squared, no root). With `best` <= 0 (a
    point inside an obstacle already) only an obstacle whose box holds it can be deeper."""
    gx = max(max(boxes[k, 0] - hix, 0.0), lox - boxes[k, 2])
    gy = max(max(boxes[k, 1] - hiy, 0.0), loy - boxes[k, 3])
    gap2 = gx * gx + gy * gy
    return gap2 < best * best if best > 0.0 else gap2 == 0.0


@numba.njit(cache=True, inline="always", error_model="numpy")
def point_polygon_signed(px, py, vertices, k, count):  # pragma: no cover - compiled
    """Signed distance from (px, py) to obstacle k (negative inside), [m]."""
    best = np.inf
    for e in range(count):
        f = e + 1 if e + 1 < count else 0
        best = min(best, _point_segment_sq(px, py, vertices[k, e, 0], vertices[k, e, 1],
                                           vertices[k, f, 0], vertices[k, f, 1]))
    d = np.sqrt(best)
    return -d if _inside(px, py, vertices, k, count) else d


@numba.njit(cache=True, inline="always", error_model="numpy")
def _orientation(ax, ay, bx, by, cx, cy):  # pragma: no cover - compiled
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@numba.njit(cache=True, inline="always", error_model="numpy")
def segment_polygon_distance(ax, ay, bx, by, vertices, k, count):  # pragma: no cover
    """Distance from segment [a, b] to obstacle k, 0 if they touch or overlap, [m]."""
    if _inside(ax, ay, vertices, k, count) or _inside(bx, by, vertices, k, count):
        return 0.0
    best = np.inf
    for e in range(count):
        f = e + 1 if e + 1 < count else 0
        cx, cy = vertices[k, e, 0], vertices[k, e, 1]
        dx, dy = vertices[k, f, 0], vertices[k, f, 1]
        # A proper crossing has no endpoint near the other segment: test it apart. Touching
        # and collinear overlaps give a zero endpoint distance below.
        o1 = _orientation(ax, ay, bx, by, cx, cy)
        o2 = _orientation(ax, ay, bx, by, dx, dy)
        o3 = _orientation(cx, cy, dx, dy, ax, ay)
        o4 = _orientation(cx, cy, dx, dy, bx, by)
        if ((o1 > 0.0 and o2 < 0.0) or (o1 < 0.0 and o2 > 0.0)) and \
                ((o3 > 0.0 and o4 < 0.0) or (o3 < 0.0 and o4 > 0.0)):
            return 0.0
        best = min(best, _point_segment_sq(ax, ay, cx, cy, dx, dy),
                   _point_segment_sq(bx, by, cx, cy, dx, dy),
                   _point_segment_sq(cx, cy, ax, ay, bx, by),
                   _point_segment_sq(dx, dy, ax, ay, bx, by))
    return np.sqrt(best)


@numba.njit(cache=True, error_model="numpy")
def _point_clearance(points, vertices, counts, boxes, cutoff):  # pragma: no cover - compiled
    # The loop over obstacles is written out here, not in a helper: numba compiles a helper
    # that loops over the packed arrays several times slower than the same loop inline.
    out = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        px, py = points[i, 0], points[i, 1]
        best = cutoff
        for k in range(counts.shape[0]):
            if may_be_nearer(px, py, px, py, boxes, k, best):
                best = min(best, point_polygon_signed(px, py, vertices, k, counts[k]))
        out[i] = best
    return out


@numba.njit(cache=True, error_model="numpy")
def _segment_clearance(starts, ends, vertices, counts, boxes,
                       cutoff):  # pragma: no cover - compiled
    out = np.empty(starts.shape[0])
    for i in range(starts.shape[0]):
        ax, ay, bx, by = starts[i, 0], starts[i, 1], ends[i, 0], ends[i, 1]
        lox, hix = min(ax, bx), max(ax, bx)
        loy, hiy = min(ay, by), max(ay, by)
        best = cutoff
        for k in range(counts.shape[0]):
            if may_be_nearer(lox, loy, hix, hiy, boxes, k, best):
                best = min(best, segment_polygon_distance(ax, ay, bx, by, vertices, k,
                                                          counts[k]))
        out[i] = best
    return out
