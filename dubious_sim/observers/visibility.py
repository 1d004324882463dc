"""Which points each observer sees: closed point-in-polygon tests, vectorised (numpy only).

Kept apart from `scenario.py` (which uses shapely to validate regions) so the planner's hot path
never touches shapely objects; `tests/test_visibility.py` checks it against shapely.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely

from dubious_sim.world.scenario import Observer, Scenario

# Points this close to an edge count as on it (closed regions, SPEC 1): relative to the size of
# the region, so that moving a scenario rigidly does not change what counts as the boundary.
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

    1e-9 of the region's extent, plus a few ulps of its coordinates so that a boundary point
    moved far away (rounded there) stays on the boundary; the second term changes with a
    translation only by rounding-sized amounts.
    """
    a = np.asarray(polygon, dtype=float)
    extent = float(np.max(a.max(axis=0) - a.min(axis=0)))
    return BOUNDARY_TOLERANCE * (1.0 + extent) + 8 * np.finfo(float).eps * float(np.max(np.abs(a)))


def in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Closed point-in-polygon test.

    Args:
        points: query points, shape (..., 2), [m].
        polygon: vertices of a simple polygon, shape (V, 2), [m], ring not repeated.

    Returns:
        Boolean array, shape (...): True inside or on the boundary.
    """
    p = np.asarray(points, dtype=float)
    px, py = p[..., 0], p[..., 1]
    a = np.asarray(polygon, dtype=float)
    tol = edge_tolerance(a)
    (xmin, ymin), (xmax, ymax) = a.min(axis=0) - tol, a.max(axis=0) + tol
    in_box = (px >= xmin) & (px <= xmax) & (py >= ymin) & (py <= ymax)
    if is_box(a):
        # A rectangle with its boundary band: the same rule as the compiled cost kernel.
        return in_box
    tol2 = tol * tol
    inside = np.zeros(px.shape, dtype=bool)
    on_edge = np.zeros(px.shape, dtype=bool)
    # A loop over the few edges, each step vectorised over every point.
    for (ax, ay), (bx, by) in zip(a, np.roll(a, -1, axis=0), strict=True):
        ex, ey = bx - ax, by - ay
        rx, ry = px - ax, py - ay
        # Crossing number (even-odd rule), half-open in y so a vertex counts once.
        if ey != 0.0:
            straddles = (ay > py) != (by > py)
            inside ^= straddles & (rx < ry * (ex / ey))
        # On the edge: squared distance to the segment within tolerance.
        length2 = ex * ex + ey * ey  # 0 for a repeated vertex: the distance to it
        s = np.clip((rx * ex + ry * ey) / length2, 0.0, 1.0) if length2 > 0.0 else 0.0
        dx, dy = rx - s * ex, ry - s * ey
        on_edge |= dx * dx + dy * dy <= tol2
    # Outside the tolerance-widened bounding box nothing is inside or near an edge.
    return in_box & (inside | on_edge)


def masks(scenario: Scenario, points: np.ndarray, *, times: np.ndarray | None = None
          ) -> np.ndarray:
    """The visibility stage: which observer sees which point (docs/method.md section 2).

    Every consumer (beliefs, scores, the DUBIOUS cost, the direct planner, live beliefs) takes
    its masks from here: one definition per observer model.

    Args:
        scenario: the observers (and obstacles, which occlude sensors).
        points: shape (..., N, 2), [m].
        times: when each of the N points is passed, shape (N,), [s]; needed only when an
            observer moves (its pose is taken at each point's time).

    Returns:
        Boolean array, shape (O, ..., N).
    """
    if any(o.sensor is not None for o in scenario.observers):
        raise NotImplementedError("sensor observers: visibility model not built yet")
    return visibility(points, scenario.observers)


def visibility(points: np.ndarray, observers: Sequence[Observer]) -> np.ndarray:
    """Which observer sees which point.

    Args:
        points: shape (..., 2), [m].
        observers: O observers.

    Returns:
        Boolean array, shape (O, ...).
    """
    return np.stack([in_polygon(points, o.region_array) for o in observers])


def sees_everything(observer: Observer, bounds: tuple[float, float, float, float]) -> bool:
    """True for a "full-observability" observer: its region covers all of E (docs/method.md
    section 3). A sensor never counts: obstacles and its range bound what it sees."""
    if observer.region is None:
        return False
    return bool(shapely.Polygon(observer.region).covers(shapely.box(*bounds)))
