"""Which sight lines the obstacles block: the compiled occlusion rule (docs/method.md section 2).

A sight line c -> p is blocked when some point of it lies inside a view-blocking obstacle
deeper than the obstacle's band `tol` (about 1e-9 of its size): a line that touches an
obstacle, grazes a corner or runs along an edge is not blocked. The rule has two exact
algorithms: half-plane clipping for convex obstacles (boxes among them) and capsules and gaps
for any simple polygon; they agree on convex obstacles (tested).

The sensor kernel (`view_rules.sensor_masks`) asks this for every point in a cone; the sight
tables (`sight_tables`) keep most points from needing it.
"""

from __future__ import annotations

import numba
import numpy as np

ANGULAR_BINS = 64
"""Angular bins around a sensor pose (in pseudo-angle, see `pseudo_angle`)."""


@numba.njit(cache=True)
def convex_blocks(dx, dy, normals, gaps, q, count):  # pragma: no cover - compiled
    """Some point c + t d, t in [0, 1], lies in convex obstacle q deeper than its band.

    Inside a convex polygon the distance to the boundary is the smallest distance to an edge's
    line, so "deeper than tol" is the intersection of the edges' inner half-planes, each moved
    inwards by tol: n_e . x > n_e . a_e + tol. Clipping the segment by them (Cyrus-Beck) gives
    an open interval of t, which must meet [0, 1].

    Args:
        dx, dy: p - c, [m].
        normals: inward unit normals (Q, V_max, 2); zero for a zero-length edge.
        gaps: n_e . a_e + tol - n_e . c for this pose c, (Q, V_max), [m] (`pose_gaps`); -inf
            for a zero-length edge.
        q: the obstacle; count: its number of edges.
    """
    low, high = -np.inf, np.inf
    for e in range(count):
        rate = normals[q, e, 0] * dx + normals[q, e, 1] * dy
        gap = gaps[q, e]  # n.(c + t d) > n.a + tol  <=>  t rate > gap
        if rate > 0.0:
            low = max(low, gap / rate)
        elif rate < 0.0:
            high = min(high, gap / rate)
        elif gap >= 0.0:
            return False  # parallel to the edge and not deeper than the band: never inside
        if low >= high or low >= 1.0 or high <= 0.0:
            return False
    return True


@numba.njit(cache=True)
def pose_gaps(cx, cy, normals, offsets, counts, gaps):  # pragma: no cover - compiled
    """gaps[q, e] = offsets[q, e] - n_e . c: the half-planes of `convex_blocks` seen from c,
    computed once per sensor pose."""
    for q in range(normals.shape[0]):
        for e in range(counts[q]):
            gaps[q, e] = offsets[q, e] - (normals[q, e, 0] * cx + normals[q, e, 1] * cy)


@numba.njit(cache=True)
def crossing_inside(px, py, poly, count):  # pragma: no cover - compiled
    """Even-odd crossing number of (px, py) against the first `count` vertices of `poly`."""
    inside = False
    for e in range(count):
        ax, ay = poly[e, 0], poly[e, 1]
        f = e + 1 if e + 1 < count else 0
        bx, by = poly[f, 0], poly[f, 1]
        ey = by - ay
        # Half-open in y so that a vertex counts once.
        if ey != 0.0 and ((ay > py) != (by > py)) and (px - ax < (py - ay) * ((bx - ax) / ey)):
            inside = not inside
    return inside


@numba.njit(cache=True)
def _slab(value, rate, lower, upper):  # pragma: no cover - compiled
    """The t with lower <= value + t * rate <= upper, as (low, high); empty if low > high."""
    if rate == 0.0:
        return (-np.inf, np.inf) if lower <= value <= upper else (np.inf, -np.inf)
    t0, t1 = (lower - value) / rate, (upper - value) / rate
    return (t0, t1) if t0 <= t1 else (t1, t0)


@numba.njit(cache=True)
def _disc(cx, cy, dx, dy, qx, qy, tol):  # pragma: no cover - compiled
    """The t with |c + t d - q| <= tol, as (low, high); empty if low > high."""
    rx, ry = cx - qx, cy - qy
    a = dx * dx + dy * dy
    c = rx * rx + ry * ry - tol * tol
    if a == 0.0:
        return (-np.inf, np.inf) if c <= 0.0 else (np.inf, -np.inf)
    half_b = dx * rx + dy * ry
    disc = half_b * half_b - a * c
    if disc < 0.0:
        return (np.inf, -np.inf)
    root = np.sqrt(disc)
    return ((-half_b - root) / a, (-half_b + root) / a)


@numba.njit(cache=True)
def _capsule(cx, cy, dx, dy, ax, ay, bx, by, tol):  # pragma: no cover - compiled
    """The t at which c + t d lies within tol of the edge [a, b] (a convex capsule, so an
    interval): the union of the two end discs and the band along the edge."""
    low, high = _disc(cx, cy, dx, dy, ax, ay, tol)
    l1, h1 = _disc(cx, cy, dx, dy, bx, by, tol)
    if l1 <= h1:
        low, high = min(low, l1), max(high, h1)
    ex, ey = bx - ax, by - ay
    length = np.sqrt(ex * ex + ey * ey)
    if length > 0.0:
        nx, ny = -ey / length, ex / length
        rx, ry = cx - ax, cy - ay
        l2, h2 = _slab(nx * rx + ny * ry, nx * dx + ny * dy, -tol, tol)
        l3, h3 = _slab((ex * rx + ey * ry) / length, (ex * dx + ey * dy) / length, 0.0, length)
        l2, h2 = max(l2, l3), min(h2, h3)
        if l2 <= h2:
            low, high = min(low, l2), max(high, h2)
    return low, high


@numba.njit(cache=True)
def general_blocks(cx, cy, dx, dy, poly, count, tol, lows, highs):  # pragma: no cover
    """Some point c + t d, t in [0, 1], lies in a simple polygon deeper than its band.

    Exact for any simple polygon: the t within tol of some edge form a union of intervals (one
    capsule per edge); every gap between them is a piece of the segment that meets no edge, so
    it lies wholly inside or wholly outside, and its midpoint (farther than tol from every edge)
    decides by the crossing number.

    Args:
        cx, cy: the sensor, [m]; dx, dy: p - c, [m].
        poly: vertices (V_max, 2), [m]; count: number of vertices.
        tol: the obstacle's band, [m].
        lows, highs: scratch space, (V_max,) each.
    """
    m = 0
    for e in range(count):
        f = e + 1 if e + 1 < count else 0
        low, high = _capsule(cx, cy, dx, dy, poly[e, 0], poly[e, 1], poly[f, 0], poly[f, 1], tol)
        low, high = max(low, 0.0), min(high, 1.0)
        if low > high:
            continue
        i = m  # insertion sort by the start of the interval: a handful of edges
        while i > 0 and lows[i - 1] > low:
            lows[i], highs[i] = lows[i - 1], highs[i - 1]
            i -= 1
        lows[i], highs[i] = low, high
        m += 1
    # The gaps between the sorted intervals, and after the last one: [0, 1] minus the band.
    covered = 0.0
    for i in range(m):
        if lows[i] > covered:
            t = 0.5 * (covered + lows[i])
            if crossing_inside(cx + t * dx, cy + t * dy, poly, count):
                return True
        covered = max(covered, highs[i])
    if covered < 1.0:
        t = 0.5 * (covered + 1.0)
        if crossing_inside(cx + t * dx, cy + t * dy, poly, count):
            return True
    return False
