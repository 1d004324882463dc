"""Geodesic distance to each goal in free space, d_G(q): the length of the shortest path from q
to G in F (docs/method.md section 9), exact and as a precomputed field.

Exact: d_G(q) = min over the visibility-graph nodes v that q sees of |q - v| + D_G(v) (|q - G|
if q sees G), with D_G(v) from Dijkstra on the graph of `shortest_paths` keeping exactly r.

The field, for the planner's hot loop: on a grid over E, each grid point stores its route, the
node its shortest path leaves it by (or G itself). A query point evaluates the exact route
lengths |q - v| + D_G(v) of its cell's four corners and blends them bilinearly: exact inside a
cell whose corners share a route, and where routes change within a cell (a shadow line, where
they agree in value and direction, or a line of equal detours) the blend errs by a small
fraction of the cell size. A point inside a grown obstacle gets its distance to the nearest
point of F plus that point's d_G.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from dubious_sim.world import clearance, shortest_paths
from dubious_sim.world.free_space import FreeSpace
from dubious_sim.world.shortest_paths import Graph, norm

MAX_GRID_POINTS = 2**17
"""Grid points per goal (the grid spacing follows from E's area), about 1 MB of routes."""
MIN_SPACING = 0.01
"""Finest grid spacing, [m]."""
UNREACHABLE_FACTOR = 100.0
"""d_G of a point with no path to G (a pocket of F walled off): this many times E's
diagonal, finite so that beliefs stay finite."""
COARSE_STEP = 8
"""Fine grid cells per coarse cell side: routes are found on the coarse grid first, and on the
fine one only in coarse cells near an obstacle or whose corners disagree."""
MIXED = -2
"""`GeodesicField.cells` entry of a cell whose corners have different routes."""
_PROJECTIONS = 4
"""Projections onto F in a row before giving up where grown obstacles overlap."""


@dataclass(frozen=True, eq=False)  # identity: one per world record and goal set
class GeodesicField:
    """Routes to every goal on a grid over E (read-only arrays)."""

    bounds: np.ndarray
    """E as [xmin, ymin, xmax, ymax], shape (4,), [m]."""
    origin: np.ndarray
    """Grid point (0, 0), E's lower-left corner (2,), [m]."""
    spacing: np.ndarray
    """Grid spacing (hx, hy), [m]."""
    routes: np.ndarray
    """Route of every grid point to each goal: a node index, V for G itself, -1 for no path,
    int16, shape (ny, nx, n) (a point's routes side by side: one cache line per lookup)."""
    cells: np.ndarray
    """The route all four corners of a grid cell share per goal, or `MIXED`, int16, shape
    (ny - 1, nx - 1, n): one lookup for most query points."""
    near: np.ndarray
    """Whether a grid cell may reach into a grown obstacle, bool, shape (ny - 1, nx - 1):
    only there does a query point need its clearance."""
    nodes: np.ndarray
    """Visibility-graph nodes, shape (V, 2), [m]."""
    node_distances: np.ndarray
    """D_G(v), shortest path length from each node to each goal, shape (n, V), [m]."""
    goals: np.ndarray
    """Goal positions, shape (n, 2), [m]."""
    unreachable: float
    """d_G where there is no path, [m]."""


def build_field(space: FreeSpace, g: Graph, goal_xy: np.ndarray) -> GeodesicField:
    """The geodesic field of the goals at `goal_xy` (n, 2) [m] over the graph `g` keeping
    exactly r, made now: a scenario's is its world's record's (`precomputed.field`), made once
    per goal set."""
    D = node_distances(space, g, goal_xy)
    xmin, ymin, xmax, ymax = space.bounds
    width, height = xmax - xmin, ymax - ymin
    h = max(math.sqrt(width * height / MAX_GRID_POINTS), MIN_SPACING)
    # Coarse cells of `step` x `step` fine ones, small enough (diagonal under 1.5 r) that a
    # shadow of a grown obstacle (at least 2 r wide) cannot pass between their corners.
    step = 1
    while step < COARSE_STEP and 2 * step * h * math.sqrt(2.0) <= 1.5 * space.radius:
        step *= 2
    mx, my = max(1, math.ceil(width / (h * step))), max(1, math.ceil(height / (h * step)))
    nx, ny = mx * step + 1, my * step + 1
    spacing = np.array([width / (nx - 1), height / (ny - 1)])
    xs, ys = xmin + spacing[0] * np.arange(nx), ymin + spacing[1] * np.arange(ny)
    coarse = _routes(space, g, D, goal_xy, xs[::step], ys[::step])  # (my + 1, mx + 1, n)
    corner = coarse[:-1, :-1]
    agree = np.all((corner == coarse[1:, :-1]) & (corner == coarse[:-1, 1:])
                   & (corner == coarse[1:, 1:]) & (corner >= 0), axis=-1)
    # Where a cell meets the boundary of F, or holds a corner node, routes change on scales
    # below a coarse cell. (Cells wholly inside a grown obstacle are never looked up: a query
    # point there is first moved to the nearest point of F.)
    centres = np.stack(np.meshgrid(xs[::step][:-1] + 0.5 * step * spacing[0],
                                   ys[::step][:-1] + 0.5 * step * spacing[1]), axis=-1)
    half_diagonal = 0.5 * step * float(np.hypot(*spacing))
    room = clearance.point_clearance(space.arrays, centres)
    near = np.abs(room - space.radius) <= half_diagonal + space.tolerance
    if len(g.nodes):
        cells = np.floor((g.nodes - [xmin, ymin]) / (step * spacing)).astype(int)
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                i = np.clip(cells[:, 0] + dx, 0, mx - 1)
                j = np.clip(cells[:, 1] + dy, 0, my - 1)
                near[j, i] = True
    exact = ~agree | near  # (my, mx) coarse cells whose fine points are computed
    routes = np.repeat(np.repeat(coarse[:-1, :-1], step, axis=0), step, axis=1)
    routes = np.concatenate([routes, routes[-1:]], axis=0)
    routes = np.ascontiguousarray(np.concatenate([routes, routes[:, -1:]], axis=1))
    inner = np.repeat(np.repeat(exact, step, axis=0), step, axis=1)  # fine cells
    fine = np.zeros((ny, nx), dtype=bool)  # every corner of those cells
    for dy in (0, 1):
        for dx in (0, 1):
            fine[dy:ny - 1 + dy, dx:nx - 1 + dx] |= inner
    rows, columns = np.nonzero(fine)
    points = np.column_stack([xs[columns], ys[rows]])
    routes[rows, columns] = _routes_at(space, g, D, goal_xy, points)
    routes[::step, ::step] = coarse
    corner = routes[:-1, :-1]
    same = (corner == routes[1:, :-1]) & (corner == routes[:-1, 1:]) & (corner == routes[1:, 1:])
    centres = np.stack(np.meshgrid(xs[:-1] + 0.5 * spacing[0], ys[:-1] + 0.5 * spacing[1]),
                       axis=-1)
    reach = space.radius + 0.5 * float(np.hypot(*spacing)) + space.tolerance
    near_cells = clearance.point_clearance(space.arrays, centres, cutoff=2 * reach) < reach
    return GeodesicField(bounds=np.array(space.bounds, dtype=float),
                         origin=np.array([xmin, ymin]), spacing=spacing, routes=routes,
                         cells=np.ascontiguousarray(np.where(same, corner, MIXED)),
                         near=near_cells,
                         nodes=g.nodes, node_distances=D, goals=goal_xy,
                         unreachable=UNREACHABLE_FACTOR * math.hypot(width, height))


def _routes(space: FreeSpace, g: Graph, D: np.ndarray, goals: np.ndarray, xs: np.ndarray,
            ys: np.ndarray) -> np.ndarray:
    """Routes on the grid xs x ys, shape (len(ys), len(xs), n)."""
    points = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    return _routes_at(space, g, D, goals, points).reshape(len(ys), len(xs), len(goals))


def _routes_at(space: FreeSpace, g: Graph, D: np.ndarray, goals: np.ndarray,
               points: np.ndarray) -> np.ndarray:
    """Route of each point (P, 2) to each goal, int16, shape (P, n); a point inside a grown
    obstacle takes the route of the point of F it projects to."""
    a = space.arrays
    inside, _ = _projected(np.ascontiguousarray(points), a.vertices, a.counts, a.boxes,
                           space.radius, space.tolerance, np.asarray(space.bounds, dtype=float))
    routes, _ = _best(inside, g.nodes, D, goals, space.radius - space.tolerance, a.vertices,
                      a.counts, a.boxes)
    return routes.T.astype(np.int16)


def node_distances(space: FreeSpace, g: Graph, goals: np.ndarray) -> np.ndarray:
    """D_G(v): Dijkstra from each goal over the graph, shape (n, V), [m] (inf: no path)."""
    a = space.arrays
    out = np.empty((len(goals), len(g.nodes)))
    for i, (gx, gy) in enumerate(goals):
        row = shortest_paths.visible_row(gx, gy, g.nodes, space.radius - space.tolerance,
                                         a.vertices, a.counts, a.boxes)
        out[i] = shortest_paths.dijkstra(np.ascontiguousarray(g.lengths), row)[0]
    return out


def exact_distances(space: FreeSpace, f: GeodesicField, points: np.ndarray) -> np.ndarray:
    """d_G(q) from the visibility graph itself, no grid: the reference the field is tested
    against (too slow for the planner's loop; a scenario's: `precomputed.exact_distances`).

    Args:
        space: the free space.
        f: the field of the goals in it (its graph, D_G and goals; not its grid).
        points: shape (..., 2), [m].

    Returns:
        Shape (..., n), [m]; inside a grown obstacle the distance to the nearest point of F
        plus d_G there.
    """
    a = space.arrays
    p = np.asarray(points, dtype=float)
    flat = np.ascontiguousarray(p.reshape(-1, 2))
    inside, moved = _projected(flat, a.vertices, a.counts, a.boxes, space.radius,
                               space.tolerance, f.bounds)
    _, out = _best(inside, f.nodes, f.node_distances, f.goals, space.radius - space.tolerance,
                   a.vertices, a.counts, a.boxes)
    out[~np.isfinite(out)] = f.unreachable
    out += moved[:, None]
    return out.reshape(*p.shape[:-1], len(f.goals))


def field_sq_distances(space: FreeSpace, f: GeodesicField, points: np.ndarray) -> np.ndarray:
    """d_G(q)^2 from the field, compiled: what goal inference uses around obstacles (a
    scenario's: `precomputed.field_sq_distances`).

    Args:
        space: the free space.
        f: the field of the goals in it.
        points: shape (..., N, 2), [m].

    Returns:
        Shape (..., N, n), [m^2].
    """
    a = space.arrays
    p = np.asarray(points, dtype=float)
    flat = np.ascontiguousarray(p.reshape(-1, 2))
    out = _query(flat, f.origin, f.spacing, f.routes, f.cells, f.near, f.nodes,
                 f.node_distances, f.goals, f.unreachable, a.vertices, a.counts, a.boxes,
                 space.radius, space.tolerance, f.bounds)
    return out.reshape(*p.shape[:-1], len(f.goals))


# ----------------------------------------------------------------------------------------------
# Kernels


@numba.njit(cache=True, error_model="numpy")
def _step_out(px, py, vertices, counts, boxes, radius, tolerance,
              bounds):  # pragma: no cover - compiled
    """The point of F reached from (px, py) by stepping out of the nearest grown obstacle,
    repeatedly: exactly the nearest point of F unless grown obstacles overlap there."""
    for _ in range(_PROJECTIONS):
        best, nearest = np.inf, -1
        for k in range(counts.shape[0]):
            if clearance.may_be_nearer(px, py, px, py, boxes, k, min(best, radius)):
                d = clearance.point_polygon_signed(px, py, vertices, k, counts[k])
                if d < best:
                    best, nearest = d, k
        if nearest < 0 or best >= radius - tolerance:
            break
        # The closest boundary point c of the nearest obstacle, and its edge e.
        n = counts[nearest]
        cx, cy, ex, ey, near = px, py, 1.0, 0.0, np.inf
        for e in range(n):
            f = e + 1 if e + 1 < n else 0
            ax, ay = vertices[nearest, e, 0], vertices[nearest, e, 1]
            dx, dy = vertices[nearest, f, 0] - ax, vertices[nearest, f, 1] - ay
            length2 = dx * dx + dy * dy
            s = 0.0
            if length2 > 0.0:
                s = min(max(((px - ax) * dx + (py - ay) * dy) / length2, 0.0), 1.0)
            qx, qy = ax + s * dx, ay + s * dy
            d2 = (px - qx) * (px - qx) + (py - qy) * (py - qy)
            if d2 < near:
                near, cx, cy, ex, ey = d2, qx, qy, dx, dy
        gap = np.sqrt(near)
        if gap > 0.0:
            # Away from the polygon if outside it, through its boundary if inside.
            sign = 1.0 if best > 0.0 else -1.0
            ux, uy = sign * (px - cx) / gap, sign * (py - cy) / gap
        else:  # on the boundary: along the edge's outward normal (rings are CCW)
            length = norm(ex, ey)
            ux, uy = ey / length, -ex / length
        px = min(max(cx + radius * ux, bounds[0]), bounds[2])
        py = min(max(cy + radius * uy, bounds[1]), bounds[3])
    return px, py


@numba.njit(cache=True, error_model="numpy")
def _projected(points, vertices, counts, boxes, radius, tolerance,
               bounds):  # pragma: no cover - compiled
    """Each point of F as it is, each point inside a grown obstacle moved by `_step_out`.
    Returns the points (P, 2) and how far each moved (P,), [m]."""
    out = points.copy()
    moved = np.zeros(points.shape[0])
    for i in range(points.shape[0]):
        px, py = points[i, 0], points[i, 1]
        room = radius
        for k in range(counts.shape[0]):
            if clearance.may_be_nearer(px, py, px, py, boxes, k, room):
                room = min(room, clearance.point_polygon_signed(px, py, vertices, k, counts[k]))
        if room < radius - tolerance:
            qx, qy = _step_out(px, py, vertices, counts, boxes, radius, tolerance, bounds)
            out[i, 0], out[i, 1] = qx, qy
            moved[i] = norm(qx - px, qy - py)
    return out, moved


@numba.njit(cache=True, error_model="numpy")
def _best(points, nodes, node_distances, goals, required, vertices, counts,
          boxes):  # pragma: no cover - compiled
    """Branch and bound per point and goal: candidates in increasing order of the lower
    bound |p - v| + D_G(v) (G itself first: D_G(v) >= |v - G|); the first one p sees is the
    shortest route. Returns the routes (n, P) and their lengths (P, n) (inf: none).

    The sight test (segment p -> candidate keeps `required` from every obstacle) is written
    out here rather than called: numba calls with array arguments cost more than the test."""
    n_points, n_goals, n_nodes = points.shape[0], goals.shape[0], nodes.shape[0]
    routes = np.full((n_goals, n_points), -1, dtype=np.int32)
    lengths = np.full((n_points, n_goals), np.inf)
    seen = np.zeros(n_nodes + 1, dtype=np.int8)  # 0 untested, 1 in sight, 2 hidden
    bound = np.empty(n_nodes + 1)
    required2 = required * required
    for i in range(n_points):
        px, py = points[i, 0], points[i, 1]
        seen[:n_nodes] = 0
        for g in range(n_goals):
            seen[n_nodes] = 0  # the candidate "G itself" differs per goal
            bound[n_nodes] = norm(goals[g, 0] - px, goals[g, 1] - py)
            for v in range(n_nodes):
                bound[v] = norm(nodes[v, 0] - px, nodes[v, 1] - py) + node_distances[g, v]
            while True:
                c, low = -1, np.inf
                for w in range(n_nodes + 1):
                    if seen[w] != 2 and bound[w] < low:
                        c, low = w, bound[w]
                if c < 0:
                    break
                if seen[c] == 0:
                    bx, by = (goals[g, 0], goals[g, 1]) if c == n_nodes else \
                        (nodes[c, 0], nodes[c, 1])
                    lox, hix, loy, hiy = min(px, bx), max(px, bx), min(py, by), max(py, by)
                    seen[c] = 1
                    for k in range(counts.shape[0]):
                        gx = max(max(boxes[k, 0] - hix, 0.0), lox - boxes[k, 2])
                        gy = max(max(boxes[k, 1] - hiy, 0.0), loy - boxes[k, 3])
                        if gx * gx + gy * gy < required2 and \
                                clearance.segment_polygon_distance(px, py, bx, by, vertices, k,
                                                                   counts[k]) < required:
                            seen[c] = 2
                            break
                if seen[c] == 1:
                    routes[g, i] = c
                    lengths[i, g] = low
                    break
    return routes, lengths


@numba.njit(cache=True, error_model="numpy", inline="always")
def _route_length(route, g, qx, qy, nodes, node_distances, goals,
                  unreachable):  # pragma: no cover - compiled
    if route < 0:
        return unreachable
    if route == nodes.shape[0]:
        return norm(goals[g, 0] - qx, goals[g, 1] - qy)
    return norm(nodes[route, 0] - qx, nodes[route, 1] - qy) + node_distances[g, route]


@numba.njit(cache=True, error_model="numpy")
def _query(points, origin, spacing, routes, cells, near, nodes, node_distances, goals,
           unreachable, vertices, counts, boxes, radius, tolerance,
           bounds):  # pragma: no cover - compiled
    n_points, n_goals = points.shape[0], goals.shape[0]
    ny, nx = routes.shape[0], routes.shape[1]
    direct = nodes.shape[0]
    out = np.empty((n_points, n_goals))
    for p in range(n_points):
        qx, qy, extra = points[p, 0], points[p, 1], 0.0
        # Cell (i, j) and the position (u, v) in it; points outside E use the edge cells.
        u = min(max((qx - origin[0]) / spacing[0], 0.0), nx - 1.0)
        v = min(max((qy - origin[1]) / spacing[1], 0.0), ny - 1.0)
        i, j = min(int(u), nx - 2), min(int(v), ny - 2)
        if near[j, i]:  # the cell may reach into a grown obstacle: is the point inside one?
            room = radius
            for k in range(counts.shape[0]):
                if clearance.may_be_nearer(qx, qy, qx, qy, boxes, k, room):
                    room = min(room, clearance.point_polygon_signed(qx, qy, vertices, k,
                                                                    counts[k]))
            if room < radius - tolerance:  # inside: from the nearest point of F
                fx, fy = _step_out(qx, qy, vertices, counts, boxes, radius, tolerance, bounds)
                extra = norm(fx - qx, fy - qy)
                qx, qy = fx, fy
                u = min(max((qx - origin[0]) / spacing[0], 0.0), nx - 1.0)
                v = min(max((qy - origin[1]) / spacing[1], 0.0), ny - 1.0)
                i, j = min(int(u), nx - 2), min(int(v), ny - 2)
        u, v = u - i, v - j
        for g in range(n_goals):
            common = cells[j, i, g]
            if common != MIXED:
                if common == direct and extra == 0.0:  # G in sight: the Euclidean distance
                    dx, dy = qx - goals[g, 0], qy - goals[g, 1]
                    out[p, g] = dx * dx + dy * dy
                    continue
                d = _route_length(common, g, qx, qy, nodes, node_distances, goals,
                                  unreachable)
            else:
                # Blend the corners' route lengths; a corner without a path (a pocket's
                # edge) does not pull its neighbours' lengths towards `unreachable`.
                d, total = 0.0, 0.0
                for c in range(4):
                    cx, cy = i + (c & 1), j + (c >> 1)
                    route = routes[cy, cx, g]
                    if route < 0:
                        continue
                    w = (u if c & 1 else 1.0 - u) * (v if c >> 1 else 1.0 - v)
                    d += w * _route_length(route, g, qx, qy, nodes, node_distances, goals,
                                           unreachable)
                    total += w
                d = d / total if total > 0.0 else unreachable
            d += extra
            out[p, g] = d * d
    return out
