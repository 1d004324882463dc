"""The compiled rules of what an observer sees: one numba kernel per observer model.

These are the only definitions of the rules (docs/method.md section 2); `view_model` packs a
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

from dubious_sim.observers import occlusion, sight_tables

# ----------------------------------------------------------------------------------------------
# Region observers: the paper's model, a closed simple polygon.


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
    inside = False
    for e in range(count):  # the crossing rule first: most points it decides alone
        ax, ay = poly[e, 0], poly[e, 1]
        f = e + 1 if e + 1 < count else 0
        bx, by = poly[f, 0], poly[f, 1]
        ex, ey = bx - ax, by - ay
        rx, ry = px - ax, py - ay
        if ey != 0.0:
            if ((ay > py) != (by > py)) and (rx < ry * (ex / ey)):
                inside = not inside
    if inside:
        return True
    # Outside: on an edge if within the band of it (squared distance to the segment; a
    # repeated vertex is a zero-length edge: the distance to the vertex). An edge whose box,
    # widened by twice the band, misses the point is farther than the band even after
    # rounding, so it is skipped: the same answer, without the division.
    tol2 = tol * tol
    pad = 2.0 * tol
    for e in range(count):
        ax, ay = poly[e, 0], poly[e, 1]
        f = e + 1 if e + 1 < count else 0
        bx, by = poly[f, 0], poly[f, 1]
        if (px < min(ax, bx) - pad or px > max(ax, bx) + pad
                or py < min(ay, by) - pad or py > max(ay, by) + pad):
            continue
        ex, ey = bx - ax, by - ay
        rx, ry = px - ax, py - ay
        length2 = ex * ex + ey * ey
        s = min(max((rx * ex + ry * ey) / length2, 0.0), 1.0) if length2 > 0.0 else 0.0
        dx, dy = rx - s * ex, ry - s * ey
        if dx * dx + dy * dy <= tol2:
            return True
    return False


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
            x, y = flat[2 * i], flat[2 * i + 1]
            # The box test here, before the call: most points are outside it, and the call
            # itself (nine arguments, per point) would cost more than the test.
            if xmin <= x <= xmax and ymin <= y <= ymax:
                row_out[i] = in_region(x, y, poly, count, tol, xmin, ymin, xmax, ymax)
            else:
                row_out[i] = False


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
def sensor_masks(points, poses, ranges, half_sin, half_cos, full, tolerances, sensor_moving,
                 rows, polygons, counts, convex, normals, offsets, obstacle_tolerances,
                 static_gaps, static_starts, static_q, static_near2, static_far2,
                 out):  # pragma: no cover - compiled
    """out[rows[s], b, j] = sensor s sees point (b, j) (docs/method.md section 2).

    Visible iff |p - c| <= range, angle(p - c, heading) <= fov / 2 (`in_cone`) and no
    view-blocking obstacle blocks the sight line c -> p (`occlusion`), each with its band.

    Args:
        points: (B, N, 2), [m].
        poses: (S, B_p, N_p, 4): c_x, c_y, cos(heading), sin(heading) per sensor, with B_p in
            {1, B} and N_p in {1, N} (one pose; a pose per step; a pose per point).
        ranges, half_sin, half_cos, full, tolerances: per sensor (S,) (see `in_cone`).
        sensor_moving: per sensor (S,) bool; a static sensor uses its sight table from the
            pack, a moving one gets a table per pose here.
        rows: row of each sensor in `out`, (S,) int.
        polygons, counts, convex, normals, offsets, obstacle_tolerances: the view-blocking
            obstacles (see `occlusion.convex_blocks`, `occlusion.general_blocks`).
        static_gaps, static_starts, static_q, static_near2, static_far2: each static sensor's
            sight table (`sight_tables.sight_tables`).
        out: (O, B, N) bool, written in place.
    """
    n_paths, n_steps = points.shape[0], points.shape[1]
    n_obstacles, v_max = polygons.shape[0], polygons.shape[1]
    pose_paths, pose_steps = poses.shape[1], poses.shape[2]
    lows, highs = np.empty(v_max), np.empty(v_max)
    for s in range(poses.shape[0]):
        row, tol = rows[s], tolerances[s]
        reach = ranges[s] + tol
        if sensor_moving[s] and n_obstacles > 0:
            # A table for each of its poses (each step, or each point: then one bin).
            bins = sight_tables.MOVING_BINS if pose_paths == 1 else 1
            n_poses = pose_paths * pose_steps
            g = np.empty((n_poses, n_obstacles, v_max))
            st = np.empty((n_poses, bins + 1), dtype=np.int64)
            tq = np.empty((n_poses, bins * n_obstacles), dtype=np.int64)
            tn = np.empty((n_poses, bins * n_obstacles))
            tf = np.empty((n_poses, bins * n_obstacles))
            sight_tables.sight_tables(poses[s].reshape(n_poses, 4), polygons, counts, convex,
                                   normals, offsets, polygons, False, g, st, tq, tn, tf)
        else:
            bins = static_starts.shape[1] - 1
            g, st, tq = static_gaps[s:s + 1], static_starts[s:s + 1], static_q[s:s + 1]
            tn, tf = static_near2[s:s + 1], static_far2[s:s + 1]
        for b in range(n_paths):
            bp = b if pose_paths > 1 else 0
            for j in range(n_steps):
                jp = j if pose_steps > 1 else 0
                cx, cy = poses[s, bp, jp, 0], poses[s, bp, jp, 1]
                dx, dy = points[b, j, 0] - cx, points[b, j, 1] - cy
                seen = in_cone(dx, dy, poses[s, bp, jp, 2], poses[s, bp, jp, 3], reach,
                               half_sin[s], half_cos[s], full[s], tol)
                if seen and n_obstacles > 0:
                    # The table's lookup and the rule, written out here: a call with this many
                    # arrays per point costs more than the test.
                    t = bp * pose_steps + jp if sensor_moving[s] else 0
                    d2 = dx * dx + dy * dy
                    k = sight_tables.angular_bin(sight_tables.pseudo_angle(dx, dy), bins)
                    for e in range(st[t, k], st[t, k + 1]):  # nearest first
                        if d2 < tn[t, e]:
                            break  # this obstacle and the rest begin farther than p
                        if d2 > tf[t, e]:
                            seen = False  # surely in its shadow
                            break
                        q = tq[t, e]
                        if convex[q]:
                            hit = occlusion.convex_blocks(dx, dy, normals, g[t], q, counts[q])
                        else:
                            hit = occlusion.general_blocks(cx, cy, dx, dy, polygons[q],
                                                           counts[q], obstacle_tolerances[q],
                                                           lows, highs)
                        if hit:
                            seen = False
                            break
                out[row, b, j] = seen
