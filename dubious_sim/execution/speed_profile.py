"""Speed profile along the waypoint polyline and the waypoint states it implies (numpy only).

Two ways to give the waypoints their times: the speed profile (as fast as the limits allow,
docs/method.md section 11), or a schedule (waypoint j at t_j = j dt, section 10); either way the
waypoint velocities and accelerations come from the C2 cubic spline through the timed waypoints.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

STOP_SPEED = 0.02  # a vertex speed cap below this [m/s] becomes a full stop
SPEED_MARGIN = 0.95  # planned speeds use this share of each axis' velocity limit
LATERAL_SHARE = 0.5  # share of the acceleration limit allowed for turning, v^2 * curvature
_TANGENTIAL_SHARE = 0.5  # share of the acceleration limit planned for speeding up and slowing


class Polyline:
    """The de-duplicated waypoint polyline (M vertices, S = M - 1 chords) and its speed profile.

    Args:
        points: vertices, shape (M, 2), [m], M >= 2, no two consecutive ones equal.
        amax: per-axis acceleration limit, shape (2,), [m/s^2].
    """

    def __init__(self, points: np.ndarray, amax: np.ndarray) -> None:
        chords = np.diff(points, axis=0)
        self.lengths = np.linalg.norm(chords, axis=1)  # (S,) [m]
        self.directions = chords / self.lengths[:, None]  # (S, 2) unit chords
        u = self.directions
        cos = np.einsum("ij,ij->i", u[:-1], u[1:])
        sin = np.abs(u[:-1, 0] * u[1:, 1] - u[:-1, 1] * u[1:, 0])
        self.turns = np.r_[0.0, np.arctan2(sin, cos), 0.0]  # (M,) turn angle [rad]
        self.tangential = _TANGENTIAL_SHARE * self.along(amax)  # (S,) [m/s^2]

    def along(self, per_axis: np.ndarray) -> np.ndarray:
        """The largest magnitude along each chord that keeps every axis within its limit.

        Args:
            per_axis: per-axis limit, shape (2,), in any unit (velocity, acceleration, ...).

        Returns:
            Shape (S,), in the unit of `per_axis`.
        """
        with np.errstate(divide="ignore"):
            return np.min(per_axis / np.abs(self.directions), axis=1)

    def turn_caps(self, lateral: float) -> np.ndarray:
        """Vertex speed caps sqrt(a_lat / curvature), curvature ~ turn / arc length.

        Args:
            lateral: acceleration allowed for turning, a_lat, [m/s^2].

        Returns:
            Shape (M,), [m/s]; 0 at both ends and at cusps (turns of 90 degrees or more).
        """
        arc = np.r_[1.0, (self.lengths[:-1] + self.lengths[1:]) / 2, 1.0]
        with np.errstate(divide="ignore"):
            caps = np.sqrt(lateral * arc / self.turns)
        caps[self.turns >= math.pi / 2] = 0.0
        caps[[0, -1]] = 0.0
        return caps

    def vertex_speeds(self, caps: np.ndarray, cruise: np.ndarray) -> np.ndarray:
        """Forward-backward pass: the fastest vertex speeds within caps and ramp limits.

        Args:
            caps: vertex speed caps, shape (M,), [m/s].
            cruise: cruise speed along each chord, shape (S,), [m/s].

        Returns:
            Shape (M,), [m/s]; speeds below `STOP_SPEED` become 0 (a stop).
        """
        speeds = caps.copy()
        speeds[1:-1] = np.minimum(speeds[1:-1], np.minimum(cruise[:-1], cruise[1:]))
        reach = 2 * self.tangential * self.lengths
        for i in range(len(reach)):
            speeds[i + 1] = min(speeds[i + 1], math.sqrt(speeds[i] ** 2 + reach[i]))
        for i in reversed(range(len(reach))):
            speeds[i] = min(speeds[i], math.sqrt(speeds[i + 1] ** 2 + reach[i]))
        speeds[speeds < STOP_SPEED] = 0.0
        return speeds

    def segment_durations(self, speeds: np.ndarray, cruise: np.ndarray) -> np.ndarray:
        """Duration of each segment for a trapezoidal speed between its vertex speeds.

        Args:
            speeds: vertex speeds, shape (M,), [m/s].
            cruise: cruise speed along each chord, shape (S,), [m/s].

        Returns:
            Shape (S,), [s].
        """
        w0, w1, a, length = speeds[:-1], speeds[1:], self.tangential, self.lengths
        peak = np.minimum(cruise, np.sqrt(a * length + (w0**2 + w1**2) / 2))
        ramps = (2 * peak**2 - w0**2 - w1**2) / (2 * a)
        return (2 * peak - w0 - w1) / a + np.maximum(length - ramps, 0.0) / peak


def waypoint_states(points: np.ndarray, durations: np.ndarray, speeds: np.ndarray,
                    directions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stops, velocities and accelerations at the waypoints.

    Stops are the waypoints of zero planned speed, and any squeezed between two stops. Between
    two stops, the derivatives of the C2 cubic spline through the timed waypoints, at rest at
    both stops: a state that is consistent with the timing, segment by segment (each spline
    piece is a constant-jerk motion of exactly the planned duration), so that ruckig need not
    stretch. A waypoint next to a stop keeps only the component along the chord to that stop,
    so that the segment to or from rest is a straight line.

    Args:
        points: vertices, shape (M, 2), [m].
        durations: planned segment durations, shape (S,), [s].
        speeds: planned vertex speeds, shape (M,), [m/s].
        directions: unit chords, shape (S, 2).

    Returns:
        Stops (M,) (bool), velocities (M, 2) [m/s] and accelerations (M, 2) [m/s^2].
    """
    stops = speeds == 0.0
    stops[1:-1] |= stops[:-2] & stops[2:]
    velocity, acceleration = np.zeros_like(points), np.zeros_like(points)
    for a, b in itertools.pairwise(np.flatnonzero(stops)):
        if b - a > 1:
            velocity[a:b + 1], acceleration[a:b + 1] = _spline(points[a:b + 1], durations[a:b])
    acceleration[stops] = 0.0
    for j in np.flatnonzero(~stops):
        u = directions[j - 1] if stops[j - 1] else directions[j] if stops[j + 1] else None
        if u is not None:
            velocity[j] = max(float(velocity[j] @ u), 0.0) * u
            acceleration[j] = float(acceleration[j] @ u) * u
    return stops, velocity, acceleration


def scheduled_states(points: np.ndarray, durations: np.ndarray, stops: np.ndarray,
                     directions: np.ndarray, start_velocity: np.ndarray | None = None,
                     start_acceleration: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Velocities and accelerations at waypoints whose segment durations are given (a schedule,
    docs/method.md section 10), as `waypoint_states` makes them for the speed profile's.

    Between two stops (and from the first waypoint, moving at `start_velocity`, to the first
    stop) the derivatives of the C2 cubic spline through the timed waypoints; a waypoint next
    to a stop keeps only the component along the chord to that stop.

    Args:
        points: vertices, shape (M, 2), [m].
        durations: segment durations, shape (S,), [s].
        stops: where the robot is to be at rest, bool, shape (M,); the last waypoint always is,
            the first one unless `start_velocity` is given.
        directions: unit chords, shape (S, 2).
        start_velocity: the velocity at the first waypoint (M >= 2), shape (2,), [m/s]; None:
            at rest there.
        start_acceleration: with `start_velocity`, the acceleration there, shape (2,),
            [m/s^2]: the motion to the first stop then starts in exactly that state
            (`_spline_from_state`), so that its waypoint states are consistent with the
            robot's and ruckig can keep the schedule.

    Returns:
        Stops (M,) (bool, with the squeezed ones added), velocities (M, 2) [m/s] and
        accelerations (M, 2) [m/s^2]; the first waypoint's acceleration is the spline's (the
        caller's actual state replaces it).
    """
    stops = np.array(stops, dtype=bool)
    moving = start_velocity is not None
    stops[-1] = True
    stops[0] = not moving
    stops[1:-1] |= stops[:-2] & stops[2:]  # squeezed between two stops: a stop too
    velocity, acceleration = np.zeros_like(points), np.zeros_like(points)
    v0 = np.zeros(2) if start_velocity is None else np.asarray(start_velocity, dtype=float)
    # Spline pieces run from stop to stop; a moving start begins the first one.
    anchors = np.flatnonzero(stops) if not moving else np.r_[0, np.flatnonzero(stops)]
    for a, b in itertools.pairwise(anchors):
        if moving and a == 0 and start_acceleration is not None:
            velocity[:b + 1], acceleration[:b + 1] = _spline_from_state(
                points[:b + 1], durations[:b], v0, np.asarray(start_acceleration, dtype=float))
        elif b - a > 1 or (moving and a == 0):
            velocity[a:b + 1], acceleration[a:b + 1] = _spline(
                points[a:b + 1], durations[a:b], v0 if moving and a == 0 else None)
    acceleration[stops] = 0.0
    velocity[stops] = 0.0
    for j in np.flatnonzero(~stops):
        if j == 0:
            continue  # the start keeps the caller's state
        u = directions[j - 1] if stops[j - 1] else directions[j] if stops[j + 1] else None
        if u is not None:
            velocity[j] = max(float(velocity[j] @ u), 0.0) * u
            acceleration[j] = float(acceleration[j] @ u) * u
    if moving:
        velocity[0] = v0
    return stops, velocity, acceleration


def _spline_from_state(points: np.ndarray, h: np.ndarray, v0: np.ndarray, a0: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """The C2 spline through the points that starts in the state (p0, v0, a0) and ends at rest:
    a quartic first piece p0 + v0 t + a0 t^2 / 2 + c3 t^3 + c4 t^4 (a cubic could not also
    match a0 and end at rest), then cubic pieces, velocity and acceleration continuous at every
    waypoint.

    Unknowns: c3, c4 and the accelerations M_1..M_n at waypoints 1..n; equations: the first
    piece reaches p1; its end acceleration is M_1; velocity is continuous at waypoints 1..n-1;
    the last velocity is 0 (for n = 1 the quartic alone reaches p1 at rest). Solved densely:
    a replan's remainder has at most N waypoints.

    Args:
        points: shape (n + 1, 2), [m], n >= 1.
        h: intervals between them, shape (n,), [s].
        v0, a0: the state at points[0], shape (2,), [m/s] and [m/s^2].

    Returns:
        Velocities (n + 1, 2) [m/s] and accelerations (n + 1, 2) [m/s^2] at the points.
    """
    n = len(h)
    h0 = h[0]
    slope = np.diff(points, axis=0) / h[:, None]  # s_i, (n, 2)
    size = n + 2  # c3, c4, M_1..M_n
    A = np.zeros((size, size))
    b = np.zeros((size, 2))
    A[0, 0], A[0, 1] = h0**3, h0**4  # the quartic reaches p1
    b[0] = points[1] - points[0] - v0 * h0 - a0 * h0 * h0 / 2
    A[1, 0], A[1, 1], A[1, 2] = -6 * h0, -12 * h0 * h0, 1.0  # its end acceleration is M_1
    b[1] = a0
    if n == 1:
        A[2, 0], A[2, 1] = 3 * h0 * h0, 4 * h0**3  # ...and it ends at rest
        b[2] = -v0 - a0 * h0
    else:
        # Velocity continuous at waypoint 1: the quartic's end = the next cubic's start.
        A[2, 0], A[2, 1] = 3 * h0 * h0, 4 * h0**3
        A[2, 2], A[2, 3] = h[1] / 3, h[1] / 6
        b[2] = slope[1] - v0 - a0 * h0
        for i in range(2, n):  # velocity continuous at waypoint i (the classic spline rows)
            A[i + 1, i], A[i + 1, i + 1], A[i + 1, i + 2] = (h[i - 1] / 6, (h[i - 1] + h[i]) / 3,
                                                             h[i] / 6)
            b[i + 1] = slope[i] - slope[i - 1]
        A[n + 1, n], A[n + 1, n + 1] = h[n - 1] / 6, h[n - 1] / 3  # at rest at the end
        b[n + 1] = -slope[n - 1]
    x = np.linalg.solve(A, b)
    c3, c4, moments = x[0], x[1], x[2:]
    velocity = np.zeros_like(points)
    acceleration = np.empty_like(points)
    velocity[0], acceleration[0] = v0, a0
    acceleration[1:] = moments
    velocity[1] = v0 + a0 * h0 + 3 * c3 * h0 * h0 + 4 * c4 * h0**3
    for i in range(1, n):  # each cubic piece's start velocity
        velocity[i] = slope[i] - h[i] * (2 * moments[i - 1] + moments[i]) / 6
    velocity[n] = 0.0
    return velocity, acceleration


def _spline(points: np.ndarray, h: np.ndarray, start_velocity: np.ndarray | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """The C2 cubic spline through the points, clamped: at rest at the end, and at rest or
    moving at `start_velocity` at the start.

    Args:
        points: shape (n + 1, 2), [m].
        h: intervals between them, shape (n,), [s].
        start_velocity: the spline's velocity at the first point, shape (2,), [m/s]; None: 0.

    Returns:
        Velocities (n + 1, 2) [m/s] and accelerations (n + 1, 2) [m/s^2]; tridiagonal solve.
    """
    n = len(h)
    v0 = np.zeros((1, 2)) if start_velocity is None else np.reshape(start_velocity, (1, 2))
    slope = np.diff(points, axis=0) / h[:, None]
    lower, upper = np.r_[0.0, h], np.r_[h, 0.0]
    diagonal = 2 * (lower + upper)
    rhs = 6 * (np.r_[slope, np.zeros((1, 2))] - np.r_[v0, slope])
    for i in range(1, n + 1):  # Thomas algorithm: forward sweep, then back substitution
        ratio = lower[i] / diagonal[i - 1]
        diagonal[i] -= ratio * upper[i - 1]
        rhs[i] -= ratio * rhs[i - 1]
    acceleration = np.empty_like(points)
    acceleration[n] = rhs[n] / diagonal[n]
    for i in reversed(range(n)):
        acceleration[i] = (rhs[i] - upper[i] * acceleration[i + 1]) / diagonal[i]
    velocity = np.zeros_like(points)
    velocity[:-1] = slope - h[:, None] * (2 * acceleration[:-1] + acceleration[1:]) / 6
    velocity[0] = v0[0]
    return velocity, acceleration


def within_limits(velocity: np.ndarray, acceleration: np.ndarray, vmax: np.ndarray,
                  amax: np.ndarray, jmax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scale each waypoint's velocity and acceleration, keeping directions, until ruckig takes them.

    Per axis |v| <= 0.95 vmax, |a| <= 0.9 amax and |v| + a^2 / (2 jmax) <= 0.99 vmax (ruckig
    rejects a target from which the velocity limit will inevitably be exceeded).

    Args:
        velocity: shape (M, 2), [m/s].
        acceleration: shape (M, 2), [m/s^2].
        vmax: per-axis velocity limit, shape (2,), [m/s].
        amax: per-axis acceleration limit, shape (2,), [m/s^2].
        jmax: per-axis jerk limit, shape (2,), [m/s^3].

    Returns:
        The scaled velocity (M, 2) [m/s] and acceleration (M, 2) [m/s^2].
    """
    v = velocity * _shrink(velocity, SPEED_MARGIN * vmax)
    room = np.sqrt(2 * jmax * np.maximum(0.99 * vmax - np.abs(v), 0.0))
    return v, acceleration * _shrink(acceleration, np.minimum(0.9 * amax, room))


def _shrink(vectors: np.ndarray, bound: np.ndarray) -> np.ndarray:
    """Per row the factor in [0, 1] that brings every |component| within bound.

    Args:
        vectors: shape (R, 2).
        bound: per-axis bound, shape (2,) or (R, 2), in the unit of `vectors`.

    Returns:
        Shape (R, 1).
    """
    magnitude = np.abs(vectors)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(magnitude > bound, bound / magnitude, 1.0).min(axis=1, keepdims=True)
