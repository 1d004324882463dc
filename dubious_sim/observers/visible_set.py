"""What an observer sees, as a shape for drawing (docs/method.md sections 2 and 12).

A region observer's visible set is its region. A sensor's is its cone (the disc sector of its
range and fov) minus the shadows of the view-blocking obstacles, clipped to the environment:
the occluded cone, with holes and several parts where obstacles cut it. Arcs are polygons with
at most `CHORD_ERROR` between chord and arc. The masks (`visibility.masks`) stay the definition
of what is seen; this shape agrees with them away from its boundary (tested by sampling).
"""

from __future__ import annotations

import math

import numpy as np
import shapely

from dubious_sim.errors import ScenarioError
from dubious_sim.world import precomputed
from dubious_sim.world.scenario import Observer, Scenario

CHORD_ERROR = 1e-3
"""Largest distance between an arc and the chords that draw it, [m]."""
MAX_ARC_SEGMENTS = 20_000
"""Most chords per full turn: past a range of about 5 km the chord error exceeds 1 mm."""
SNAP = 1e-9
"""Overlays are snapped to a grid of this times the environment's size (far below 1 mm)."""


def visible_set(observer: Observer, scenario: Scenario, *, t: float = 0.0) -> shapely.Geometry:
    """The set the observer sees at time t, clipped to the environment E.

    Args:
        observer: one of the scenario's observers.
        scenario: the environment and the obstacles that occlude sensors.
        t: time, [s]; a moving sensor is taken at its pose then.

    Returns:
        A shapely (Multi)Polygon, possibly with holes; empty when it sees nothing of E.
    """
    environment = shapely.box(*scenario.bounds)
    if observer.sensor is None:
        return shapely.Polygon(observer.region).intersection(environment)
    sensor = observer.sensor
    positions, headings = sensor.poses(np.array([float(t)]))
    c = positions[0]
    heading = float(headings[0])
    corners = np.array(environment.exterior.coords)[:-1]
    farthest = float(np.max(np.hypot(*(corners - c).T)))
    cone = _sector(c, heading, math.radians(sensor.fov_deg), sensor.range, farthest)
    # Overlays snapped to a grid far finer than the arcs' chords: near-degenerate slivers
    # (an edge seen almost edge-on) would otherwise break GEOS's topology.
    grid = SNAP * max(scenario.bounds[2] - scenario.bounds[0],
                      scenario.bounds[3] - scenario.bounds[1])
    reach = max(min(sensor.range, farthest), 1e-9)
    shadows = [_shadow(c, o.array, reach, grid) for o in scenario.obstacles if o.blocks_view]
    seen = (shapely.difference(cone, shapely.union_all(shadows, grid_size=grid), grid_size=grid)
            if shadows else cone)
    return shapely.intersection(seen, environment, grid_size=grid)


BLIND_AREA = 1e-9
"""An observer that sees less than this share of E's area of the free space sees nothing."""


def check_observers_see(scenario: Scenario, *, label: str) -> None:
    """Refuse an observer that can never see the robot (docs/formats.md section 1): a region
    or a static sensor's occluded cone that covers no area of the free space F (a region
    inside an obstacle, a sensor on E's edge facing out), or a sensor whose cone has no area
    (range or fov of 1e-9). A moving sensor is checked by its cone's size only: its poses
    between keyframes may see what its keyframes do not. One shapely overlay per observer.

    Raises:
        ScenarioError: one line naming the file, the observer and why.
    """
    environment = shapely.box(*scenario.bounds)
    tiny = BLIND_AREA * environment.area
    free = None
    for i, obs in enumerate(scenario.observers):
        where = f"{label}: observers[{i}] ({obs.name!r})"
        if obs.sensor is not None:
            sensor = obs.sensor
            diagonal = math.hypot(scenario.bounds[2] - scenario.bounds[0],
                                  scenario.bounds[3] - scenario.bounds[1])
            cone = 0.5 * math.radians(sensor.fov_deg) * min(sensor.range, diagonal) ** 2
            if cone <= tiny:
                raise ScenarioError(f"{where}.sensor: its cone (range {sensor.range:g} m, fov "
                                    f"{sensor.fov_deg:g} deg) has no area; an observer must see "
                                    "some of the map (expected a larger range or fov)")
            if sensor.moving:
                continue
        if free is None:
            free = precomputed.of(scenario).space.region() if scenario.obstacles else environment
        seen = visible_set(obs, scenario)
        if shapely.intersection(seen, free).area > tiny:
            continue
        if obs.sensor is None:
            raise ScenarioError(f"{where}.region: covers none of the free space (it lies inside "
                                "the obstacles grown by robot.radius); an observer must see "
                                "some of the map")
        raise ScenarioError(f"{where}.sensor: sees none of the free space from its position "
                            "(it faces out of environment.bounds, or obstacles hide all of its "
                            "cone); an observer must see some of the map")


def _arc(c: np.ndarray, radius: float, start: float, sweep: float, step: float) -> np.ndarray:
    """Points on the circle about c from angle `start` through `sweep` [rad], chords <= step."""
    n = max(1, math.ceil(abs(sweep) / step))
    angles = start + sweep * np.linspace(0.0, 1.0, n + 1)
    return c + radius * np.column_stack([np.cos(angles), np.sin(angles)])


def _sector(c: np.ndarray, heading: float, fov: float, reach: float,
            farthest: float) -> shapely.Geometry:
    """The closed cone |p - c| <= reach, angle(p - c, heading) <= fov / 2, as a polygon.

    A range past the farthest corner of E draws no arc inside E: a coarse circle beyond it
    does (a chord of 1/6 turn stays outside a circle of half its radius).
    """
    if reach >= farthest:
        radius, step = 2.0 * farthest + 1.0, math.pi / 3
    else:
        radius = reach
        step = max(2.0 * math.acos(max(1.0 - CHORD_ERROR / reach, -1.0)),
                   2 * math.pi / MAX_ARC_SEGMENTS)
    if fov >= 2 * math.pi:
        return shapely.Polygon(_arc(c, radius, 0.0, 2 * math.pi, step)[:-1])
    rim = _arc(c, radius, heading - fov / 2, fov, step)
    return shapely.Polygon(np.vstack([c, rim]))


def _shadow(c: np.ndarray, polygon: np.ndarray, reach: float, grid: float) -> shapely.Geometry:
    """Every point, within `reach` of c, whose sight line from c meets the obstacle: the
    obstacle itself and, behind each of its edges, the part of the plane the edge hides.

    An edge through c hides nothing of area (c on the obstacle's boundary: the other edges
    bound what the obstacle hides), nor does an edge seen exactly edge-on.
    """
    pieces = [shapely.Polygon(polygon)]
    far = 2.0 * max(reach, float(np.max(np.hypot(*(polygon - c).T))))
    for a, b in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        u, v = a - c, b - c
        cross = float(u[0] * v[1] - u[1] * v[0])
        if abs(cross) <= 1e-12 * float(np.hypot(*u) * np.hypot(*v)):
            continue  # through c, or edge-on
        start = math.atan2(u[1], u[0])
        sweep = math.atan2(cross, float(u @ v))  # signed, |sweep| < pi
        rim = _arc(c, far, start, sweep, math.pi / 3)
        pieces.append(shapely.Polygon(np.vstack([a, rim, b])))
    return shapely.union_all(pieces, grid_size=grid)
