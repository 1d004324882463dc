"""Which sight lines the obstacles block: the compiled occlusion rule (docs/method.md section 2).

A sight line c -> p is blocked when some point of it lies inside a view-blocking obstacle
deeper than the obstacle's band `tol` (about 1e-9 of its size): a line that touches an
obstacle, grazes a corner or runs along an edge is not blocked. The rule has two exact
algorithms: half-plane clipping for convex obstacles (boxes among them) and capsules and gaps
for any simple polygon; they agree on convex obstacles (tested).

The sensor kernel (`view_rules.sensor_masks`) asks this for every point in a cone. To keep that
cheap, the obstacles are sorted once per sensor pose into angular bins around c (`sight_bins`)
and the half-planes are moved to c (`pose_gaps`): a point is tested only against the
obstacles that lie in its direction and no nearer than it.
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


# ----------------------------------------------------------------------------------------------
# Angular bins: which obstacles a sight line in a given direction can meet.


@numba.njit(cache=True)
def pseudo_angle(dx, dy):  # pragma: no cover - compiled
    """A cheap monotone stand-in for the direction's angle, in [0, 4) (a quarter turn per unit;
    opposite directions differ by exactly 2). 0 for the zero vector."""
    if dx == 0.0 and dy == 0.0:
        return 0.0
    if dy >= 0.0:
        return dy / (dx + dy) if dx >= 0.0 else 1.0 - dx / (dy - dx)
    return 2.0 - dy / (-dx - dy) if dx < 0.0 else 3.0 + dx / (dx - dy)


@numba.njit(cache=True)
def angular_bin(angle, n_bins):  # pragma: no cover - compiled
    """The bin, 0 to n_bins - 1, of a pseudo-angle."""
    k = int(angle * (n_bins / 4.0))
    return k if k < n_bins else n_bins - 1


@numba.njit(cache=True)
def sight_bins(cx, cy, polygons, counts, n_bins, near2, starts, items, bin_near2, lo, span,
               angles, cursor):  # pragma: no cover - compiled
    """Sort the obstacles into angular bins around the sensor at c.

    Bin k lists the obstacles a sight line whose direction falls in bin k can meet (an
    obstacle's angular extent seen from c, widened by one bin against rounding; every bin when
    c is inside or on it), and the nearest of their distances from c, squared.

    Args:
        cx, cy: the sensor, [m].
        polygons, counts: the view-blocking obstacles (Q, V_max, 2), (Q,).
        n_bins: M; 1 lists every obstacle in one bin.
        near2: out, distance from c to each obstacle, squared, (Q,), [m^2].
        starts: out, (M + 1,): bin k lists items[starts[k]:starts[k + 1]].
        items: out, obstacle indices, (M * Q,).
        bin_near2: out, the smallest near2 of each bin's obstacles (inf if none), (M,).
        lo, span: out, each obstacle's bins: span bins from lo onwards (wrapping), (Q,) int.
        angles, cursor: scratch, (V_max,) float and (M,) int.
    """
    n_obstacles = polygons.shape[0]
    for q in range(n_obstacles):
        count = counts[q]
        nearest = np.inf
        for e in range(count):  # distance from c to each edge
            f = e + 1 if e + 1 < count else 0
            ax, ay = polygons[q, e, 0], polygons[q, e, 1]
            ex, ey = polygons[q, f, 0] - ax, polygons[q, f, 1] - ay
            rx, ry = cx - ax, cy - ay
            length2 = ex * ex + ey * ey
            s = min(max((rx * ex + ry * ey) / length2, 0.0), 1.0) if length2 > 0.0 else 0.0
            gx, gy = rx - s * ex, ry - s * ey
            nearest = min(nearest, gx * gx + gy * gy)
            angles[e] = pseudo_angle(-rx, -ry)
        inside = crossing_inside(cx, cy, polygons[q], count)
        near2[q] = 0.0 if inside else nearest
        lo[q], span[q] = 0, n_bins
        if inside or nearest == 0.0 or n_bins == 1:
            continue
        # The obstacle's directions: the vertices' arc, the complement of the widest gap
        # between their sorted angles. A gap wider than a half turn (2) means c sees the whole
        # obstacle within less than a half turn; otherwise keep every bin.
        for i in range(1, count):  # insertion sort: a handful of vertices, no allocation
            a, m = angles[i], i
            while m > 0 and angles[m - 1] > a:
                angles[m] = angles[m - 1]
                m -= 1
            angles[m] = a
        widest, after = angles[0] + 4.0 - angles[count - 1], 0
        for i in range(1, count):
            if angles[i] - angles[i - 1] > widest:
                widest, after = angles[i] - angles[i - 1], i
        if widest <= 2.0:
            continue
        first = angular_bin(angles[after], n_bins)
        last = angular_bin(angles[after - 1 if after > 0 else count - 1], n_bins)
        lo[q] = (first - 1) % n_bins
        span[q] = min((last - first) % n_bins + 3, n_bins)
    # Compressed rows: count per bin (in starts[1:]), prefix sums, then fill with a cursor per
    # bin (no allocation: this runs once per sensor pose).
    for k in range(n_bins + 1):
        starts[k] = 0
    for q in range(n_obstacles):
        for i in range(span[q]):
            starts[(lo[q] + i) % n_bins + 1] += 1
    for k in range(n_bins):
        starts[k + 1] += starts[k]
        cursor[k] = starts[k]
        bin_near2[k] = np.inf
    for q in range(n_obstacles):
        for i in range(span[q]):
            k = (lo[q] + i) % n_bins
            items[cursor[k]] = q
            cursor[k] += 1
            bin_near2[k] = min(bin_near2[k], near2[q])


@numba.njit(cache=True)
def _direction(angle):  # pragma: no cover - compiled
    """A vector (not unit) whose pseudo-angle is `angle`, in [0, 4]."""
    quarter = int(angle) % 4
    a = angle - int(angle)
    if quarter == 0:
        return 1.0 - a, a
    if quarter == 1:
        return -a, 1.0 - a
    if quarter == 2:
        return a - 1.0, -a
    return a, a - 1.0


@numba.njit(cache=True)
def deep_shadows(cx, cy, polygons, counts, convex, normals, gaps, n_bins, lo, span, bin_far2,
                 passes):  # pragma: no cover - compiled
    """For each bin, a distance beyond which every sight line in it is blocked, squared.

    A convex obstacle blocks every ray of a wedge whose two edge rays it blocks (the rays
    through its deep interior form a convex cone). Bin k gets the obstacle's farthest vertex
    distance when the edge rays of bins k - 1, k and k + 1 all pass through it (the neighbours
    absorb a point put in the next bin by rounding): a point in bin k beyond that distance is
    blocked, with no further test. The edge rays are tested by `convex_blocks` itself.

    Args:
        cx, cy: the sensor, [m].
        polygons, counts, convex, normals: the obstacles; gaps: `pose_gaps` for c.
        n_bins, lo, span: the bins (`sight_bins`).
        bin_far2: out, (M,), [m^2]; inf where no obstacle blocks the whole bin.
        passes: scratch, (M,) bool.
    """
    for k in range(n_bins):
        bin_far2[k] = np.inf
    for q in range(polygons.shape[0]):
        if not convex[q] or span[q] >= n_bins:
            continue
        far2 = 0.0
        for e in range(counts[q]):
            vx, vy = polygons[q, e, 0] - cx, polygons[q, e, 1] - cy
            far2 = max(far2, vx * vx + vy * vy)
        reach = 2.0 * np.sqrt(far2)
        for i in range(span[q] - 1):  # the edge ray between bins lo + i and lo + i + 1
            ux, uy = _direction(4.0 * ((lo[q] + 1 + i) % n_bins) / n_bins)
            scale = reach / np.sqrt(ux * ux + uy * uy)
            passes[i] = convex_blocks(ux * scale, uy * scale, normals, gaps, q, counts[q])
        far2 *= 1.0 + 1e-9  # a point's |p - c|^2 is rounded too
        for m in range(2, span[q] - 2):
            if passes[m - 2] and passes[m - 1] and passes[m] and passes[m + 1]:
                k = (lo[q] + m) % n_bins
                bin_far2[k] = min(bin_far2[k], far2)
