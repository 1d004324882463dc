"""Sight tables: which obstacles a sight line from a sensor can meet, per direction, and where
(docs/method.md section 2).

The sensor kernel (`view_rules.sensor_masks`) asks the occlusion rule (`occlusion`) for every
point in a cone. To keep that cheap, each sensor pose gets a table: per angular bin around c,
the obstacles in that direction with how near they begin and from how far they surely block,
so most points are decided by one or two comparisons and only those at an obstacle's own depth
get the rule's test. A static sensor's table is exact and built once, when the scenario is
packed; a moving sensor's is cheaper and built for every pose.
"""

from __future__ import annotations

import numba
import numpy as np

from dubious_sim.observers.occlusion import convex_blocks, crossing_inside, pose_gaps

STATIC_BINS = 1024
"""Angular bins of a static sensor's table, built once per packed scenario: fine bins leave
few points near an obstacle's silhouette, where only the exact test decides."""
MAX_TABLE_ENTRIES = 2**20
"""Cap on sensors x bins x obstacles of the static tables (24 bytes each): with many sensors
and obstacles the bins get coarser (a power of two, at least `MOVING_BINS`)."""
MOVING_BINS = 64
"""Angular bins of a moving sensor's table, built for every pose (each step of a schedule)."""


@numba.njit(cache=True)
def pseudo_angle(dx, dy):  # pragma: no cover - compiled
    """A cheap monotone stand-in for the direction's angle, in [0, 4] (a quarter turn per unit,
    opposite directions 2 apart; 4 only by rounding just below the +x axis, which
    `angular_bin` puts in the last bin). 0 for the zero vector. Written with selects, not
    branches: directions come in no order, and mispredicted branches cost more than the rest."""
    size = abs(dx) + abs(dy)
    t = dy / size if size > 0.0 else 0.0  # in [-1, 1]
    half = 2.0 - t if dx < 0.0 else t  # (-1, 3)
    return half + 4.0 if half < 0.0 else half


@numba.njit(cache=True)
def angular_bin(angle, n_bins):  # pragma: no cover - compiled
    """The bin, 0 to n_bins - 1, of a pseudo-angle."""
    k = int(angle * (n_bins / 4.0))
    return k if k < n_bins else n_bins - 1


@numba.njit(cache=True)
def _direction(angle):  # pragma: no cover - compiled
    """A vector (not unit) whose pseudo-angle is `angle`, in [0, 4]."""
    quarter = int(angle) % 4
    a = angle - int(angle)
    if quarter == 0:
        return 1.0 - a, a
    if quarter == 1:
        return -a, 1.0 - a
    if quarter == 2:
        return a - 1.0, -a
    return a, a - 1.0


@numba.njit(cache=True)
def _extent(cx, cy, poly, count, n_bins, angles):  # pragma: no cover - compiled
    """An obstacle seen from c: (first bin, number of bins (wrapping), its distance from c
    squared (0 if c is inside or on it), its farthest vertex's squared distance).

    Its bins are those of its vertices' arc (the complement of the widest gap between their
    sorted directions), widened by one bin each way against rounding; every bin when c is
    inside or on it, or when the vertices do not fit in less than a half turn."""
    nearest, farthest = np.inf, 0.0
    for e in range(count):
        f = e + 1 if e + 1 < count else 0
        ax, ay = poly[e, 0], poly[e, 1]
        ex, ey = poly[f, 0] - ax, poly[f, 1] - ay
        rx, ry = cx - ax, cy - ay
        length2 = ex * ex + ey * ey
        s = min(max((rx * ex + ry * ey) / length2, 0.0), 1.0) if length2 > 0.0 else 0.0
        gx, gy = rx - s * ex, ry - s * ey
        nearest = min(nearest, gx * gx + gy * gy)
        farthest = max(farthest, rx * rx + ry * ry)
        angles[e] = pseudo_angle(-rx, -ry)
    if crossing_inside(cx, cy, poly, count):
        return 0, n_bins, 0.0, farthest
    if nearest == 0.0 or n_bins == 1:
        return 0, n_bins, nearest, farthest
    for i in range(1, count):  # insertion sort: a handful of vertices
        a, m = angles[i], i
        while m > 0 and angles[m - 1] > a:
            angles[m] = angles[m - 1]
            m -= 1
        angles[m] = a
    widest, after = angles[0] + 4.0 - angles[count - 1], 0
    for i in range(1, count):
        if angles[i] - angles[i - 1] > widest:
            widest, after = angles[i] - angles[i - 1], i
    if widest <= 2.0:
        return 0, n_bins, nearest, farthest
    first = angular_bin(angles[after], n_bins)
    last = angular_bin(angles[after - 1 if after > 0 else count - 1], n_bins)
    return (first - 1) % n_bins, min((last - first) % n_bins + 3, n_bins), nearest, farthest


@numba.njit(cache=True)
def _clip(cx, cy, poly, count, ux, uy, vx, vy, a, b):  # pragma: no cover - compiled
    """Sutherland-Hodgman: the polygon's part in the wedge from direction u counter-clockwise to
    v (less than a half turn) about c, relative to c, left in a[:n]; returns n (0: none).

    On a non-convex polygon it may add edges along the wedge's rays; their points are no nearer
    or farther from c than their ends, so distances from c stay those of the true part.

    Args:
        a, b: scratch, (2 V_max + 4, 2) each.
    """
    n = count
    for i in range(n):
        a[i, 0], a[i, 1] = poly[i, 0] - cx, poly[i, 1] - cy
    for side in range(2):
        # Keep cross(u, p) >= 0 (left of u), then cross(p, v) >= 0 (right of v).
        nx, ny = (-uy, ux) if side == 0 else (vy, -vx)
        m = 0
        for i in range(n):
            j = i + 1 if i + 1 < n else 0
            pi = nx * a[i, 0] + ny * a[i, 1]
            pj = nx * a[j, 0] + ny * a[j, 1]
            if pi >= 0.0:
                b[m, 0], b[m, 1] = a[i, 0], a[i, 1]
                m += 1
            if (pi >= 0.0) != (pj >= 0.0):
                t = pi / (pi - pj)
                b[m, 0] = a[i, 0] + t * (a[j, 0] - a[i, 0])
                b[m, 1] = a[i, 1] + t * (a[j, 1] - a[i, 1])
                m += 1
        n = m
        for i in range(n):
            a[i, 0], a[i, 1] = b[i, 0], b[i, 1]
        if n == 0:
            return 0
    return n


@numba.njit(cache=True)
def _near_far(a, n):  # pragma: no cover - compiled
    """Nearest and farthest squared distance from the origin of the polygon a[:n]."""
    nearest, farthest = np.inf, 0.0
    for i in range(n):
        j = i + 1 if i + 1 < n else 0
        ex, ey = a[j, 0] - a[i, 0], a[j, 1] - a[i, 1]
        rx, ry = -a[i, 0], -a[i, 1]
        length2 = ex * ex + ey * ey
        s = min(max((rx * ex + ry * ey) / length2, 0.0), 1.0) if length2 > 0.0 else 0.0
        gx, gy = rx - s * ex, ry - s * ey
        nearest = min(nearest, gx * gx + gy * gy)
        farthest = max(farthest, a[i, 0] * a[i, 0] + a[i, 1] * a[i, 1])
    return nearest, farthest


@numba.njit(cache=True)
def _front_far(cx, cy, poly, count, ux, uy, vx, vy):  # pragma: no cover - compiled
    """The farthest squared distance from c of a convex polygon's front (its edges that face c,
    or are seen edge-on) within the wedge from direction u counter-clockwise to v: every ray of
    the wedge that meets the polygon has entered it no farther. 0 when c is inside.

    The front is taken from the polygon's own edges, each clipped to the wedge, so that no
    clipping edge along a ray (which faces c only by rounding) counts."""
    area2 = 0.0
    for i in range(count):
        j = i + 1 if i + 1 < count else 0
        area2 += poly[i, 0] * poly[j, 1] - poly[j, 0] * poly[i, 1]
    farthest = 0.0
    for i in range(count):
        j = i + 1 if i + 1 < count else 0
        ax, ay = poly[i, 0] - cx, poly[i, 1] - cy
        bx, by = poly[j, 0] - cx, poly[j, 1] - cy
        ex, ey = bx - ax, by - ay
        if area2 * (ex * -ay - ey * -ax) > 0.0:
            continue  # c on the inner side of this edge's line: a back edge
        # The edge's t in [0, 1] with cross(u, p) >= 0 and cross(p, v) >= 0.
        low, high = 0.0, 1.0
        for side in range(2):
            nx, ny = (-uy, ux) if side == 0 else (vy, -vx)
            at, rate = nx * ax + ny * ay, nx * ex + ny * ey  # at + t rate >= 0
            if rate > 0.0:
                low = max(low, -at / rate)
            elif rate < 0.0:
                high = min(high, -at / rate)
            elif at < 0.0:
                low, high = 1.0, 0.0
        if low > high:
            continue
        for t in (low, high):
            px, py = ax + t * ex, ay + t * ey
            farthest = max(farthest, px * px + py * py)
    return farthest


@numba.njit(cache=True)
def sight_table(cx, cy, polygons, counts, convex, normals, gaps, eroded, n_bins, exact,
                starts, table_q, table_near2, table_far2):  # pragma: no cover - compiled
    """The obstacles a sight line from c can meet, per angular bin of its direction.

    Bin k lists entries (obstacle q, near2, far2), nearest first: a point of the bin nearer
    than sqrt(near2) cannot reach q; one farther than sqrt(far2) is surely blocked by q; in
    between the rule decides (`convex_blocks`, `general_blocks`). The bounds hold for the bin
    and its two neighbours, so a point that rounding puts in the next bin is still right.

    exact: near2 is the nearest point of the obstacle's part in bins k - 1 to k + 1. far2 is
    finite only for a convex obstacle that blocks both edge rays of those bins (then it blocks
    every ray between them: the directions that meet its deep interior form a convex cone; the
    rays are tested by `convex_blocks` itself): the farthest point of its deep interior's front
    in those bins, where every such ray has entered it. Not exact: the whole obstacle's
    distance, and far2 = inf (cheap, for a pose per step).

    Args:
        cx, cy: the sensor, [m].
        polygons, counts, convex, normals: the view-blocking obstacles; gaps: `pose_gaps`.
        eroded: each convex obstacle's deep interior, its edges moved inwards by its band,
            (Q, V_max, 2), [m].
        n_bins: M (1 lists every obstacle in one bin); exact: see above (needs M >= 8).
        starts: out, (M + 1,): bin k is entries starts[k] to starts[k + 1].
        table_q, table_near2, table_far2: out, (M * Q,) each, [m^2].
    """
    n_obstacles, v_max = polygons.shape[0], polygons.shape[1]
    angles = np.empty(v_max)
    a, b = np.empty((2 * v_max + 4, 2)), np.empty((2 * v_max + 4, 2))
    lo = np.empty(n_obstacles, dtype=np.int64)
    span = np.empty(n_obstacles, dtype=np.int64)
    near_all, far_all = np.empty(n_obstacles), np.empty(n_obstacles)
    for q in range(n_obstacles):
        lo[q], span[q], near_all[q], far_all[q] = _extent(cx, cy, polygons[q], counts[q],
                                                           n_bins, angles)
    for k in range(n_bins + 1):
        starts[k] = 0
    for q in range(n_obstacles):
        for i in range(span[q]):
            starts[(lo[q] + i) % n_bins + 1] += 1
    for k in range(n_bins):
        starts[k + 1] += starts[k]
    fill = starts[:n_bins].copy()
    for q in range(n_obstacles):
        reach = 2.0 * np.sqrt(far_all[q])
        for i in range(span[q]):
            k = (lo[q] + i) % n_bins
            near2, far2 = near_all[q], np.inf
            if exact:
                ux, uy = _direction(4.0 * ((k - 1) % n_bins) / n_bins)
                vx, vy = _direction(4.0 * ((k + 2) % n_bins) / n_bins)
                n = _clip(cx, cy, polygons[q], counts[q], ux, uy, vx, vy, a, b)
                if n == 0:
                    continue  # no part of it in these bins
                near2 = 0.0 if near_all[q] == 0.0 else _near_far(a, n)[0]  # 0: c inside or on
                if convex[q]:
                    su = reach / np.sqrt(ux * ux + uy * uy)
                    sv = reach / np.sqrt(vx * vx + vy * vy)
                    if (convex_blocks(ux * su, uy * su, normals, gaps, q, counts[q])
                            and convex_blocks(vx * sv, vy * sv, normals, gaps, q, counts[q])):
                        # A point's |p - c|^2 is rounded too: a margin.
                        far2 = _front_far(cx, cy, eroded[q], counts[q], ux, uy, vx,
                                          vy) * (1.0 + 1e-9) + 1e-300
            e = fill[k]  # insertion, nearest first
            while e > starts[k] and table_near2[e - 1] > near2:
                table_q[e], table_near2[e], table_far2[e] = (table_q[e - 1], table_near2[e - 1],
                                                             table_far2[e - 1])
                e -= 1
            table_q[e], table_near2[e], table_far2[e] = q, near2, far2
            fill[k] += 1
    # Bins whose entries were skipped (no part in them) end early: close the gaps.
    for k in range(n_bins):
        for e in range(fill[k], starts[k + 1]):
            table_q[e], table_near2[e], table_far2[e] = -1, np.inf, np.inf


@numba.njit(cache=True)
def sight_tables(poses, polygons, counts, convex, normals, offsets, eroded, exact, gaps,
                 starts, table_q, table_near2, table_far2):  # pragma: no cover - compiled
    """`pose_gaps` and a `sight_table` for each of P poses.

    Args:
        poses: (P, 4), c_x and c_y first, [m].
        polygons, counts, convex, normals, offsets, eroded: the view-blocking obstacles.
        exact: see `sight_table`.
        gaps, starts, table_q, table_near2, table_far2: out, (P, ...) each: one table per pose,
            of starts.shape[1] - 1 bins (see `pose_gaps`, `sight_table`).
    """
    for s in range(poses.shape[0]):
        pose_gaps(poses[s, 0], poses[s, 1], normals, offsets, counts, gaps[s])
        sight_table(poses[s, 0], poses[s, 1], polygons, counts, convex, normals, gaps[s],
                    eroded, starts.shape[1] - 1, exact, starts[s], table_q[s],
                    table_near2[s], table_far2[s])
