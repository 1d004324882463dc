"""Free space F = E minus every obstacle grown by the robot's radius, and collision checks
(docs/method.md section 9).

A point q is in F when it lies in E and its distance to every obstacle is at least r; a path
is collision-free when every segment [q_j, q_{j+1}] lies in F, which `segment_clearances`
decides exactly (the distance of each segment to the obstacle polygons, compiled).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
import shapely.geometry

from dubious_sim.world import clearance
from dubious_sim.world.clearance import ObstacleArrays
from dubious_sim.world.scenario import Obstacle

EXECUTION_MARGIN = 0.015
"""Clearance the planners keep beyond r, [m]: the timed path strays up to 9 mm from the
waypoint polyline at corners (docs/method.md section 11) and the tracker adds well under 1 mm,
so a plan with this much room executes without touching an obstacle."""
DRAWING_QUAD_SEGMENTS = 16
"""Segments per quarter circle of the grown obstacles drawn or unioned with shapely."""


@dataclass(frozen=True, eq=False)  # identity: one per world record (`precomputed`)
class FreeSpace:
    """The world the robot moves in: E, the obstacles and the robot's radius."""

    bounds: tuple[float, float, float, float]
    """Environment E as [xmin, ymin, xmax, ymax], [m]."""
    radius: float
    """Robot radius r, [m]."""
    obstacles: tuple[Obstacle, ...]
    """The obstacles, in file order."""
    arrays: ObstacleArrays
    """The obstacles packed for the compiled kernels."""
    tolerance: float
    """Rounding allowance of clearance comparisons, [m]: 1e-9 of the map's size (plus r)."""

    @property
    def empty(self) -> bool:
        """True without obstacles (F = E)."""
        return not self.obstacles

    def grown(self, margin: float = 0.0) -> shapely.Geometry:
        """The union of the obstacles grown by r + margin (round corners), for drawing and
        tests; the kernels use exact distances instead."""
        polygons = [shapely.Polygon(o.polygon) for o in self.obstacles]
        return shapely.buffer(shapely.union_all(polygons), self.radius + margin,
                              quad_segs=DRAWING_QUAD_SEGMENTS)

    def region(self) -> shapely.Geometry:
        """F as a shapely geometry (holes and several parts allowed), for drawing and tests."""
        return shapely.box(*self.bounds).difference(self.grown())


def build(bounds: tuple[float, float, float, float], obstacles: tuple[Obstacle, ...],
          radius: float) -> FreeSpace:
    """The free space of E = `bounds` among `obstacles` for a robot of `radius`, made now: a
    scenario's is its world's record's (`precomputed.of(scenario).space`), made once."""
    xmin, ymin, xmax, ymax = bounds
    size = max(xmax - xmin, ymax - ymin, abs(xmin), abs(xmax), abs(ymin), abs(ymax))
    return FreeSpace(bounds=bounds, radius=radius, obstacles=obstacles,
                     arrays=clearance.pack(obstacles), tolerance=1e-9 * (size + radius))


def clearances(space: FreeSpace, points: np.ndarray, *, cutoff: float = np.inf) -> np.ndarray:
    """Signed distance of points to the nearest obstacle (negative inside one), [m].

    Args:
        space: from `build` (a scenario's: `precomputed.of(scenario).space`).
        points: shape (..., 2), [m].
        cutoff: larger distances are reported as `cutoff`.

    Returns:
        Shape (...); `cutoff` everywhere without obstacles.
    """
    return clearance.point_clearance(space.arrays, points, cutoff=cutoff)


def segment_clearances(space: FreeSpace, path: np.ndarray) -> np.ndarray:
    """Distance of each segment [q_j, q_{j+1}] to the nearest obstacle (0 if it touches one).

    Args:
        space: from `build` (a scenario's: `precomputed.of(scenario).space`).
        path: waypoints, shape (..., N, 2), [m].

    Returns:
        Shape (..., N - 1), [m]; inf without obstacles.
    """
    return clearance.path_clearance(space.arrays, path)


def in_bounds(space: FreeSpace, points: np.ndarray) -> np.ndarray:
    """Whether each point (..., 2) lies in E (closed), shape (...)."""
    p = np.asarray(points, dtype=float)
    xmin, ymin, xmax, ymax = space.bounds
    return (p[..., 0] >= xmin) & (p[..., 0] <= xmax) & (p[..., 1] >= ymin) & (p[..., 1] <= ymax)


def collision_free(space: FreeSpace, path: np.ndarray, *, margin: float = 0.0) -> bool:
    """Whether every waypoint lies in E and every segment keeps r + margin from the obstacles.

    A segment that starts or ends at the path's first or last waypoint needs only as much room
    as that waypoint has (at least r for a start and goal in F): the robot is at rest there, so
    the timed path cannot stray from the segment.

    Args:
        space: from `build` (a scenario's: `precomputed.of(scenario).space`).
        path: waypoints, shape (N, 2), [m].
        margin: extra room beyond r, [m]; 0 is the definition of F (docs/method.md section 9).
    """
    p = np.asarray(path, dtype=float)
    if not in_bounds(space, p).all():
        return False
    if space.empty:
        return True
    return bool(np.all(segment_clearances(space, p) >= required_clearance(space, p, margin)))


def required_clearance(space: FreeSpace, path: np.ndarray, margin: float) -> np.ndarray:
    """Room each segment of `path` (N, 2) must keep from the obstacles, shape (N - 1,), [m]:
    r + margin, less at the two end segments if the endpoint itself has less (never below r),
    minus the rounding tolerance."""
    p = np.asarray(path, dtype=float)
    need = np.full(len(p) - 1, space.radius + margin)
    ends = clearances(space, p[[0, -1]])
    need[0] = min(need[0], max(ends[0], space.radius))
    need[-1] = min(need[-1], max(ends[1], space.radius))
    return need - space.tolerance


MAX_MERGED_TRIANGLES = 256
"""Polygons with more triangles than this keep their triangles as convex pieces (greedy
merging costs O(triangles^2) shapely tests)."""


def convex_pieces(obstacle: Obstacle) -> list[np.ndarray]:
    """A decomposition of the obstacle into convex polygons whose union is the obstacle:
    the polygon itself if convex, else its constrained Delaunay triangles merged greedily
    across shared edges while the union stays convex (Hertel and Mehlhorn's rule), for the
    simulator's convex collision shapes.

    Returns:
        Counter-clockwise rings, each shape (V_i, 2), [m].
    """
    polygon = shapely.Polygon(obstacle.polygon)
    if _convex(polygon):
        return [_ccw(polygon)]
    pieces = list(shapely.get_parts(shapely.constrained_delaunay_triangles(polygon)))
    merged = len(pieces) <= MAX_MERGED_TRIANGLES
    while merged:
        merged = False
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                shared = pieces[i].intersection(pieces[j])
                if shared.length <= 0.0:
                    continue  # no common edge (a shared vertex at most)
                union = shapely.union(pieces[i], pieces[j])
                if isinstance(union, shapely.Polygon) and _convex(union):
                    pieces[i] = shapely.remove_repeated_points(union.normalize())
                    del pieces[j]
                    merged = True
                    break
            if merged:
                break
    return [_ccw(p) for p in pieces]


def _convex(polygon: shapely.Polygon) -> bool:
    """Whether a polygon equals its convex hull (up to rounding)."""
    return bool(polygon.convex_hull.area <= polygon.area * (1.0 + 1e-9))


def _ccw(polygon: shapely.Polygon) -> np.ndarray:
    """The exterior ring, counter-clockwise, without collinear vertices or the closing one."""
    simple = shapely.simplify(shapely.geometry.polygon.orient(polygon, 1.0), 0.0)
    return np.asarray(simple.exterior.coords)[:-1]
