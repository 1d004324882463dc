"""The Rerun-free geometry the recording draws: hatching, labels, cone times, fills, rings."""

from __future__ import annotations

import math

import numpy as np
import shapely

from dubious_sim.review.palette import goal_labels
from dubious_sim.world.polylines import distance_to_polyline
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


def _label_spots(paths: dict[str, np.ndarray], same: dict[str, str], *, unit: float,
                 taken: list[np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """Where each path's label goes: one of its waypoints within `LABEL_SPAN`, chosen so that
    its label's box (`_label_box`) overlaps neither the boxes of the labels placed before it
    nor those in `taken` (the goals' and the start's, say), and among those the waypoint
    farthest from every other path (an identical one aside: see `palette.same_paths`), up to
    `LABEL_CLEAR` characters, then the one whose box is farthest from the other labels. When
    no waypoint's box is clear of the others, the one that overlaps them least. `unit` is one
    character's width [m] (`label_unit`)."""
    spots: dict[str, np.ndarray] = {}
    boxes = list(taken or [])
    for label, waypoints in paths.items():
        xy = np.asarray(waypoints, dtype=float)
        lo, hi = (round(f * (len(xy) - 1)) for f in LABEL_SPAN)
        candidates = xy[lo:hi + 1]
        text = f"{label} (= {same[label]})" if label in same else label
        clearance = np.full(len(candidates), np.inf)
        for other, path in paths.items():
            if other != label and same.get(other, other) != same.get(label, label):
                clearance = np.minimum(clearance, distance_to_polyline(
                    candidates, np.asarray(path, dtype=float)))
        clearance = np.minimum(clearance, LABEL_CLEAR * unit)
        own = _label_box(candidates, len(text), unit)
        apart = np.full(len(candidates), np.inf)
        for box in boxes:
            apart = np.minimum(apart, _box_gap(own, box))
        clear = apart > 0.0
        if clear.any():  # of the boxes that overlap no other, the clearest, then the farthest
            ranked = np.lexsort((-np.arange(len(candidates)), apart,
                                 np.where(clear, clearance, -1.0)))
            best = int(ranked[-1])  # the first of equals
        else:
            best = int(np.argmax(apart))
        spots[label] = candidates[best]
        boxes.append(own[best])
    return spots


LABEL_UNIT = 1.0 / 120.0
"""A label's character is drawn about this share of the map's larger side wide: Rerun draws
labels at a fixed size on screen (about 7 pixels a character), and a map fills a view some
850 pixels across."""
LABEL_CLEAR = 3.0
"""A path's label prefers waypoints farther from the other paths, up to this many characters:
beyond, the label's place along its line is left to keeping it clear of the other labels."""
LABEL_BELOW = (0.5, 2.5)
"""Rerun draws a point's label centred under it, from about this many characters under the
point to this many (its text and background)."""


def label_unit(sc: Scenario) -> float:
    """One label character's width on the scenario's map [m] (`LABEL_UNIT`)."""
    xmin, ymin, xmax, ymax = sc.bounds
    return LABEL_UNIT * max(xmax - xmin, ymax - ymin)


def label_anchor(centre: np.ndarray, radius: float | np.ndarray, unit: float) -> np.ndarray:
    """Where the labels of points of `radius` [m] (a number, or one per point) at `centre`
    (shape (2,) or (K, 2)) are anchored: under each disc's edge by a fifth of a character, so
    that the text (drawn under its anchor) is clear of the disc; anchored on its centre, Rerun
    drew it over the disc."""
    anchor = np.array(centre, dtype=float)
    anchor[..., 1] -= np.asarray(radius, dtype=float) + 0.2 * unit
    return anchor


def _label_box(anchors: np.ndarray, chars: int, unit: float) -> np.ndarray:
    """The boxes (K, 4) [xmin, ymin, xmax, ymax] that labels of `chars` characters anchored at
    `anchors` (K, 2) cover, as Rerun draws them (`LABEL_BELOW`; y up)."""
    anchors = np.atleast_2d(np.asarray(anchors, dtype=float))
    half = 0.5 * (max(chars, 1) + 1) * unit
    top, bottom = LABEL_BELOW
    return np.column_stack([anchors[:, 0] - half, anchors[:, 1] - bottom * unit,
                            anchors[:, 0] + half, anchors[:, 1] - top * unit])


def _box_gap(boxes: np.ndarray, box: np.ndarray) -> np.ndarray:
    """How far each of `boxes` (K, 4) is from `box` (4,): the larger of the gaps along x and
    along y, > 0 when apart, <= 0 (minus the smaller overlap) when they overlap."""
    gap_x = np.maximum(box[0] - boxes[:, 2], boxes[:, 0] - box[2])
    gap_y = np.maximum(box[1] - boxes[:, 3], boxes[:, 1] - box[3])
    return np.maximum(gap_x, gap_y)


START_RADIUS = 0.2
"""The start's disc [m]."""


def goal_radii(sc: Scenario) -> np.ndarray:
    """The goals' discs [m]: the true goal's larger."""
    return np.array([0.35 if i == sc.true_index else 0.22 for i in range(len(sc.goals))])


def _map_label_boxes(sc: Scenario) -> list[np.ndarray]:
    """The boxes of the goals', the start's and the obstacles' labels (`_label_box`; an
    obstacle's name is anchored at the mean of its vertices), which the paths' labels keep
    clear of."""
    unit = label_unit(sc)
    anchors = label_anchor(sc.goal_positions, goal_radii(sc), unit)
    boxes = [_label_box(a, len(text), unit)[0] for a, text in zip(anchors, goal_labels(sc),
                                                                   strict=True)]
    boxes.append(_label_box(label_anchor(np.asarray(sc.start), START_RADIUS, unit), 1,
                            unit)[0])
    boxes += [_label_box(o.array.mean(axis=0), len(o.name), unit)[0] for o in sc.obstacles]
    return boxes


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
