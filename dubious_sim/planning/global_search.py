"""A global search over free space that seeds the direct planner (docs/method.md section 8).

The cross-entropy search is local: from the straight (or shortest) path and the homotopy
starts it does not reach a route that stays out of a sensor's range, nor one that goes out of
its way to pass through a friend's view. This module finds such routes on a grid over E: an
8-connected lattice of the points of F with room for the robot, each edge costing its length
times 1 + what the observers see at its ends, weighted by motive and by what the route is
for (the minimum-exposure problem):

- "hide": every negative observer's view costs `weight` x |M_o| per metre;
- "friend:<name>": as "hide", through the cheapest point the positive observer <name> sees
  (two searches, from S and from G_R, meeting there); left out when a route found before
  already passes there.

Each route is tried with the view weights of `WEIGHTS`, heaviest first, and kept with the
first that fits the length budget (with `BUDGET_SHARE` of it to spare for smoothing).
Visibility comes from the visibility stage (`visibility.masks` on the lattice points; a moving
sensor's view is the union over the plan's schedule). Shortest paths by a compiled Dijkstra.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numba
import numpy as np

from dubious_sim.observers import visibility
from dubious_sim.world import free_space, precomputed, shortest_paths
from dubious_sim.world.distances import reference_length
from dubious_sim.world.precomputed import WorldData
from dubious_sim.world.scenario import Scenario

CELLS_PER_L0 = 48
"""Lattice spacing: L_0 / this (L_0 the shortest path's length)."""
MAX_NODES = 40_000
"""The lattice is coarsened until it has at most this many points."""
WEIGHTS = (16.0, 4.0, 1.0)
"""View weights tried, heaviest first: a cost per metre seen, per unit motive."""
BUDGET_SHARE = 0.97
"""A route is kept when its length is within this share of the length budget."""
ROOM_CELLS = 0.75
"""A lattice point needs r + `free_space.EXECUTION_MARGIN` + this many spacings of room, so
that the edges between such points stay in F."""
SMOOTHING_WINDOW = 5
"""The route's lattice points are averaged over this many neighbours (staircases out)."""
VIA_DEPTH = 3
"""A route through a friend's view passes at least this many lattice spacings inside it
(where the view is that deep), so that the smoothed, resampled route stays in view."""
TIME_SAMPLES = 16
"""Times at which a moving sensor's view is taken, over the schedule."""


@dataclass(frozen=True)
class Lattice:
    """The grid the routes run on."""

    points: np.ndarray
    """Lattice points, shape (ny, nx, 2), [m]: row j, column i at S + spacing (i a + j b),
    a the unit vector S -> G_R and b across it."""
    free: np.ndarray
    """Points with room for the robot, bool, shape (ny, nx)."""
    seen: np.ndarray
    """Which observer sees which point, bool, shape (O, ny, nx)."""
    spacing: float
    """Distance between neighbouring points along an axis, [m]."""


@dataclass(frozen=True)
class Route:
    """One route the search found."""

    label: str
    """"global:hide" or "global:friend:<name>"."""
    waypoints: np.ndarray
    """N waypoints from S to G_R, evenly spaced by arc length, shape (N, 2), [m]."""
    weight: float
    """The view weight it was found with."""


def lattice(scenario: Scenario, world: WorldData | None = None) -> Lattice:
    """The grid over E with each point's room and what each observer sees there. Its axes
    run along S -> G_R and across, from S, so that a rotated and translated scenario has the
    same grid moved (points outside E have no room)."""
    start = np.asarray(scenario.start, dtype=float)
    axis = scenario.goal_position - start
    along = axis / np.hypot(*axis)
    across = np.array([-along[1], along[0]])
    xmin, ymin, xmax, ymax = scenario.bounds
    corners = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]]) - start
    u, v = corners @ along, corners @ across
    spacing = reference_length(scenario, world=world) / CELLS_PER_L0

    def steps(low: float, high: float) -> np.ndarray:
        return np.arange(math.floor(low / spacing), math.ceil(high / spacing) + 1)

    while len(steps(u.min(), u.max())) * len(steps(v.min(), v.max())) > MAX_NODES:
        spacing *= 1.25
    i, j = steps(u.min(), u.max()), steps(v.min(), v.max())
    points = start + spacing * (i[None, :, None] * along + j[:, None, None] * across)
    flat = points.reshape(-1, 2)
    free = ((flat[:, 0] >= xmin) & (flat[:, 0] <= xmax) & (flat[:, 1] >= ymin)
            & (flat[:, 1] <= ymax))
    if scenario.obstacles:
        space = precomputed.given(scenario, world).space
        need = space.radius + free_space.EXECUTION_MARGIN + ROOM_CELLS * spacing
        free &= free_space.clearances(space, flat) >= need
    seen = _seen(scenario, flat, world)
    shape = points.shape[:2]
    return Lattice(points=points, free=free.reshape(shape),
                   seen=seen.reshape(len(scenario.observers), *shape), spacing=spacing)


def _seen(scenario: Scenario, flat: np.ndarray, world: WorldData | None) -> np.ndarray:
    """Which observer sees each point (M, 2), (O, M); a moving sensor at any schedule time."""
    if not scenario.moving_observers:
        return visibility.masks(scenario, flat, world=world)
    times = visibility.waypoint_times(scenario, scenario.planner.waypoints)
    assert times is not None
    seen = np.zeros((len(scenario.observers), len(flat)), dtype=bool)
    for t in np.linspace(0.0, float(times[-1]), TIME_SAMPLES):
        seen |= visibility.masks(scenario, flat, times=np.full(len(flat), t), world=world)
    return seen


def routes(scenario: Scenario, world: WorldData | None = None) -> list[Route]:
    """The hidden route and the routes through each friend's view, each within the length
    budget (with the heaviest view weight that allows it); none that the lattice cannot
    connect or that no weight fits."""
    grid = lattice(scenario, world)
    start, goal = np.asarray(scenario.start, dtype=float), scenario.goal_position
    s_node, g_node = _nearest_free(grid, start), _nearest_free(grid, goal)
    if s_node < 0 or g_node < 0:
        return []
    budget = (BUDGET_SHARE * scenario.planner.max_length_ratio
              * reference_length(scenario, world=world))
    motives = scenario.motives
    negative = np.clip(-motives, 0.0, None)
    if not negative.any() and not (motives > 0).any():
        return []
    exposure = np.tensordot(negative, grid.seen.astype(float), axes=1).ravel()  # (M,)
    wanted: list[tuple[str, np.ndarray | None]] = []
    if negative.any():
        wanted.append(("global:hide", None))
    for o, observer in enumerate(scenario.observers):
        inside = _eroded(grid.seen[o] & grid.free, VIA_DEPTH)
        if observer.motive > 0 and inside.any():
            wanted.append((f"global:friend:{observer.name}", inside.ravel()))
    out = []
    passed = np.zeros(grid.free.size, dtype=bool)  # lattice points the routes pass
    for label, via in wanted:
        if via is not None and (passed & via).any():
            continue  # a route found already passes deep in this friend's view
        for weight in WEIGHTS:
            legs = _route(grid, 1.0 + weight * exposure, s_node, g_node, via)
            if legs is None:
                break
            # Each leg smoothed on its own: the point in a friend's view stays where it is.
            flat = grid.points.reshape(-1, 2)
            polyline = np.vstack([start, *(_smooth(flat[leg]) for leg in legs), goal])
            if shortest_paths.polyline_length(polyline) <= budget:
                out.append(Route(label, shortest_paths.resample(
                    polyline, scenario.planner.waypoints), weight))
                passed[np.concatenate(legs)] = True
                break
    return out


def _eroded(mask: np.ndarray, cells: int) -> np.ndarray:
    """The points of `mask` (ny, nx) whose neighbours within `cells` (8-connected) are all in
    it; `mask` itself where that leaves none."""
    out = mask.copy()
    for _ in range(cells):
        padded = np.pad(out, 1, constant_values=False)
        ny, nx = out.shape
        inner = np.ones_like(out)
        for dy in range(3):
            for dx in range(3):
                inner &= padded[dy:dy + ny, dx:dx + nx]
        if not inner.any():
            return out
        out = inner
    return out


def _nearest_free(grid: Lattice, point: np.ndarray) -> int:
    """The flat index of the free lattice point nearest `point`; -1 if none."""
    flat = grid.points.reshape(-1, 2)
    d = np.hypot(*(flat - point).T)
    d[~grid.free.ravel()] = np.inf
    k = int(np.argmin(d))
    return k if np.isfinite(d[k]) else -1


def _route(grid: Lattice, cost: np.ndarray, s_node: int, g_node: int,
           via: np.ndarray | None) -> list[np.ndarray] | None:
    """Lattice nodes of the cheapest route S -> G_R, flat indices: one leg, or two meeting at
    the cheapest `via` node when given (its last node, the other's first); None if not
    connected."""
    ny, nx = grid.free.shape
    free = grid.free.ravel()
    from_s, previous_s = _dijkstra(free, cost, ny, nx, grid.spacing, s_node)
    if via is None:
        return [_walk(previous_s, s_node, g_node)] if np.isfinite(from_s[g_node]) else None
    from_g, previous_g = _dijkstra(free, cost, ny, nx, grid.spacing, g_node)
    total = np.where(via, from_s + from_g, np.inf)
    v = int(np.argmin(total))
    if not np.isfinite(total[v]):
        return None
    return [_walk(previous_s, s_node, v), _walk(previous_g, g_node, v)[::-1]]


def _walk(previous: np.ndarray, source: int, node: int) -> np.ndarray:
    """The nodes from `source` to `node` along a predecessor tree."""
    out = [node]
    while out[-1] != source:
        out.append(int(previous[out[-1]]))
    return np.array(out[::-1])


def _smooth(points: np.ndarray) -> np.ndarray:
    """A moving average over `SMOOTHING_WINDOW` points, the two ends kept, shape (P, 2)."""
    if len(points) <= SMOOTHING_WINDOW:
        return points
    half = SMOOTHING_WINDOW // 2
    padded = np.vstack([np.repeat(points[:1], half, axis=0), points,
                        np.repeat(points[-1:], half, axis=0)])
    kernel = np.ones(SMOOTHING_WINDOW) / SMOOTHING_WINDOW
    out = np.column_stack([np.convolve(padded[:, d], kernel, mode="valid") for d in (0, 1)])
    out[0], out[-1] = points[0], points[-1]
    return out


@numba.njit(cache=True)
def _dijkstra(free, cost, ny, nx, spacing, source):  # pragma: no cover - compiled
    """Dijkstra on the 8-connected lattice: edge (u, v) costs its length times the mean of
    cost[u] and cost[v]; only free nodes. Distances (M,) and predecessors (M,)."""
    m = ny * nx
    dist = np.full(m, np.inf)
    previous = np.full(m, -1)
    done = np.zeros(m, dtype=np.bool_)
    dist[source] = 0.0
    heap = [(0.0, source)]
    diagonal = spacing * math.sqrt(2.0)
    while len(heap) > 0:
        d, u = heapq.heappop(heap)
        if done[u]:
            continue
        done[u] = True
        uy, ux = u // nx, u % nx
        for dy in range(-1, 2):
            for dx in range(-1, 2):
                if dy == 0 and dx == 0:
                    continue
                vy, vx = uy + dy, ux + dx
                if vy < 0 or vy >= ny or vx < 0 or vx >= nx:
                    continue
                v = vy * nx + vx
                if not free[v] or done[v]:
                    continue
                length = diagonal if dy != 0 and dx != 0 else spacing
                nd = d + length * 0.5 * (cost[u] + cost[v])
                if nd < dist[v]:
                    dist[v] = nd
                    previous[v] = u
                    heapq.heappush(heap, (nd, v))
    return dist, previous

DISTINCT_SHARE = 0.05
"""A route seeds its own search only if some waypoint lies farther than this share of L_0
from the same waypoint of every other start."""


def starts(scenario: Scenario, others: list[np.ndarray], *, world: WorldData | None = None
           ) -> list[tuple[str, np.ndarray]]:
    """The routes (`routes`) that differ from every path of `others` (N, 2) and from each
    other, as (label, waypoints (N, 2)) starts of the direct search; `world`: the scenario's
    record (default: the store's)."""
    far = DISTINCT_SHARE * reference_length(scenario, world=world)
    kept: list[tuple[str, np.ndarray]] = []
    for route in routes(scenario, world):
        taken = [*others, *(p for _, p in kept)]
        if all(np.hypot(*(route.waypoints - p).T).max() > far for p in taken):
            kept.append((route.label, route.waypoints))
    return kept
