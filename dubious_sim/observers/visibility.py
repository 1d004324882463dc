"""The visibility stage: which observer sees which point, as boolean masks (docs/method.md
section 2).

`masks` is the one entry point: beliefs, scores, the DUBIOUS cost, the direct planner and the
live beliefs all take their masks from it, and the rules themselves live once, compiled, in
`view_rules`. A hot loop packs the scenario once (`view_model`) and calls `model_masks`.
The packing's names are re-exported here, the stage's one front door.
"""

from __future__ import annotations

import numpy as np
import shapely

from dubious_sim.errors import ScenarioError
from dubious_sim.observers import view_rules
from dubious_sim.observers.view_model import (
    BOUNDARY_TOLERANCE,
    ViewModel,
    edge_tolerance,
    is_box,
    pack,
    sensor_poses,
    sensor_tolerance,
    view_model,
)
from dubious_sim.world.precomputed import WorldData
from dubious_sim.world.scenario import Observer, Scenario

__all__ = ["BOUNDARY_TOLERANCE", "ViewModel", "edge_tolerance", "in_polygon", "is_box", "masks",
           "model_masks", "pack", "schedule_poses", "sees_everything", "sensor_tolerance",
           "view_model", "waypoint_times"]

def masks(scenario: Scenario, points: np.ndarray, *, times: np.ndarray | None = None,
          world: WorldData | None = None) -> np.ndarray:
    """Which observer sees which point (docs/method.md section 2).

    A region observer sees the points of its closed region. A sensor sees p iff |p - c| <=
    range, the angle between p - c and its heading is <= fov / 2, and the sight line c -> p
    passes through no view-blocking obstacle's interior (touching its boundary or running
    along an edge does not block). A moving sensor is taken at its pose at each point's time.

    Args:
        scenario: the observers, and the obstacles that occlude sensors.
        points: shape (..., N, 2), [m].
        times: when each point is passed, shape (N,) or broadcastable to points.shape[:-1],
            [s]; required when a sensor moves, checked and otherwise unused.
        world: the scenario's record, which holds its view model (default: the store's).

    Returns:
        Boolean array, shape (O, ..., N).

    Raises:
        ValueError: points or times of the wrong shape, non-finite times, or a moving sensor
            and no times.
    """
    return model_masks(view_model(scenario, world=world), points, times=times)


def model_masks(model: ViewModel, points: np.ndarray, *, times: np.ndarray | None = None,
                poses: np.ndarray | None = None) -> np.ndarray:
    """`masks` on a packed scenario (`view_model`): for loops that ask again and again.

    Args:
        model: from `view_model`.
        points: shape (..., N, 2), [m].
        times: as in `masks`.
        poses: the sensors' poses at `times` (N,), from `schedule_poses(model, times)`: for
            a loop whose points keep one schedule, computed once instead of at every call.

    Returns:
        Boolean array, shape (O, ..., N).
    """
    points = np.asarray(points, dtype=float)
    if points.ndim < 1 or points.shape[-1] != 2:
        raise ValueError(f"points: shape {points.shape}; expected (..., N, 2)")
    leading = points.shape[:-1]
    n_steps = leading[-1] if leading else 1
    batch = points.reshape(-1, n_steps, 2)
    if not batch.flags.c_contiguous:
        batch = np.ascontiguousarray(batch)
    out = np.empty((model.n_observers, batch.shape[0], n_steps), dtype=bool)
    if len(model.region_rows):
        view_rules.region_masks(batch, model.polygons, model.counts, model.tolerances,
                                model.boxes, model.rectangles, model.region_rows, out)
    if poses is not None:
        timed = poses
    else:
        timed = None if times is None else _timed_poses(model, times, leading)
    if model.moving and timed is None:
        name = model.names[model.sensor_rows[[s.moving for s in model.sensors].index(True)]]
        raise ValueError(f"observer {name!r} moves (sensor.path): masks need times, when "
                         "each point is passed [s]")
    if len(model.sensor_rows):
        view_rules.sensor_masks(
            batch, model.static_poses if timed is None else timed, model.ranges,
            model.half_sin, model.half_cos, model.full, model.sensor_tolerances,
            model.sensor_moving, model.sensor_rows, model.obstacle_polygons, model.obstacle_counts,
            model.obstacle_convex, model.obstacle_normals, model.obstacle_offsets,
            model.obstacle_tolerances, model.table_gaps, model.table_starts, model.table_q,
            model.table_near2, model.table_far2, out)
    return out.reshape((model.n_observers, *leading))


def schedule_poses(model: ViewModel, times: np.ndarray) -> np.ndarray | None:
    """The sensors' poses at a schedule's times (N,) [s], for `model_masks(..., poses=)`:
    shape (S, 1, N, 4); None when no sensor moves."""
    t = np.asarray(times, dtype=float).reshape(-1)
    return _timed_poses(model, t, (1, len(t)))


def _timed_poses(model: ViewModel, times: np.ndarray, leading: tuple[int, ...]
                 ) -> np.ndarray | None:
    """Sensor poses at the points' times, (S, B_p, N_p, 4); None when no sensor moves."""
    t = np.asarray(times, dtype=float)
    try:
        fits = np.broadcast_shapes(t.shape, leading) == leading
    except ValueError:
        fits = False
    if not fits:
        raise ValueError(f"times: shape {t.shape}; expected (N,) or a shape that broadcasts "
                         f"to the points' {leading}")
    if not np.all(np.isfinite(t)):
        raise ValueError("times: expected finite times [s] (found NaN or infinity)")
    if not model.moving:
        return None
    n_steps = leading[-1] if leading else 1
    # One pose per step when every path has the same times (a schedule), else one per point.
    rows = (np.broadcast_to(t, (1, n_steps)) if t.ndim <= 1
            else np.broadcast_to(t, leading).reshape(-1, n_steps))
    timed = sensor_poses(model.sensors, np.ascontiguousarray(rows).reshape(-1))
    return timed.reshape(len(model.sensors), rows.shape[0], n_steps, 4)


def waypoint_times(scenario: Scenario, n_waypoints: int) -> np.ndarray | None:
    """When each waypoint is planned to be passed: t_j = j T / (N - 1), T = [task] duration,
    [s], shape (N,) (docs/method.md section 10); None when no observer moves (then nothing
    depends on time).

    Raises:
        ScenarioError: an observer moves and the scenario gives no duration (its default, 1.3 x
            the fastest timing of the initial path, needs the timing stage: the prepare step,
            `execution.prepare.prepare`, fills it in for every entry point).
    """
    if not scenario.moving_observers:
        return None
    if scenario.duration is None:
        name = next(o.name for o in scenario.observers if o.moving)
        raise ScenarioError(f"{scenario.name}: observer {name!r} moves: planning and scoring "
                            "need [task] duration (the prepare step, execution.prepare.prepare, "
                            "fills in the default, 1.3 x the fastest timing of the initial "
                            "path)")
    return np.arange(n_waypoints) * (scenario.duration / (n_waypoints - 1))


def in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """The closed point-in-polygon rule of a region observer, for one polygon.

    Args:
        points: query points, shape (..., 2), [m].
        polygon: vertices of a simple polygon, shape (V, 2), [m], ring not repeated.

    Returns:
        Boolean array, shape (...): True inside or on the boundary (within its band).
    """
    region = tuple((float(x), float(y)) for x, y in np.asarray(polygon, dtype=float))
    model = pack((Observer(name="region", motive=0.0, region=region),), ())
    points = np.asarray(points, dtype=float)
    return model_masks(model, points.reshape(*points.shape[:-1], 1, 2))[0, ..., 0]


def sees_everything(observer: Observer, bounds: tuple[float, float, float, float]) -> bool:
    """True for a "full-observability" observer: its region covers all of E (docs/method.md
    section 2). A sensor never counts: obstacles and its range bound what it sees."""
    if observer.region is None:
        return False
    return bool(shapely.Polygon(observer.region).covers(shapely.box(*bounds)))
