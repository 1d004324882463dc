"""The compiled rules of what an observer sees: one numba kernel per observer model.

These are the only definitions of the rules (docs/method.md section 2); `visibility` packs a
scenario for them and every consumer (beliefs, scores, the DUBIOUS cost, the direct planner,
live beliefs) takes its masks from there. Every kernel works on a batch of paths (B, N, 2) and
writes into a mask (O, B, N) the caller owns, so one call serves all observers of a model.

Closed sets with a boundary band: a point within `tol` of a region's edge is on it (visible); a
point within `tol` of a sensor's range circle or of its cone's edges is on them (visible); a
sight line is occluded only where it passes deeper than the obstacle's own `tol` inside it, so
one that touches an obstacle, grazes a corner or runs along an edge is not. The bands (about
1e-9 of the shape's size) keep the answer on exact boundaries unchanged when a scenario is moved
rigidly and rounded. No fastmath anywhere: the paper's plans depend on these bits.
"""

from __future__ import annotations

import numba
import numpy as np

# ----------------------------------------------------------------------------------------------
# Region observers: the paper's model, a closed simple polygon.


@numba.njit(cache=True)
def crossing_inside(px, py, poly, count):  # pragma: no cover - compiled
    """Even-odd crossing number of (px, py) against the first `count` vertices of `poly`."""
    inside = False
    for e in range(count):
        ax, ay = poly[e, 0], poly[e, 1]
        f = e + 1 if e + 1 < count else 0
        bx, by = poly[f, 0], poly[f, 1]
        ey = by - ay
        # Half-open in y so that a vertex counts once.
        if ey != 0.0 and ((ay > py) != (by > py)) and (px - ax < (py - ay) * ((bx - ax) / ey)):
            inside = not inside
    return inside


@numba.njit(cache=True)
def in_region(px, py, poly, count, tol, xmin, ymin, xmax, ymax):  # pragma: no cover - compiled
    """The closed point-in-polygon rule with its boundary band (docs/method.md section 2).

    Args:
        px, py: the point, [m].
        poly: vertices (V_max, 2), [m]; the first `count` are used, ring not repeated.
        count: number of vertices.
        tol: boundary band, [m] (`visibility.edge_tolerance`).
        xmin, ymin, xmax, ymax: bounding box widened by `tol`, [m]; for an axis-aligned
            rectangle this box alone decides (`region_masks`).
    """
    if not (xmin <= px <= xmax and ymin <= py <= ymax):
        return False
    tol2 = tol * tol
    inside = False
    on_edge = False
    for e in range(count):
        ax, ay = poly[e, 0], poly[e, 1]
        f = e + 1 if e + 1 < count else 0
        bx, by = poly[f, 0], poly[f, 1]
        ex, ey = bx - ax, by - ay
        rx, ry = px - ax, py - ay
        if ey != 0.0:
            if ((ay > py) != (by > py)) and (rx < ry * (ex / ey)):
                inside = not inside
        # On the edge: squared distance to the segment within the band (a repeated vertex is
        # a zero-length edge: the distance to the vertex).
        length2 = ex * ex + ey * ey
        s = min(max((rx * ex + ry * ey) / length2, 0.0), 1.0) if length2 > 0.0 else 0.0
        dx, dy = rx - s * ex, ry - s * ey
        if dx * dx + dy * dy <= tol2:
            on_edge = True
    return inside or on_edge


@numba.njit(cache=True, nogil=True)
def region_masks(points, polygons, counts, tolerances, boxes, rectangles, rows,
                 out):  # pragma: no cover - compiled
    """out[rows[r], b, j] = point (b, j) lies in region r, for every region observer r.

    Args:
        points: (B, N, 2), [m], C-contiguous.
        polygons: (R, V_max, 2), zero-padded; counts (R,); tolerances (R,); boxes (R, 4)
            widened [xmin, ymin, xmax, ymax] (see `in_region`); rectangles (R,) bool: the
            region is an axis-aligned rectangle and its widened box alone decides.
        rows: row of each region observer in `out`, (R,) int.
        out: (O, B, N) bool, C-contiguous, written in place.
    """
    flat = points.reshape(-1)  # x0, y0, x1, y1, ...: one flat loop over the points
    n_points = flat.shape[0] // 2
    rows_out = out.reshape(out.shape[0], -1)
    for r in range(polygons.shape[0]):
        row_out = rows_out[rows[r]]
        poly, count, tol = polygons[r], counts[r], tolerances[r]
        xmin, ymin, xmax, ymax = boxes[r, 0], boxes[r, 1], boxes[r, 2], boxes[r, 3]
        if rectangles[r]:
            # The widened box alone, the paper's every region: a loop without branches, which
            # the compiler runs in SIMD lanes (products of the comparisons, not `and`).
            for i in range(n_points):
                x, y = flat[2 * i], flat[2 * i + 1]
                row_out[i] = (xmin <= x) * (x <= xmax) * (ymin <= y) * (y <= ymax)
            continue
        for i in range(n_points):
            row_out[i] = in_region(flat[2 * i], flat[2 * i + 1], poly, count, tol,
                                   xmin, ymin, xmax, ymax)


# ----------------------------------------------------------------------------------------------
# Occlusion: does the sight line c -> p pass deeper than the band inside an obstacle?


@numba.njit(cache=True)
def convex_blocks(cx, cy, dx, dy, normals, offsets, count):  # pragma: no cover - compiled
    """Some point c + t d, t in [0, 1], lies in a convex obstacle deeper than its band.

    Inside a convex polygon the distance to the boundary is the smallest distance to an edge's
    line, so "deeper than tol" is the intersection of the edges' inner half-planes, each moved
    inwards by tol: n_e . q > n_e . a_e + tol. Clipping the segment by them (Cyrus-Beck) gives
    an open interval of t; it must meet [0, 1].

    Args:
        cx, cy: the sensor, [m]; dx, dy: p - c, [m].
        normals: inward unit normals (V_max, 2); zero for a zero-length edge.
        offsets: n_e . a_e + tol, (V_max,), [m]; -inf for a zero-length edge.
        count: number of edges.
    """
    low, high = -np.inf, np.inf
    for e in range(count):
        nx, ny = normals[e, 0], normals[e, 1]
        rate = nx * dx + ny * dy
        gap = offsets[e] - (nx * cx + ny * cy)  # n.(c + t d) > offset  <=>  t * rate > gap
        if rate > 0.0:
            low = max(low, gap / rate)
        elif rate < 0.0:
            high = min(high, gap / rate)
        elif gap >= 0.0:
            return False  # parallel to the edge and not deeper than the band: never inside
        if low >= high or low >= 1.0 or high <= 0.0:
            return False
    return True


@numba.njit(cache=True)
def _slab(value, rate, lower, upper):  # pragma: no cover - compiled
    """The t with lower <= value + t * rate <= upper, as (low, high); empty if low > high."""
    if rate == 0.0:
        return (-np.inf, np.inf) if lower <= value <= upper else (np.inf, -np.inf)
    t0, t1 = (lower - value) / rate, (upper - value) / rate
    return (t0, t1) if t0 <= t1 else (t1, t0)


@numba.njit(cache=True)
def _disc(cx, cy, dx, dy, qx, qy, tol):  # pragma: no cover - compiled
    """The t with |c + t d - q| <= tol, as (low, high); empty if low > high."""
    rx, ry = cx - qx, cy - qy
    a = dx * dx + dy * dy
    c = rx * rx + ry * ry - tol * tol
    if a == 0.0:
        return (-np.inf, np.inf) if c <= 0.0 else (np.inf, -np.inf)
    half_b = dx * rx + dy * ry
    disc = half_b * half_b - a * c
    if disc < 0.0:
        return (np.inf, -np.inf)
    root = np.sqrt(disc)
    return ((-half_b - root) / a, (-half_b + root) / a)


@numba.njit(cache=True)
def _capsule(cx, cy, dx, dy, ax, ay, bx, by, tol):  # pragma: no cover - compiled
    """The t at which c + t d lies within tol of the edge [a, b] (a convex capsule, so an
    interval): the union of the two end discs and the band along the edge."""
    low, high = _disc(cx, cy, dx, dy, ax, ay, tol)
    l1, h1 = _disc(cx, cy, dx, dy, bx, by, tol)
    if l1 <= h1:
        low, high = min(low, l1), max(high, h1)
    ex, ey = bx - ax, by - ay
    length = np.sqrt(ex * ex + ey * ey)
    if length > 0.0:
        nx, ny = -ey / length, ex / length
        rx, ry = cx - ax, cy - ay
        l2, h2 = _slab(nx * rx + ny * ry, nx * dx + ny * dy, -tol, tol)
        l3, h3 = _slab((ex * rx + ey * ry) / length, (ex * dx + ey * dy) / length, 0.0, length)
        l2, h2 = max(l2, l3), min(h2, h3)
        if l2 <= h2:
            low, high = min(low, l2), max(high, h2)
    return low, high


@numba.njit(cache=True)
def general_blocks(cx, cy, dx, dy, poly, count, tol, lows, highs):  # pragma: no cover
    """Some point c + t d, t in [0, 1], lies in a simple polygon deeper than its band.

    Exact for any simple polygon: the t within tol of some edge form a union of intervals (one
    capsule per edge); every gap between them is a piece of the segment that meets no edge, so
    it lies wholly inside or wholly outside, and its midpoint (farther than tol from every edge)
    decides by the crossing number.

    Args:
        cx, cy: the sensor, [m]; dx, dy: p - c, [m].
        poly: vertices (V_max, 2), [m]; count: number of vertices.
        tol: the obstacle's band, [m].
        lows, highs: scratch space, (V_max,) each.
    """
    m = 0
    for e in range(count):
        f = e + 1 if e + 1 < count else 0
        low, high = _capsule(cx, cy, dx, dy, poly[e, 0], poly[e, 1], poly[f, 0], poly[f, 1], tol)
        low, high = max(low, 0.0), min(high, 1.0)
        if low > high:
            continue
        # Insertion sort by the start of the interval: a handful of edges.
        i = m
        while i > 0 and lows[i - 1] > low:
            lows[i], highs[i] = lows[i - 1], highs[i - 1]
            i -= 1
        lows[i], highs[i] = low, high
        m += 1
    # The gaps between the sorted intervals, and after the last one: [0, 1] minus the band.
    covered = 0.0
    for i in range(m):
        if lows[i] > covered:
            t = 0.5 * (covered + lows[i])
            if crossing_inside(cx + t * dx, cy + t * dy, poly, count):
                return True
        covered = max(covered, highs[i])
    if covered < 1.0:
        t = 0.5 * (covered + 1.0)
        if crossing_inside(cx + t * dx, cy + t * dy, poly, count):
            return True
    return False


@numba.njit(cache=True)
def occluded(cx, cy, px, py, polygons, counts, convex, normals, offsets, tolerances, boxes,
             lows, highs):  # pragma: no cover - compiled
    """The sight line c -> p passes deeper than the band inside some view-blocking obstacle.

    Args:
        cx, cy: the sensor, [m]; px, py: the point, [m].
        polygons: view-blocking obstacles (Q, V_max, 2); counts (Q,); convex (Q,) bool;
            normals (Q, V_max, 2) and offsets (Q, V_max) for the convex ones (`convex_blocks`);
            tolerances (Q,), [m]; boxes (Q, 4) bounding boxes [xmin, ymin, xmax, ymax].
        lows, highs: scratch space, (V_max,) each.
    """
    dx, dy = px - cx, py - cy
    xlo, xhi = min(cx, px), max(cx, px)
    ylo, yhi = min(cy, py), max(cy, py)
    for q in range(polygons.shape[0]):
        # Outside its bounding box the segment cannot be inside the obstacle.
        if xhi < boxes[q, 0] or xlo > boxes[q, 2] or yhi < boxes[q, 1] or ylo > boxes[q, 3]:
            continue
        if convex[q]:
            if convex_blocks(cx, cy, dx, dy, normals[q], offsets[q], counts[q]):
                return True
        elif general_blocks(cx, cy, dx, dy, polygons[q], counts[q], tolerances[q], lows, highs):
            return True
    return False


# ----------------------------------------------------------------------------------------------
# Sensors: a cone of fov and range, occluded by obstacles.


@numba.njit(cache=True)
def in_cone(vx, vy, ux, uy, reach, half_sin, half_cos, full, tol):  # pragma: no cover
    """v = p - c lies in the closed cone |v| <= range, angle(v, u) <= fov / 2, band included.

    Args:
        vx, vy: p - c, [m]; ux, uy: unit heading.
        reach: range + tol, [m].
        half_sin, half_cos: sin and cos of fov / 2.
        full: fov = 360 deg (every direction; sin(pi) is not exactly 0).
        tol: band, [m]: within tol of an edge of the cone counts as on it.
    """
    d2 = vx * vx + vy * vy
    if d2 > reach * reach:
        return False
    if full:
        return True
    along = vx * ux + vy * uy
    across = abs(vx * uy - vy * ux)
    # |v| sin(fov/2 - angle(v, u)): >= 0 inside the cone, and minus the distance to the edge's
    # line outside it (near the edge's ray, i.e. where v points along the edge).
    side = along * half_sin - across * half_cos
    if side >= 0.0:
        return True
    if side >= -tol and along * half_cos + across * half_sin >= 0.0:
        return True
    return d2 <= tol * tol  # next to the apex


@numba.njit(cache=True, nogil=True)
def sensor_masks(points, poses, ranges, half_sin, half_cos, full, tolerances, rows,
                 polygons, counts, convex, normals, offsets, obstacle_tolerances, boxes,
                 out):  # pragma: no cover - compiled
    """out[rows[s], b, j] = sensor s sees point (b, j) (docs/method.md section 2).

    Visible iff |p - c| <= range, angle(p - c, heading) <= fov / 2 and the sight line c -> p is
    not occluded (`occluded`), each with its band.

    Args:
        points: (B, N, 2), [m].
        poses: (S, B_p, N_p, 4): c_x, c_y, cos(heading), sin(heading) per sensor, with B_p in
            {1, B} and N_p in {1, N} (a static sensor has one pose; a moving one has a pose per
            step, or per point).
        ranges, half_sin, half_cos, full, tolerances: per sensor (S,) (see `in_cone`).
        rows: row of each sensor in `out`, (S,) int.
        polygons, counts, convex, normals, offsets, obstacle_tolerances, boxes: the
            view-blocking obstacles (see `occluded`).
        out: (O, B, N) bool, written in place.
    """
    lows = np.empty(polygons.shape[1])
    highs = np.empty(polygons.shape[1])
    per_path, per_step = poses.shape[1] > 1, poses.shape[2] > 1
    for s in range(poses.shape[0]):
        row, tol = rows[s], tolerances[s]
        reach = ranges[s] + tol
        for b in range(points.shape[0]):
            bp = b if per_path else 0
            for j in range(points.shape[1]):
                jp = j if per_step else 0
                cx, cy = poses[s, bp, jp, 0], poses[s, bp, jp, 1]
                px, py = points[b, j, 0], points[b, j, 1]
                seen = in_cone(px - cx, py - cy, poses[s, bp, jp, 2], poses[s, bp, jp, 3],
                               reach, half_sin[s], half_cos[s], full[s], tol)
                if seen:
                    seen = not occluded(cx, cy, px, py, polygons, counts, convex, normals,
                                        offsets, obstacle_tolerances, boxes, lows, highs)
                out[row, b, j] = seen
