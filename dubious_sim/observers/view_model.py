"""The scenario packed for the compiled visibility rules: observers, sensors' poses and sight
tables, view-blocking obstacles (docs/method.md section 2).

`view_model` runs once per scenario (per plan); `visibility.model_masks` then asks the rules
(`view_rules`) as often as a loop needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dubious_sim.observers import sight_tables
from dubious_sim.world import precomputed
from dubious_sim.world.precomputed import WorldData
from dubious_sim.world.scenario import Observer, Obstacle, Scenario, Sensor

# Points this close to an edge count as on it (closed regions): relative to the size of the
# shape, so that moving a scenario rigidly does not change what counts as the boundary.
BOUNDARY_TOLERANCE = 1e-9


def is_box(polygon: np.ndarray) -> bool:
    """True when the polygon (V, 2) is an axis-aligned rectangle (4 corners, any order/turn)."""
    a = np.asarray(polygon, dtype=float)
    if a.shape != (4, 2):
        return False
    xs, ys = np.unique(a[:, 0]), np.unique(a[:, 1])
    corners = {(float(x), float(y)) for x, y in a}
    return len(xs) == 2 and len(ys) == 2 and corners == {(x, y) for x in xs for y in ys}


def edge_tolerance(polygon: np.ndarray) -> float:
    """Distance within which a point counts as on the boundary, [m].

    1e-9 of the shape's extent, plus a few ulps of its coordinates so that a boundary point
    moved far away (rounded there) stays on the boundary; the second term changes with a
    translation only by rounding-sized amounts.
    """
    a = np.asarray(polygon, dtype=float)
    extent = float(np.max(a.max(axis=0) - a.min(axis=0)))
    return BOUNDARY_TOLERANCE * (1.0 + extent) + 8 * np.finfo(float).eps * float(np.max(np.abs(a)))


def sensor_tolerance(sensor: Sensor) -> float:
    """The band of a sensor's range circle and cone edges, [m]: as `edge_tolerance`, with the
    range as the extent and the positions it takes as the coordinates."""
    positions = np.array([k.position for k in sensor.path] or [sensor.position], dtype=float)
    return (BOUNDARY_TOLERANCE * (1.0 + sensor.range)
            + 8 * np.finfo(float).eps * float(np.max(np.abs(positions))))


@dataclass(frozen=True)
class ViewModel:
    """A scenario's observers and view-blocking obstacles packed into arrays for `view_rules`.

    Rows of the masks follow the scenario's observer order; region observers and sensors are
    each evaluated by one kernel call.
    """

    names: tuple[str, ...]
    """Observer names in scenario order, (O,): the rows of every mask."""
    region_rows: np.ndarray
    """Mask row of each region observer, int, shape (R,)."""
    polygons: np.ndarray
    """Region vertices, zero-padded, shape (R, V_max, 2), [m]."""
    counts: np.ndarray
    """Vertices used per region, int, shape (R,)."""
    tolerances: np.ndarray
    """Boundary band per region, shape (R,), [m] (`edge_tolerance`)."""
    boxes: np.ndarray
    """Bounding box widened by the band per region, (R, 4) [xmin, ymin, xmax, ymax], [m]."""
    rectangles: np.ndarray
    """True where the region is an axis-aligned rectangle (the box decides), bool, (R,)."""
    sensors: tuple[Sensor, ...]
    """The sensors, in scenario order, (S,)."""
    sensor_rows: np.ndarray
    """Mask row of each sensor, int, shape (S,)."""
    static_poses: np.ndarray
    """Pose at t = 0: c_x, c_y [m], cos, sin of the heading, shape (S, 1, 1, 4)."""
    ranges: np.ndarray
    """Range per sensor, shape (S,), [m]."""
    half_sin: np.ndarray
    """sin(fov / 2) per sensor, shape (S,)."""
    half_cos: np.ndarray
    """cos(fov / 2) per sensor, shape (S,)."""
    full: np.ndarray
    """True where fov = 360 deg, bool, shape (S,)."""
    sensor_tolerances: np.ndarray
    """Band of range and cone per sensor, shape (S,), [m] (`sensor_tolerance`)."""
    obstacle_polygons: np.ndarray
    """View-blocking obstacles' vertices, zero-padded, shape (Q, W_max, 2), [m]."""
    obstacle_counts: np.ndarray
    """Vertices used per obstacle, int, shape (Q,)."""
    obstacle_convex: np.ndarray
    """True where the obstacle is convex (half-plane clipping decides), bool, shape (Q,)."""
    obstacle_normals: np.ndarray
    """Inward unit edge normals (0 for a zero-length edge), shape (Q, W_max, 2)."""
    obstacle_offsets: np.ndarray
    """n_e . a_e + band per edge (-inf for a zero-length edge), shape (Q, W_max), [m]."""
    obstacle_tolerances: np.ndarray
    """Band per obstacle, shape (Q,), [m] (`edge_tolerance`)."""
    sensor_moving: np.ndarray
    """True for a sensor with a keyframe path, bool, shape (S,)."""
    table_gaps: np.ndarray
    """Each static sensor's half-plane gaps (`occlusion.pose_gaps`), shape (S, Q, W_max), [m]."""
    table_starts: np.ndarray
    """Each static sensor's sight table: bin k is entries starts[k] to starts[k + 1], int,
    shape (S, M + 1) (`sight_tables.sight_table`)."""
    table_q: np.ndarray
    """Sight-table entries: the obstacle, int, shape (S, M Q)."""
    table_near2: np.ndarray
    """Sight-table entries: nearer than this (squared) the obstacle is not met, (S, M Q), [m^2]."""
    table_far2: np.ndarray
    """Sight-table entries: farther than this (squared) it surely blocks, (S, M Q), [m^2]."""

    @property
    def n_observers(self) -> int:
        """O, the number of observers."""
        return len(self.names)

    @property
    def moving(self) -> bool:
        """True when some sensor moves: masks then need the points' times."""
        return bool(self.sensor_moving.any())


def _padded(polygons: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Polygons (V_i, 2) as one zero-padded (P, V_max, 2) array and the counts (P,)."""
    v_max = max((len(p) for p in polygons), default=1)
    out = np.zeros((len(polygons), v_max, 2))
    for i, p in enumerate(polygons):
        out[i, : len(p)] = p
    return out, np.array([len(p) for p in polygons], dtype=np.int64)


def _half_planes(polygon: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray, bool]:
    """Inward unit normals, offsets n . a + tol, and whether the polygon is convex."""
    a = np.asarray(polygon, dtype=float)
    e = np.roll(a, -1, axis=0) - a
    length = np.hypot(e[:, 0], e[:, 1])
    turns = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    turns = turns[(length > 0) & (np.roll(length, -1) > 0)]
    convex = bool(np.all(turns >= 0) or np.all(turns <= 0))
    area2 = float(np.sum(a[:, 0] * np.roll(a[:, 1], -1) - np.roll(a[:, 0], -1) * a[:, 1]))
    sign = 1.0 if area2 > 0 else -1.0  # counter-clockwise: the interior is on the left
    with np.errstate(invalid="ignore", divide="ignore"):
        normals = sign * np.column_stack([-e[:, 1], e[:, 0]]) / length[:, None]
    normals[length == 0] = 0.0
    offsets = np.einsum("ij,ij->i", normals, a) + tol
    offsets[length == 0] = -np.inf
    return normals, offsets, convex


def _eroded(polygon: np.ndarray, normals: np.ndarray, tol: float, v_max: int) -> np.ndarray:
    """A convex polygon with every edge moved inwards by tol, zero-padded to (v_max, 2): vertex
    i where the moved lines of edges i - 1 and i meet (edges in a line: moved along its normal).
    Used for convex obstacles only, and only where the rule itself has found that a ray meets
    the moved polygon (so one thinner than 2 tol, which has no deep interior, never is)."""
    out = np.zeros((v_max, 2))
    for i, a in enumerate(polygon):
        n0, n1 = normals[i - 1], normals[i]
        det = n0[0] * n1[1] - n0[1] * n1[0]
        # n0 . x = n0 . a + tol and n1 . x = n1 . a + tol, solved for x - a.
        if abs(det) < 1e-12:
            out[i] = a + tol * n1
        else:
            out[i] = a + tol * np.array([n1[1] - n0[1], n0[0] - n1[0]]) / det
    return out


def view_model(scenario: Scenario, *, world: WorldData | None = None) -> ViewModel:
    """A scenario's observers and view-blocking obstacles packed for `model_masks`, held by its
    world's record (`precomputed.WorldData.view_model`, one per observer set: `scores.evaluate`
    asks on every call, the direct planner's search a few hundred times; the packed arrays are
    shared, never written).

    Args:
        world: the scenario's record (default: the store's).
    """
    world = precomputed.given(scenario, world)
    return world.view_model(scenario.observers, pack)


def pack(observers: tuple[Observer, ...], obstacles: tuple[Obstacle, ...]) -> ViewModel:
    """Pack observers and the obstacles among which they look for `model_masks`."""
    regions = [(i, o.region_array) for i, o in enumerate(observers) if o.sensor is None]
    sensors = [(i, o.sensor) for i, o in enumerate(observers) if o.sensor is not None]
    polygons, counts = _padded([r for _, r in regions])
    tolerances = np.array([edge_tolerance(r) for _, r in regions], dtype=float)
    lows = np.array([r.min(axis=0) for _, r in regions], dtype=float).reshape(-1, 2)
    highs = np.array([r.max(axis=0) for _, r in regions], dtype=float).reshape(-1, 2)
    boxes = np.hstack([lows - tolerances[:, None], highs + tolerances[:, None]])

    blocking = [o.array for o in obstacles if o.blocks_view]
    obstacle_polygons, obstacle_counts = _padded(blocking)
    obstacle_tolerances = np.array([edge_tolerance(p) for p in blocking], dtype=float)
    normals = np.zeros(obstacle_polygons.shape)
    offsets = np.full(obstacle_polygons.shape[:2], -np.inf)
    convex = np.zeros(len(blocking), dtype=bool)
    for q, p in enumerate(blocking):
        normals[q, : len(p)], offsets[q, : len(p)], convex[q] = _half_planes(
            p, obstacle_tolerances[q])

    half = np.radians([s.fov_deg for _, s in sensors]) / 2
    static_poses = sensor_poses([s for _, s in sensors], np.zeros(1)).reshape(-1, 4)
    n_sensors = len(sensors)
    n_bins = sight_tables.STATIC_BINS
    while n_bins > sight_tables.MOVING_BINS and (n_sensors * n_bins * len(blocking)
                                              > sight_tables.MAX_TABLE_ENTRIES):
        n_bins //= 2
    v_max = obstacle_polygons.shape[1]
    tables = (np.zeros((n_sensors, *obstacle_polygons.shape[:2])),
              np.zeros((n_sensors, n_bins + 1), dtype=np.int64),
              np.zeros((n_sensors, n_bins * len(blocking)), dtype=np.int64),
              np.zeros((n_sensors, n_bins * len(blocking))),
              np.zeros((n_sensors, n_bins * len(blocking))))
    if n_sensors and blocking:
        eroded = np.array([_eroded(p, normals[q, : len(p)], obstacle_tolerances[q], v_max)
                           for q, p in enumerate(blocking)])
        sight_tables.sight_tables(static_poses, obstacle_polygons, obstacle_counts, convex,
                               normals, offsets, eroded, True, *tables)
    return ViewModel(
        names=tuple(o.name for o in observers),
        region_rows=np.array([i for i, _ in regions], dtype=np.int64),
        polygons=polygons, counts=counts, tolerances=tolerances, boxes=boxes,
        rectangles=np.array([is_box(r) for _, r in regions], dtype=bool),
        sensors=tuple(s for _, s in sensors),
        sensor_rows=np.array([i for i, _ in sensors], dtype=np.int64),
        static_poses=static_poses.reshape(-1, 1, 1, 4),
        ranges=np.array([s.range for _, s in sensors], dtype=float),
        half_sin=np.sin(half), half_cos=np.cos(half),
        full=np.array([s.fov_deg >= 360.0 for _, s in sensors], dtype=bool),
        sensor_tolerances=np.array([sensor_tolerance(s) for _, s in sensors], dtype=float),
        obstacle_polygons=obstacle_polygons, obstacle_counts=obstacle_counts,
        obstacle_convex=convex, obstacle_normals=normals, obstacle_offsets=offsets,
        obstacle_tolerances=obstacle_tolerances,
        sensor_moving=np.array([s.moving for _, s in sensors], dtype=bool),
        table_gaps=tables[0], table_starts=tables[1], table_q=tables[2], table_near2=tables[3],
        table_far2=tables[4])


def sensor_poses(sensors: list[Sensor] | tuple[Sensor, ...], times: np.ndarray) -> np.ndarray:
    """Each sensor's pose at each time: c_x, c_y, cos, sin of the heading, (S, T, 4)."""
    out = np.empty((len(sensors), times.size, 4))
    for s, sensor in enumerate(sensors):
        position, heading = sensor.poses(times)
        out[s, :, :2] = position
        out[s, :, 2], out[s, :, 3] = np.cos(heading), np.sin(heading)
    return out
