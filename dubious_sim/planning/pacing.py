"""Where the robot will be at N uniform times along a curve: waypoints as they will be
executed (docs/method.md sections 8, 11).

The timing stage does not pass a path's waypoints at uniform times: it slows down for turns
and ramps up from rest. An observer watching the robot sees the trajectory at uniform times,
so a planner that scores waypoints must place them where the robot will be at t_j = j T / (N-1)
(otherwise it could gain by bunching waypoints where an observer looks). This module times
a batch of dense curves with the timing stage's own speed profile (cruise near each axis'
velocity limit, slow for turns, trapezoidal ramps, at rest at both ends; see
`execution/speed_profile.py`, which the tests check it against) and samples them at uniform
times. Compiled with numba, no ruckig: the planner calls it on every candidate.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from dubious_sim.world.scenario import RobotLimits

# The speed profile's constants, as execution/speed_profile.py has them (the planning stage may
# not import execution; tests/test_pacing.py checks that they agree).
STOP_SPEED = 0.02
"""A vertex speed cap below this [m/s] becomes a full stop."""
SPEED_MARGIN = 0.95
"""Planned speeds use this share of each axis' velocity limit."""
LATERAL_SHARE = 0.5
"""Share of the acceleration limit allowed for turning, v^2 * curvature."""
TANGENTIAL_SHARE = 0.5
"""Share of the acceleration limit planned for speeding up and slowing down."""

TIMING_MAX_DEVIATION = 0.009
"""The timing stage's default bound on a segment's distance from its chord, [m]."""

_SAME_POINT = 1e-9  # consecutive curve points closer than this [m] are one point


def uniform_time_waypoints(curves: np.ndarray, limits: RobotLimits, n_waypoints: int, *,
                           laws: tuple[tuple[float, float], ...] = ((LATERAL_SHARE, 0.0),)
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The positions at N uniform times of each curve, timed by the speed profile.

    Args:
        curves: dense polylines, shape (K, M, 2), [m], M >= 2; their first and last points
            are the waypoints' (at rest there).
        limits: the robot's per-axis velocity and acceleration limits.
        n_waypoints: N >= 2.
        laws: L time laws, each (lateral share, shift): the share of the acceleration limit
            allowed for turning (the timing stage's is `LATERAL_SHARE`; less slows every turn,
            as the stops it adds do), and a shift of the samples to t_j = (j + shift) T / (N-1),
            clipped to [0, T] (the same motion watched a fraction of a step early or late).
            The first law gives the durations and deviations returned.

    Returns:
        Samples (L, K, N, 2) [m]: where the robot is at each law's uniform times, the curve's
        ends bit for bit; the first law's duration T (K,) [s]; and the largest distance of the
        curve from each chord between consecutive samples of the first law (K, N - 1) [m]
        (the timing stage stops at a corner where its timed path strays from a chord:
        `executed_samples` takes that into account).
    """
    curves = np.ascontiguousarray(curves, dtype=float)
    vmax = np.asarray(limits.max_velocity, dtype=float)
    amax = np.asarray(limits.max_acceleration, dtype=float)
    return _uniform_time(curves, vmax, amax, n_waypoints,
                         np.array(laws, dtype=float).reshape(-1, 2))


def arc_length_waypoints(curves: np.ndarray, n_waypoints: int) -> np.ndarray:
    """N points evenly spaced by arc length along each curve: the curve at constant speed.

    Args:
        curves: shape (K, M, 2), [m].
        n_waypoints: N >= 2.

    Returns:
        Shape (K, N, 2), [m]; the ends are the curve's, bit for bit.
    """
    return _arc_length(np.ascontiguousarray(curves, dtype=float), n_waypoints)


def executed_samples(waypoints: np.ndarray, deviation: np.ndarray, limits: RobotLimits, *,
                     max_deviation: float = TIMING_MAX_DEVIATION) -> np.ndarray:
    """Where the timing stage will have the robot at N uniform times, for waypoints placed by
    `uniform_time_waypoints`: the same speed profile on the waypoint polyline, with the stops
    the timing adds at the sharper corner of every curved chord that strays more than
    `max_deviation` (judged by the curve's own distance from the chord). Where no chord strays
    this is within millimetres of the waypoints (the polyline's profile is the curve's).

    Args:
        waypoints: shape (K, N, 2), [m].
        deviation: the curve's distance from each chord, shape (K, N - 1), [m].
        limits: per-axis velocity and acceleration limits.
        max_deviation: the timing stage's bound on a chord's deviation, [m].

    Returns:
        Shape (K, N, 2), [m]; the ends are the waypoints', bit for bit.
    """
    waypoints = np.ascontiguousarray(waypoints, dtype=float)
    vmax = np.asarray(limits.max_velocity, dtype=float)
    amax = np.asarray(limits.max_acceleration, dtype=float)
    return _retimed(waypoints, np.ascontiguousarray(deviation, dtype=float), vmax, amax,
                    max_deviation)


def profile_durations(points: np.ndarray, limits: RobotLimits) -> np.ndarray:
    """The speed profile's duration of each chord of one polyline (for tests and callers
    that want the timing without the samples).

    Args:
        points: shape (M, 2), [m], no two consecutive points equal.
        limits: per-axis velocity and acceleration limits.

    Returns:
        Shape (M - 1,), [s].
    """
    points = np.ascontiguousarray(points, dtype=float)
    vmax = np.asarray(limits.max_velocity, dtype=float)
    amax = np.asarray(limits.max_acceleration, dtype=float)
    lengths, directions = _chords(points)
    stops = np.zeros(len(points), dtype=np.bool_)
    _, _, _, durations = _profile(lengths, directions, _turns(directions), vmax, amax, stops,
                                  LATERAL_SHARE)
    return durations


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _chords(points):  # pragma: no cover - compiled
    """Chord lengths (S,) and unit directions (S, 2)."""
    n = points.shape[0] - 1
    lengths = np.empty(n)
    directions = np.empty((n, 2))
    for i in range(n):
        dx, dy = points[i + 1, 0] - points[i, 0], points[i + 1, 1] - points[i, 1]
        length = math.sqrt(dx * dx + dy * dy)
        lengths[i] = length
        directions[i, 0], directions[i, 1] = dx / length, dy / length
    return lengths, directions


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _along(per_axis, directions, i):  # pragma: no cover - compiled
    """The largest magnitude along chord i that keeps both axes within `per_axis`."""
    return min(per_axis[0] / abs(directions[i, 0]), per_axis[1] / abs(directions[i, 1]))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _turns(directions):  # pragma: no cover - compiled
    """Turn angle at every vertex (M,), [rad]; 0 at both ends."""
    out = np.zeros(directions.shape[0] + 1)
    for v in range(1, directions.shape[0]):
        out[v] = _turn(directions, v)
    return out


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _profile(lengths, directions, turns, vmax, amax, stops, lateral_share
             ):  # pragma: no cover - compiled
    """The speed profile of speed_profile.Polyline: vertex speeds (M,), cruise (S,),
    tangential acceleration (S,) and segment durations (S,); `stops` (M,) forces a stop."""
    n_seg = lengths.shape[0]
    m = n_seg + 1
    cruise = np.empty(n_seg)
    tangential = np.empty(n_seg)
    for i in range(n_seg):
        cruise[i] = SPEED_MARGIN * _along(vmax, directions, i)
        tangential[i] = TANGENTIAL_SHARE * _along(amax, directions, i)
    lateral = lateral_share * min(amax[0], amax[1])
    speeds = np.zeros(m)
    for v in range(1, m - 1):
        if turns[v] >= math.pi / 2 or stops[v]:
            cap = 0.0  # a cusp (or a stop the timing will add): stop
        else:
            cap = math.sqrt(lateral * ((lengths[v - 1] + lengths[v]) / 2) / turns[v])
        speeds[v] = min(cap, min(cruise[v - 1], cruise[v]))
    for i in range(n_seg):  # forward, then backward: within the ramps
        speeds[i + 1] = min(speeds[i + 1], math.sqrt(speeds[i] ** 2
                                                     + 2 * tangential[i] * lengths[i]))
    for i in range(n_seg - 1, -1, -1):
        speeds[i] = min(speeds[i], math.sqrt(speeds[i + 1] ** 2
                                             + 2 * tangential[i] * lengths[i]))
    for v in range(m):
        if speeds[v] < STOP_SPEED:
            speeds[v] = 0.0
    durations = np.empty(n_seg)
    for i in range(n_seg):
        w0, w1, a, length = speeds[i], speeds[i + 1], tangential[i], lengths[i]
        peak = min(cruise[i], math.sqrt(a * length + (w0 * w0 + w1 * w1) / 2))
        ramps = (2 * peak * peak - w0 * w0 - w1 * w1) / (2 * a)
        durations[i] = (2 * peak - w0 - w1) / a + max(length - ramps, 0.0) / peak
    return speeds, cruise, tangential, durations


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _distance_at(t, w0, w1, peak, a, length):  # pragma: no cover - compiled
    """Distance along a trapezoidal segment (w0 -> peak -> w1 at acceleration a) at time t."""
    t_up = (peak - w0) / a
    if t <= t_up:
        return min(w0 * t + a * t * t / 2, length)
    d_up = (peak * peak - w0 * w0) / (2 * a)
    d_down = (peak * peak - w1 * w1) / (2 * a)
    t_cruise = max(length - d_up - d_down, 0.0) / peak
    if t <= t_up + t_cruise:
        return min(d_up + peak * (t - t_up), length)
    tau = t - t_up - t_cruise
    return min(length - d_down + peak * tau - a * tau * tau / 2, length)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _chord_distance(px, py, ax, ay, bx, by):  # pragma: no cover - compiled
    """Distance of (px, py) to the segment from (ax, ay) to (bx, by)."""
    ex, ey = bx - ax, by - ay
    rx, ry = px - ax, py - ay
    length2 = ex * ex + ey * ey
    s = min(max((rx * ex + ry * ey) / length2, 0.0), 1.0) if length2 > 0.0 else 0.0
    dx, dy = rx - s * ex, ry - s * ey
    return math.sqrt(dx * dx + dy * dy)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _deduplicated(curve, points, index):  # pragma: no cover - compiled
    """Copy `curve` (M, 2) into `points` without repeated points (a zero-length chord has no
    direction); index[i] is the kept point curve[i] merged into. Returns the count kept."""
    count = 1
    points[0] = curve[0]
    index[0] = 0
    for i in range(1, curve.shape[0]):
        dx, dy = curve[i, 0] - points[count - 1, 0], curve[i, 1] - points[count - 1, 1]
        if math.sqrt(dx * dx + dy * dy) > _SAME_POINT:
            points[count] = curve[i]
            count += 1
        index[i] = count - 1
    return count


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _sample(points, lengths, directions, speeds, cruise, tangential, durations, out,
            segments, shift):  # pragma: no cover - compiled
    """Positions at len(out) uniform times t_j = (j + shift) T / (N - 1), clipped to [0, T],
    along the profiled polyline into `out` (N, 2); segments[j] is the chord sample j lies
    on."""
    n_out, count = out.shape[0], points.shape[0]
    total = 0.0
    for i in range(count - 1):
        total += durations[i]
    segment, start = 0, 0.0
    for j in range(n_out):
        t = min(max(total * (j + shift) / (n_out - 1), 0.0), total)
        while segment < count - 2 and start + durations[segment] < t:
            start += durations[segment]
            segment += 1
        w0, w1 = speeds[segment], speeds[segment + 1]
        a, length = tangential[segment], lengths[segment]
        peak = min(cruise[segment], math.sqrt(a * length + (w0 * w0 + w1 * w1) / 2))
        s = _distance_at(min(t - start, durations[segment]), w0, w1, peak, a, length)
        out[j, 0] = points[segment, 0] + s * directions[segment, 0]
        out[j, 1] = points[segment, 1] + s * directions[segment, 1]
        segments[j] = segment
    return total


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _uniform_time(curves, vmax, amax, n_waypoints, laws):  # pragma: no cover - compiled
    n_curves, n_points = curves.shape[0], curves.shape[1]
    n_laws = laws.shape[0]
    out = np.empty((n_laws, n_curves, n_waypoints, 2))
    durations_out = np.zeros(n_curves)
    deviation = np.zeros((n_curves, n_waypoints - 1))
    points = np.empty((n_points, 2))
    index = np.empty(n_points, dtype=np.int64)
    segments = np.empty(n_waypoints, dtype=np.int64)
    first_segments = np.empty(n_waypoints, dtype=np.int64)
    no_stops = np.zeros(n_points, dtype=np.bool_)
    for k in range(n_curves):
        count = _deduplicated(curves[k], points, index)
        if count == 1:
            for i in range(n_laws):
                for j in range(n_waypoints):
                    out[i, k, j] = curves[k, 0]
            continue
        kept = points[:count]
        lengths, directions = _chords(kept)
        turns = _turns(directions)
        share = -1.0
        for i in range(n_laws):
            if laws[i, 0] != share:  # one profile per lateral share, laws in any order
                share = laws[i, 0]
                speeds, cruise, tangential, durations = _profile(
                    lengths, directions, turns, vmax, amax, no_stops[:count], share)
            total = _sample(kept, lengths, directions, speeds, cruise, tangential, durations,
                            out[i, k], segments, laws[i, 1])
            if i == 0:
                durations_out[k] = total
                first_segments[:] = segments
            # The ends exactly: the start and the goal, not a rounding away from them.
            out[i, k, 0] = curves[k, 0]
            out[i, k, n_waypoints - 1] = curves[k, n_points - 1]
        # How far the curve strays from each chord between consecutive samples of the first
        # law: the curve's vertices between them.
        for j in range(n_waypoints - 1):
            ax, ay = out[0, k, j, 0], out[0, k, j, 1]
            bx, by = out[0, k, j + 1, 0], out[0, k, j + 1, 1]
            worst = 0.0
            for v in range(first_segments[j] + 1, first_segments[j + 1] + 1):
                worst = max(worst, _chord_distance(kept[v, 0], kept[v, 1], ax, ay, bx, by))
            deviation[k, j] = worst
    return out, durations_out, deviation


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _retimed(waypoints, deviation, vmax, amax, max_deviation):  # pragma: no cover - compiled
    n_paths, n_waypoints = waypoints.shape[0], waypoints.shape[1]
    out = np.empty((n_paths, n_waypoints, 2))
    points = np.empty((n_waypoints, 2))
    index = np.empty(n_waypoints, dtype=np.int64)
    segments = np.empty(n_waypoints, dtype=np.int64)
    for k in range(n_paths):
        count = _deduplicated(waypoints[k], points, index)
        if count == 1:
            for j in range(n_waypoints):
                out[k, j] = waypoints[k, 0]
            continue
        kept = points[:count]
        lengths, directions = _chords(kept)
        turns = _turns(directions)
        stops = np.zeros(count, dtype=np.bool_)
        speeds, cruise, tangential, durations = _profile(lengths, directions, turns, vmax, amax,
                                                         stops, LATERAL_SHARE)
        strays = np.zeros(count - 1)
        for j in range(n_waypoints - 1):  # a merged chord strays as much as its parts
            if index[j + 1] > index[j]:
                strays[index[j]] = max(strays[index[j]], deviation[k, j])
        # The timing's rule: a curved chord (neither end at rest) whose timed path strays more
        # than max_deviation gets a stop at its sharper corner.
        added = False
        for i in range(count - 1):
            if strays[i] > max_deviation and speeds[i] > 0.0 and speeds[i + 1] > 0.0:
                stops[i if turns[i] >= turns[i + 1] else i + 1] = True
                added = True
        if added:
            speeds, cruise, tangential, durations = _profile(lengths, directions, turns, vmax,
                                                             amax, stops, LATERAL_SHARE)
            # A waypoint squeezed between two stops stops too (the timing's waypoint states).
            squeezed = False
            for v in range(1, count - 1):
                if speeds[v] > 0.0 and speeds[v - 1] == 0.0 and speeds[v + 1] == 0.0:
                    stops[v] = True
                    squeezed = True
            if squeezed:
                speeds, cruise, tangential, durations = _profile(
                    lengths, directions, turns, vmax, amax, stops, LATERAL_SHARE)
        _sample(kept, lengths, directions, speeds, cruise, tangential, durations, out[k],
                segments, 0.0)
        out[k, 0] = waypoints[k, 0]
        out[k, n_waypoints - 1] = waypoints[k, n_waypoints - 1]
    return out


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _turn(directions, v):  # pragma: no cover - compiled
    """Turn angle at vertex v between chords v - 1 and v, [rad]; 0 at the ends."""
    if v == 0 or v == directions.shape[0]:
        return 0.0
    u0x, u0y = directions[v - 1, 0], directions[v - 1, 1]
    u1x, u1y = directions[v, 0], directions[v, 1]
    return math.atan2(abs(u0x * u1y - u0y * u1x), u0x * u1x + u0y * u1y)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _arc_length(curves, n_waypoints):  # pragma: no cover - compiled
    n_curves, n_points = curves.shape[0], curves.shape[1]
    out = np.empty((n_curves, n_waypoints, 2))
    along = np.empty(n_points)
    for k in range(n_curves):
        along[0] = 0.0
        for i in range(1, n_points):
            dx, dy = curves[k, i, 0] - curves[k, i - 1, 0], curves[k, i, 1] - curves[k, i - 1, 1]
            along[i] = along[i - 1] + math.sqrt(dx * dx + dy * dy)
        i = 0
        for j in range(n_waypoints):
            target = along[n_points - 1] * j / (n_waypoints - 1)
            while i < n_points - 2 and along[i + 1] < target:
                i += 1
            span = along[i + 1] - along[i]
            s = (target - along[i]) / span if span > 0.0 else 0.0
            s = min(max(s, 0.0), 1.0)
            out[k, j, 0] = curves[k, i, 0] + s * (curves[k, i + 1, 0] - curves[k, i, 0])
            out[k, j, 1] = curves[k, i, 1] + s * (curves[k, i + 1, 1] - curves[k, i, 1])
        out[k, 0] = curves[k, 0]
        out[k, n_waypoints - 1] = curves[k, n_points - 1]
    return out
