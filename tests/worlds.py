"""Worlds with obstacles for the free-space tests, and an independent shortest-path reference
built from shapely alone (buffer, intersects) and heapq."""

from __future__ import annotations

import heapq

import numpy as np
import shapely
import shapely.affinity

from dubious_sim.world.scenario import Goal, Observer, Obstacle, RobotLimits, Scenario

BOUNDS = (-8.0, -6.0, 8.0, 6.0)
START = (-6.0, 0.0)
GOALS = ((4.0, 4.0), (4.0, 0.0), (4.0, -4.0))
RADIUS = 0.15


def world(obstacles: list[tuple[tuple[float, float], ...]], *, bounds=BOUNDS, start=START,
          goals=GOALS, radius=RADIUS, name="world") -> Scenario:
    """A scenario with the given obstacle polygons and one +1 observer seeing everything."""
    xmin, ymin, xmax, ymax = bounds
    return Scenario(
        name=name, bounds=bounds, start=start,
        goals=tuple(Goal(f"G{i + 1}", g) for i, g in enumerate(goals)),
        true_goal=f"G{len(goals)}", decoy_goal="G1",
        observers=(Observer("all", 1.0, region=((xmin, ymin), (xmax, ymin), (xmax, ymax),
                                                 (xmin, ymax))),),
        obstacles=tuple(Obstacle(f"o{k}", tuple(map(tuple, p))) for k, p in enumerate(obstacles)),
        robot=RobotLimits(radius=radius))


def box(x0, y0, x1, y1):
    return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))


def random_world(seed: int, *, count: int = 4) -> Scenario:
    """Random boxes, convex polygons and L shapes, clear of the start and goals by 0.3 m."""
    rng = np.random.default_rng(seed)
    keep_clear = shapely.MultiPoint([START, *GOALS]).buffer(RADIUS + 0.3)
    polygons: list = []
    while len(polygons) < count:
        centre = rng.uniform([-5.0, -5.0], [3.0, 5.0])
        kind = rng.integers(3)
        if kind == 0:
            w, h = rng.uniform(0.2, 2.5, 2)
            poly = shapely.box(centre[0] - w / 2, centre[1] - h / 2, centre[0] + w / 2,
                               centre[1] + h / 2)
        elif kind == 1:
            poly = shapely.MultiPoint(centre + rng.normal(0.0, 0.8, (6, 2))).convex_hull
        else:
            a, b = rng.uniform(0.8, 2.0, 2)
            t = rng.uniform(0.2, 0.5)
            poly = shapely.Polygon([(0, 0), (a, 0), (a, t), (t, t), (t, b), (0, b)])
            poly = shapely.affinity.rotate(poly, rng.uniform(0, 360), origin=(0, 0))
            poly = shapely.affinity.translate(poly, *centre)
        if not isinstance(poly, shapely.Polygon) or poly.area < 0.05 or \
                poly.intersects(keep_clear) or not shapely.box(*BOUNDS).contains(poly):
            continue
        ring = shapely.remove_repeated_points(poly.exterior)
        polygons.append(tuple(ring.coords[:-1]))
    return world(polygons, name=f"random-{seed}")


class Reference:
    """Shortest path lengths in F from shapely alone: a visibility graph over the vertices of
    the obstacles grown by r (fine round corners), visibility by shapely.intersects, heapq
    Dijkstra. Within about a millimetre of the exact geodesic."""

    def __init__(self, s: Scenario, *, margin: float = 0.0, quad_segs: int = 8):
        union = shapely.union_all([shapely.Polygon(o.polygon) for o in s.obstacles])
        self.reach = s.robot.radius + margin
        grown = union.buffer(self.reach, quad_segs=quad_segs)
        # Lines may touch the grown shape (its vertices lie on it), never enter it.
        self.blocked = union.buffer(self.reach * (1 - 1e-6), quad_segs=quad_segs)
        shapely.prepare(self.blocked)
        rings = [grown.exterior] if isinstance(grown, shapely.Polygon) else \
            [g.exterior for g in grown.geoms]
        rings += [i for g in getattr(grown, "geoms", [grown]) for i in g.interiors]
        nodes = np.vstack([np.asarray(r.coords)[:-1] for r in rings])
        xmin, ymin, xmax, ymax = s.bounds
        inside = (nodes[:, 0] >= xmin) & (nodes[:, 0] <= xmax) & (nodes[:, 1] >= ymin) & \
            (nodes[:, 1] <= ymax)
        self.nodes = nodes[inside]
        self.union = union

    def sees(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        lines = shapely.linestrings(np.stack(np.broadcast_arrays(a, b), axis=-2))
        return ~np.atleast_1d(shapely.intersects(lines, self.blocked))

    def from_goal(self, goal) -> np.ndarray:
        """Dijkstra from the goal: distance of every node (V,)."""
        n = len(self.nodes)
        g = np.asarray(goal, dtype=float)
        dist = np.full(n, np.inf)
        sees_goal = self.sees(self.nodes, g)
        dist[sees_goal] = np.hypot(*(self.nodes[sees_goal] - g).T)
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
        ok = self.sees(self.nodes[[i for i, _ in pairs]], self.nodes[[j for _, j in pairs]])
        adjacency: list[list[tuple[int, float]]] = [[] for _ in range(n)]
        for (i, j), visible in zip(pairs, ok, strict=True):
            if visible:
                w = float(np.hypot(*(self.nodes[i] - self.nodes[j])))
                adjacency[i].append((j, w))
                adjacency[j].append((i, w))
        heap = [(d, i) for i, d in enumerate(dist) if np.isfinite(d)]
        heapq.heapify(heap)
        done = np.zeros(n, dtype=bool)
        while heap:
            d, i = heapq.heappop(heap)
            if done[i]:
                continue
            done[i] = True
            for j, w in adjacency[i]:
                if d + w < dist[j]:
                    dist[j] = d + w
                    heapq.heappush(heap, (d + w, j))
        return dist

    def distance(self, point, goal, node_dist: np.ndarray) -> float:
        p = np.asarray(point, dtype=float)
        if self.sees(p, np.asarray(goal, dtype=float))[0]:
            return float(np.hypot(*(p - goal)))
        seen = self.sees(np.broadcast_to(p, self.nodes.shape), self.nodes)
        return float(np.min(np.hypot(*(self.nodes[seen] - p).T) + node_dist[seen],
                            initial=np.inf))


def rotation(angle: float, mirror: bool) -> np.ndarray:
    """The rotation by `angle` [rad], after a mirror image in x if `mirror`, (2, 2)."""
    c, d = np.cos(angle), np.sin(angle)
    return np.array([[c, -d], [d, c]]) @ (np.diag([-1.0, 1.0]) if mirror else np.eye(2))


def rigid_motion(angle: float, shift, mirror: bool):
    """A point's image under `rotation(angle, mirror)` then `shift`, as a tuple of floats."""
    rot = rotation(angle, mirror)

    def f(p) -> tuple[float, ...]:
        return tuple(float(v) for v in rot @ np.asarray(p, dtype=float) + shift)

    return f


def moved_bounds(bounds, f) -> tuple[float, float, float, float]:
    """The axis-aligned box around the images of the corners of `bounds` under `f`."""
    xmin, ymin, xmax, ymax = bounds
    corners = np.array([f(p) for p in ((xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax))])
    return (*corners.min(axis=0), *corners.max(axis=0))
