"""Shortest paths in free space: a visibility graph over the grown obstacles (docs/method.md
section 9).

Shortest paths among polygons bend only around convex obstacle corners, on arcs of radius r
(plus any margin) about them. Each arc is replaced by the circumscribed polygon of its circle,
`ARC_STEP_DEG` per side, so the graph's edges keep at least that distance from the obstacles
(the arc's length is overestimated by under 0.2 %). Edges are kept when the segment keeps the
required distance from every obstacle (the compiled exact test of `clearance`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from dubious_sim.errors import ScenarioError
from dubious_sim.world import clearance
from dubious_sim.world.free_space import (
    EXECUTION_MARGIN,
    FreeSpace,
    collision_free,
    segment_clearances,
)
from dubious_sim.world.scenario import ARC_STEP_DEG

PATH_MARGIN = 0.02
"""Extra room beyond r of the shortest path S -> G_R, [m]: at least the timing's 1 cm
deviation at corners (docs/method.md section 11), so the path executes without contact."""
MAX_GRAPH_NODES = 4000
"""Hard cap on corner nodes (about 1000 box corners): the graph costs O(nodes^2) tests."""
MARGIN_TRIES = 8
"""Times `precomputed.initial_path` grows the margin before it keeps the corners as
waypoints instead."""


@dataclass(frozen=True)
class Graph:
    """A visibility graph over the obstacles grown by `distance` (read-only arrays)."""

    distance: float
    """Distance kept from the obstacles, r + margin, [m]."""
    nodes: np.ndarray
    """Corner nodes, shape (V, 2), [m]."""
    owners: np.ndarray
    """Obstacle index of each node, int, shape (V,)."""
    lengths: np.ndarray
    """Edge lengths, shape (V, V), [m]; inf where the segment comes closer than `distance`."""


def visibility_graph(space: FreeSpace, distance: float) -> Graph:
    """The visibility graph keeping `distance` (>= r) from the obstacles, made now: a
    scenario's are its world's record's (`precomputed.WorldData.graph`), made once each."""
    nodes, owners = corner_nodes(space, distance)
    a = space.arrays
    lengths = _visibility_lengths(nodes, distance - space.tolerance, a.vertices, a.counts,
                                  a.boxes)
    return Graph(distance=distance, nodes=nodes, owners=owners, lengths=lengths)


def corner_nodes(space: FreeSpace, distance: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices of the circumscribed arc polygons about every convex corner, inside E and
    `distance` or more from every obstacle.

    Returns:
        Nodes (V, 2), [m], and the obstacle index of each (V,).

    Raises:
        ScenarioError: more than `MAX_GRAPH_NODES` nodes (too many obstacle corners).
    """
    points, owners = [], []
    step = math.radians(ARC_STEP_DEG)
    a = space.arrays
    for k in range(a.count):
        ring = a.vertices[k, : a.counts[k]]  # counter-clockwise
        e_in = ring - np.roll(ring, 1, axis=0)
        e_out = np.roll(ring, -1, axis=0) - ring
        turn = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
        # Outward normals of the edges into and out of each vertex (right of a CCW edge).
        n_in = np.column_stack([e_in[:, 1], -e_in[:, 0]]) / np.hypot(*e_in.T)[:, None]
        n_out = np.column_stack([e_out[:, 1], -e_out[:, 0]]) / np.hypot(*e_out.T)[:, None]
        span = np.arctan2(n_in[:, 0] * n_out[:, 1] - n_in[:, 1] * n_out[:, 0],
                          np.sum(n_in * n_out, axis=1))
        for i in np.flatnonzero(turn > 0.0):  # convex corners only
            sides = max(1, math.ceil(span[i] / step - 1e-9))
            phi = span[i] / sides
            angles = math.atan2(n_in[i, 1], n_in[i, 0]) + (np.arange(sides) + 0.5) * phi
            reach = distance / math.cos(phi / 2)
            points.append(ring[i] + reach * np.column_stack([np.cos(angles), np.sin(angles)]))
            owners.append(np.full(sides, k))
    if not points:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    nodes = np.vstack(points)
    if len(nodes) > MAX_GRAPH_NODES:
        raise ScenarioError(f"obstacles: {len(nodes)} corner nodes for the shortest paths; at "
                            f"most {MAX_GRAPH_NODES} (hard cap): use fewer or simpler obstacles")
    xmin, ymin, xmax, ymax = space.bounds
    nodes = np.column_stack([np.clip(nodes[:, 0], xmin, xmax), np.clip(nodes[:, 1], ymin, ymax)])
    keep = clearance.point_clearance(a, nodes) >= distance - space.tolerance
    return np.ascontiguousarray(nodes[keep]), np.concatenate(owners)[keep]


def visible_lengths(space: FreeSpace, g: Graph, point: np.ndarray,
                    required: float) -> np.ndarray:
    """|point - v| for every node v whose segment keeps `required` from the obstacles, else
    inf, shape (V,), [m]."""
    a = space.arrays
    p = np.asarray(point, dtype=float)
    return visible_row(p[0], p[1], g.nodes, required - space.tolerance, a.vertices, a.counts,
                        a.boxes)


def polyline_length(polyline: np.ndarray) -> float:
    """Length of a polyline (P, 2), [m]."""
    p = np.asarray(polyline, dtype=float)
    return float(np.hypot(*np.diff(p, axis=0).T).sum())


def resample(polyline: np.ndarray, n_waypoints: int) -> np.ndarray:
    """N waypoints evenly spaced by arc length along a polyline (P, 2), endpoints exact.

    Returns:
        Shape (N, 2), [m].
    """
    p = np.asarray(polyline, dtype=float)
    run = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    at = np.linspace(0.0, run[-1], n_waypoints)
    out = np.column_stack([np.interp(at, run, p[:, 0]), np.interp(at, run, p[:, 1])])
    out[0], out[-1] = p[0], p[-1]
    return out


def resample_keeping_corners(polyline: np.ndarray, n_waypoints: int) -> np.ndarray:
    """N waypoints along a polyline that include all of its vertices, the rest spread over
    its segments in proportion to their lengths (N must be at least the vertex count).

    Returns:
        Shape (N, 2), [m].
    """
    p = np.asarray(polyline, dtype=float)
    lengths = np.hypot(*np.diff(p, axis=0).T)
    spare = n_waypoints - len(p)
    # Largest remainders: each segment gets floor(share) inner points, the rest by remainder.
    share = spare * lengths / lengths.sum()
    inner = np.floor(share).astype(int)
    inner[np.argsort(inner - share)[: spare - inner.sum()]] += 1
    pieces = [p[i] + np.linspace(0.0, 1.0, m + 2)[:-1, None] * (p[i + 1] - p[i])
              for i, m in enumerate(inner)]
    return np.vstack([*pieces, p[-1:]])


# ----------------------------------------------------------------------------------------------
# Helpers (also used by `homotopy`)


def shortfall(space: FreeSpace, path: np.ndarray) -> float:
    """How far the path's worst segment falls short of `EXECUTION_MARGIN`'s room, [m]; <= 0
    when the path is collision-free with that margin."""
    if collision_free(space, path, margin=EXECUTION_MARGIN):
        return 0.0
    need = space.radius + EXECUTION_MARGIN
    return float(max(need - segment_clearances(space, path).min(), space.tolerance))


def _end_requirement(space: FreeSpace, g: Graph, point: np.ndarray) -> float:
    """Room a segment from an endpoint must keep: the graph's, or less if the endpoint has
    less (never below r)."""
    room = float(clearance.point_clearance(space.arrays, point[None])[0])
    return min(g.distance, max(room, space.radius))


def tree_from(space: FreeSpace, g: Graph, source: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """Dijkstra from an endpoint: distance to every node (V,) and each node's predecessor
    (-1: straight from the source)."""
    row = visible_lengths(space, g, source, _end_requirement(space, g, source))
    return dijkstra(np.ascontiguousarray(g.lengths), row)


def path_along(g: Graph, tree: tuple[np.ndarray, np.ndarray], node: int,
               source: np.ndarray) -> np.ndarray:
    """The polyline from `source` to `node` along Dijkstra's predecessors, shape (P, 2)."""
    _, previous = tree
    chain = [node]
    while previous[chain[-1]] >= 0:
        chain.append(int(previous[chain[-1]]))
    return np.vstack([source[None], g.nodes[chain[::-1]]])


def route(space: FreeSpace, g: Graph, start: np.ndarray, goal: np.ndarray
          ) -> np.ndarray | None:
    """Shortest polyline start -> goal in the graph, or None if there is none."""
    need = min(_end_requirement(space, g, start), _end_requirement(space, g, goal))
    direct = clearance.segment_clearance(space.arrays, start, goal)
    if float(direct) >= need - space.tolerance:
        return np.vstack([start, goal])
    if not len(g.nodes):
        return None
    tree = tree_from(space, g, start)
    into_goal = visible_lengths(space, g, goal, _end_requirement(space, g, goal))
    total = tree[0] + into_goal
    best = int(np.argmin(total))
    if not np.isfinite(total[best]):
        return None
    return np.vstack([path_along(g, tree, best, start), goal[None]])


# ----------------------------------------------------------------------------------------------
# Kernels


@numba.njit(cache=True, inline="always")
def norm(dx, dy):  # pragma: no cover - compiled
    """|(dx, dy)| in compiled code (also the geodesic field's)."""
    # sqrt, not hypot: several times faster, and |coordinates| <= 1e9 cannot overflow.
    return np.sqrt(dx * dx + dy * dy)


@numba.njit(cache=True, error_model="numpy")
def segment_is_clear(ax, ay, bx, by, required, vertices, counts,
                     boxes):  # pragma: no cover - compiled
    """Whether segment [a, b] keeps `required` from every obstacle (packed arrays)."""
    lox, hix = min(ax, bx), max(ax, bx)
    loy, hiy = min(ay, by), max(ay, by)
    for k in range(counts.shape[0]):
        gx = max(max(boxes[k, 0] - hix, 0.0), lox - boxes[k, 2])
        gy = max(max(boxes[k, 1] - hiy, 0.0), loy - boxes[k, 3])
        if gx * gx + gy * gy >= required * required:
            continue
        if clearance.segment_polygon_distance(ax, ay, bx, by, vertices, k,
                                              counts[k]) < required:
            return False
    return True


@numba.njit(cache=True, error_model="numpy")
def _visibility_lengths(nodes, required, vertices, counts, boxes):  # pragma: no cover
    n = nodes.shape[0]
    lengths = np.full((n, n), np.inf)
    for i in range(n):
        lengths[i, i] = 0.0
        for j in range(i + 1, n):
            if segment_is_clear(nodes[i, 0], nodes[i, 1], nodes[j, 0], nodes[j, 1], required,
                              vertices, counts, boxes):
                length = norm(nodes[j, 0] - nodes[i, 0], nodes[j, 1] - nodes[i, 1])
                lengths[i, j] = length
                lengths[j, i] = length
    return lengths


@numba.njit(cache=True, error_model="numpy")
def visible_row(px, py, nodes, required, vertices, counts, boxes):  # pragma: no cover
    """|p - v| for every node v that p sees keeping `required`, else inf, shape (V,)."""
    out = np.full(nodes.shape[0], np.inf)
    for j in range(nodes.shape[0]):
        if segment_is_clear(px, py, nodes[j, 0], nodes[j, 1], required, vertices, counts, boxes):
            out[j] = norm(nodes[j, 0] - px, nodes[j, 1] - py)
    return out


@numba.njit(cache=True)
def dijkstra(lengths, source_row):  # pragma: no cover - compiled
    """Dense O(V^2) Dijkstra (the graphs have at most a few thousand nodes) from a source
    whose edge to each node is `source_row` (V,): distances (V,) and predecessors (V,), -1
    for straight from the source."""
    n = lengths.shape[0]
    dist = source_row.copy()
    previous = np.full(n, -1)
    done = np.zeros(n, dtype=np.bool_)
    for _ in range(n):
        u, best = -1, np.inf
        for v in range(n):
            if not done[v] and dist[v] < best:
                u, best = v, dist[v]
        if u < 0:
            break
        done[u] = True
        for v in range(n):
            if not done[v] and best + lengths[u, v] < dist[v]:
                dist[v] = best + lengths[u, v]
                previous[v] = u
    return dist, previous
