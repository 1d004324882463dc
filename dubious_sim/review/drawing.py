"""The Rerun-free geometry the recording draws: hatching, labels, cone times, fills, rings."""

from __future__ import annotations

import math

import numpy as np
import shapely

from dubious_sim.world.scenario import Observer, Obstacle, Scenario

CONE_RATE_HZ = 10.0
"""Rate at which a moving sensor's visible set is drawn over `sim_time` [Hz], while the
draws of all moving sensors together fit `MAX_CONE_DRAWS`."""
MAX_CONE_DRAWS = 2400
"""Visible sets of moving sensors a recording draws, summed over the sensors (docs/formats.md
section 6): each costs an occlusion and a hatching (about 5 ms and 100 KB on the 2-core
machine), so 16 sensors at 10 Hz over 590 s took 290 s and 1.7 GB; beyond, each sensor is drawn
at fewer, evenly spaced times (its first and last kept)."""
HATCH_LINES = 60
"""Hatch lines across the map's larger side that shade an observer's region: Rerun's 2-D views
draw no filled polygon and no transparency, so a region reads as an area by its hatching."""
HATCH_ANGLE_DEG = 45.0
"""A positive observer's hatching rises at this angle, a negative one's falls: where their
regions overlap, the hatchings cross."""
LABEL_SPAN = (0.15, 0.85)
"""A path's label sits at one of its waypoints in this part of the path (fractions of its
waypoints): the one farthest from every other path and label, so each sits beside its own line."""


def _heading_length(obs: Observer, sc: Scenario) -> float:
    """How long a sensor's heading arrow is drawn: its range, at most a tenth of the map."""
    assert obs.sensor is not None
    xmin, ymin, xmax, ymax = sc.bounds
    return min(obs.sensor.range, 0.1 * max(xmax - xmin, ymax - ymin))


def _observer_hatch(shape: shapely.Geometry, obs: Observer, sc: Scenario) -> list[np.ndarray]:
    """What an observer sees, `shape`, hatched: `HATCH_LINES` across the map's larger side,
    rising for a positive observer and falling for a negative one."""
    xmin, ymin, xmax, ymax = sc.bounds
    return _hatch(shape, max(xmax - xmin, ymax - ymin) / HATCH_LINES,
                  HATCH_ANGLE_DEG if obs.positive else -HATCH_ANGLE_DEG)


def _hatch(shape: shapely.Geometry, spacing: float, angle_deg: float) -> list[np.ndarray]:
    """Parallel segments `spacing` apart at `angle_deg`, clipped to `shape` (a shapely
    (Multi)Polygon; holes stay bare), on lines fixed in the map so that the hatchings of two
    regions of one sign line up where they overlap."""
    if shape.is_empty:
        return []
    angle = math.radians(angle_deg)
    along, across = np.array([math.cos(angle), math.sin(angle)]), \
        np.array([-math.sin(angle), math.cos(angle)])
    xy = shapely.get_coordinates(shape)
    a, c = xy @ along, xy @ across
    offsets = np.arange(math.ceil(c.min() / spacing), math.floor(c.max() / spacing) + 1) * spacing
    if offsets.size == 0:
        return []
    low, high = a.min() - spacing, a.max() + spacing
    lines = shapely.MultiLineString([[o * across + low * along, o * across + high * along]
                                     for o in offsets])
    return [np.asarray(part.coords) for part in shapely.get_parts(shape.intersection(lines))
            if isinstance(part, shapely.LineString) and part.length > 0.0]


def _label_spots(paths: dict[str, np.ndarray], same: dict[str, str]) -> dict[str, np.ndarray]:
    """Where each path's label goes: the waypoint within `LABEL_SPAN` of the path farthest from
    every other path (an identical one aside: see `palette.same_paths`) and from the labels
    placed before it, so that each label sits on its own line, apart from the others."""
    spots: dict[str, np.ndarray] = {}
    for label, waypoints in paths.items():
        xy = np.asarray(waypoints, dtype=float)
        lo, hi = (round(f * (len(xy) - 1)) for f in LABEL_SPAN)
        candidates = xy[lo:hi + 1]
        clearance = np.full(len(candidates), np.inf)
        for other, path in paths.items():
            if other != label and same.get(other, other) != same.get(label, label):
                clearance = np.minimum(clearance, _distance_to_polyline(
                    candidates, np.asarray(path, dtype=float)))
        for spot in spots.values():
            clearance = np.minimum(clearance, np.linalg.norm(candidates - spot, axis=1))
        spots[label] = candidates[int(np.argmax(clearance))]  # the first of equals: no inf-inf
    return spots


def _distance_to_polyline(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance of each point (P, 2) to the polyline (L, 2), [m]; (P,)."""
    if len(line) == 1:
        return np.linalg.norm(points - line[0], axis=1)
    a, b = line[:-1], line[1:]
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    ap = points[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("pij,ij->pi", ap, ab) / np.where(length2 > 0, length2, 1.0), 0, 1)
    nearest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - nearest, axis=2).min(axis=1)


def _moving_count(sc: Scenario) -> int:
    """How many of the scenario's observers are moving sensors."""
    return sum(obs.moving for obs in sc.observers)


def _cone_times(sim_time: np.ndarray, sensors: int = 1) -> np.ndarray:
    """When a moving sensor is drawn, [s]: every 1 / `CONE_RATE_HZ` s over the run, its end
    included, while `sensors` moving sensors drawn as often fit `MAX_CONE_DRAWS`; else
    `MAX_CONE_DRAWS // sensors` (at least 2) evenly spaced times from 0 to the end."""
    end = float(sim_time[-1]) if len(sim_time) else 0.0
    times = np.unique(np.r_[np.arange(0.0, end, 1.0 / CONE_RATE_HZ), end])
    most = max(2, MAX_CONE_DRAWS // max(sensors, 1))
    return times if len(times) <= most else np.unique(np.linspace(0.0, end, most))


def _rings(shape: shapely.Geometry) -> list[np.ndarray]:
    """The closed rings of a visible set (outer and holes), each (V, 2), ring not repeated."""
    return [np.asarray(ring.coords)[:-1] for part in getattr(shape, "geoms", [shape])
            if part.geom_type == "Polygon" and not part.is_empty
            for ring in (part.exterior, *part.interiors)]


def _fill_stripes(obstacle: Obstacle, width: float) -> list[np.ndarray]:
    """Segments `width` apart along the obstacle's longer side, across the obstacle shrunk by
    their half-thickness, so that drawn `0.55 width` thick they cover it without spilling over
    its edge (round caps)."""
    inner = shapely.Polygon(obstacle.polygon).buffer(-0.55 * width)
    if inner.is_empty:
        return []
    x0, y0, x1, y1 = inner.bounds
    along_x = x1 - x0 >= y1 - y0
    low, high = (y0, y1) if along_x else (x0, x1)
    out = []
    for c in np.arange(low + 0.5 * width, high, width):
        line = [(x0 - 1, c), (x1 + 1, c)] if along_x else [(c, y0 - 1), (c, y1 + 1)]
        out += [np.asarray(part.coords) for part in
                shapely.get_parts(inner.intersection(shapely.LineString(line)))
                if isinstance(part, shapely.LineString) and part.length > 0.0]
    return out
