"""Speed profile along the waypoint polyline and the waypoint states it implies (numpy only)."""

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


def _spline(points: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The C2 cubic spline through the points, at rest at both ends (clamped).

    Args:
        points: shape (n + 1, 2), [m].
        h: intervals between them, shape (n,), [s].

    Returns:
        Velocities (n + 1, 2) [m/s] and accelerations (n + 1, 2) [m/s^2]; tridiagonal solve.
    """
    n = len(h)
    slope = np.diff(points, axis=0) / h[:, None]
    lower, upper = np.r_[0.0, h], np.r_[h, 0.0]
    diagonal = 2 * (lower + upper)
    rhs = 6 * (np.r_[slope, np.zeros((1, 2))] - np.r_[np.zeros((1, 2)), slope])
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
    velocity[0] = 0.0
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
