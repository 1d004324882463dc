"""The differential-drive robot's reference and tracking law: a path made feasible for a robot
that moves only along its heading, timed within its limits (docs/method.md section 11).

The waypoints are timed by ruckig (`timing`) within per-axis limits derived from the forward
speed and acceleration limits; the path is cut at its stops (where the timed path is at rest),
each stretch between two stops is slowed as a whole until its turn rate stays within the limit,
and at the start, at every stop where the direction changes and at a goal heading the robot
turns in place (a quintic, minimum-jerk turn within the turn-rate and turn-acceleration limits).
The tracker follows this reference with Kanayama's law (`kanayama`).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from dubious_sim.execution import timing
from dubious_sim.execution.timing import TimedTrajectory
from dubious_sim.world.scenario import Scenario

HALF_TRACK = 0.1
"""Half the distance between the wheels of models/diff_drive.xml, [m]: a turn in place at
turn rate omega drives each wheel's contact at omega * HALF_TRACK."""
TURN_CHECK_DT = 0.001
"""Sampling period of the turn-rate check of each stretch, [s]."""
GAINS = (4.0, 25.0, 10.0, 4.0)
"""Kanayama's gains (K_x [1/s], K_y [1/m^2], K_theta [1/m]) and the in-place heading gain
K_h [1/s] (docs/method.md section 11); K_y = K_theta^2 / 4 damps the lateral error critically."""
_QUINTIC_RATE = 1.875  # peak rate of the quintic 10 s^3 - 15 s^4 + 6 s^5 over its mean rate
_QUINTIC_ACCELERATION = 10.0 / math.sqrt(3.0)  # its peak acceleration, 5.774 x angle / T^2
_AT_REST = 1e-9  # a speed below this at a waypoint is a stop, [m/s]
_MOVING = 1e-6  # below this speed the direction of motion is not read from the velocity, [m/s]


@dataclass(frozen=True)
class DriveReference:
    """The diff-drive robot's reference: stretches of the ruckig trajectory (each slowed by its
    own factor) alternating with turns in place.

    Piece k runs from `starts[k]` to `starts[k + 1]` (the last to `duration`). A stretch
    (`kinds[k]` 0) samples the ruckig trajectory at `origin[k] + (t - starts[k]) / slow[k]`; a
    turn (1) holds `origin`'s position there and turns from `heading_from[k]` by `turn[k]`.
    """

    base: TimedTrajectory
    """The ruckig trajectory through the waypoints, at its own pace."""
    starts: np.ndarray
    """Start of each piece, shape (P,), [s]."""
    ends: np.ndarray
    """End of each piece, shape (P,), [s]."""
    kinds: np.ndarray
    """0: a stretch of the base trajectory; 1: a turn in place, shape (P,)."""
    origin: np.ndarray
    """Base time at the piece's start, shape (P,), [s]."""
    slow: np.ndarray
    """Slow-down factor of a stretch (>= 1; 1 for a turn), shape (P,)."""
    heading_from: np.ndarray
    """Heading at the piece's start, unwrapped, shape (P,), [rad]."""
    turn: np.ndarray
    """Signed angle of a turn (0 for a stretch), shape (P,), [rad]."""
    table_time: np.ndarray
    """Times of the stretches' heading table, shape (H,), [s]."""
    table_heading: np.ndarray
    """Unwrapped direction of motion at those times, shape (H,), [rad]."""
    waypoint_times: np.ndarray
    """Time at which the reference passes each waypoint, shape (N,), [s]."""

    def __post_init__(self) -> None:
        for value in vars(self).values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    @property
    def waypoints(self) -> np.ndarray:
        """The waypoints, shape (N, 2), [m]."""
        return self.base.waypoints

    @property
    def duration(self) -> float:
        """Total duration, [s]."""
        return float(self.ends[-1]) if len(self.ends) else 0.0

    def _locate(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.clip(np.asarray(times, dtype=float).reshape(-1), 0.0, self.duration)
        k = np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, len(self.starts) - 1)
        local = np.minimum(t - self.starts[k], self.ends[k] - self.starts[k])
        return k, local, self.origin[k] + np.where(self.kinds[k] == 0, local / self.slow[k], 0.0)

    def sample(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position (T, 2) [m], velocity (T, 2) [m/s], acceleration (T, 2) [m/s^2] at `times`
        (T,) [s], clamped to [0, duration]; at rest during a turn."""
        k, _, base_time = self._locate(times)
        position, velocity, acceleration = self.base.sample(base_time)
        moving = (self.kinds[k] == 0)[:, None]
        slow = self.slow[k][:, None]
        return (position, np.where(moving, velocity / slow, 0.0),
                np.where(moving, acceleration / slow**2, 0.0))

    def sample_heading(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Heading (T,) [rad, unwrapped] and turn rate (T,) [rad/s] at `times` (T,) [s].

        On a stretch the heading is the direction of motion, the turn rate
        (v_x a_y - v_y a_x) / |v|^2; on a turn, the quintic.
        """
        k, local, base_time = self._locate(times)
        _, velocity, acceleration = self.base.sample(base_time)
        t = np.clip(np.asarray(times, dtype=float).reshape(-1), 0.0, self.duration)
        near = np.interp(t, self.table_time, self.table_heading)
        speed2 = np.einsum("ij,ij->i", velocity, velocity)
        moving = speed2 > _MOVING**2
        direction = np.arctan2(velocity[:, 1], velocity[:, 0])
        drive = near + np.where(moving, _wrap(direction - near), 0.0)
        cross = velocity[:, 0] * acceleration[:, 1] - velocity[:, 1] * acceleration[:, 0]
        drive_rate = np.where(moving, cross / np.where(moving, speed2, 1.0), 0.0) / self.slow[k]
        length = np.maximum(self.ends[k] - self.starts[k], 1e-300)
        s = np.clip(local / length, 0.0, 1.0)
        spin = self.heading_from[k] + self.turn[k] * s**3 * (10.0 - 15.0 * s + 6.0 * s**2)
        spin_rate = self.turn[k] * 30.0 * s**2 * (1.0 - s) ** 2 / length
        turning = self.kinds[k] == 1
        return np.where(turning, spin, drive), np.where(turning, spin_rate, drive_rate)

    def sample_uniform(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Samples every `dt` [s] from 0 to the first sample at or past the end: times (T,),
        then position, velocity and acceleration as `sample`."""
        times = np.arange(math.ceil(self.duration / dt - 1e-9) + 1) * dt
        return (times, *self.sample(times))


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles into [-pi, pi), [rad]."""
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi


def turn_duration(angle: float, max_rate: float, max_acceleration: float) -> float:
    """Duration of a quintic turn by `angle` [rad] within a peak rate [rad/s] and a peak
    angular acceleration [rad/s^2], [s] (docs/method.md section 11)."""
    a = abs(angle)
    return max(_QUINTIC_RATE * a / max_rate,
               math.sqrt(_QUINTIC_ACCELERATION * a / max_acceleration))


def time_diff_drive(scenario: Scenario, waypoints: np.ndarray) -> DriveReference:
    """Time `waypoints` (N, 2) [m] for the diff-drive robot (docs/method.md section 11).

    Raises:
        TimingError: ruckig rejected a segment.
    """
    robot = scenario.robot
    points = np.asarray(waypoints, dtype=float)
    if scenario.moving_observers and scenario.duration is not None:
        base = timing.time_schedule(points, robot, scenario.duration / (len(points) - 1))
    else:
        base = timing.time_parameterize(points, robot)
    max_rate = math.radians(robot.max_turn_rate_deg)
    max_spin = robot.max_forward_acceleration / HALF_TRACK  # the wheels' acceleration limit
    _, stop_velocity, _ = base.sample(base.waypoint_times)
    stops = np.flatnonzero(np.linalg.norm(stop_velocity, axis=1) < _AT_REST)
    stop_times = np.unique(np.r_[0.0, base.waypoint_times[stops], base.duration])
    start_heading, goal_heading = (scenario.start_heading_deg,
                                   scenario.goals[scenario.true_index].heading_deg)
    stretches = [_stretch(base, a, b, max_rate)
                 for a, b in itertools.pairwise(stop_times)]
    stretches = [s for s in stretches if s is not None]
    heading = (stretches[0][2][0] if stretches else 0.0) if start_heading is None \
        else math.radians(start_heading)
    pieces: list[tuple[int, float, float, float, float, float]] = []
    table_t: list[np.ndarray] = []
    table_h: list[np.ndarray] = []
    now = 0.0
    for a, slow, directions, times in stretches:
        angle = float(_wrap(directions[0] - heading))
        if abs(angle) > 1e-9:
            span = turn_duration(angle, max_rate, max_spin)
            pieces.append((1, span, a, 1.0, heading, angle))
            now += span
        heading += angle
        span = (times[-1] - a) * slow
        pieces.append((0, span, a, slow, heading, 0.0))
        table_t.append(now + (times - a) * slow)
        table_h.append(heading + directions - directions[0])
        now += span
        heading = float(table_h[-1][-1])
    if goal_heading is not None:
        angle = float(_wrap(math.radians(goal_heading) - heading))
        if abs(angle) > 1e-9:
            pieces.append((1, turn_duration(angle, max_rate, max_spin), base.duration, 1.0,
                           heading, angle))
    if not pieces:  # nothing to drive and nothing to turn: at rest at the start
        pieces.append((0, 0.0, 0.0, 1.0, heading, 0.0))
    kinds, spans, origin, slow, heading_from, turn = (np.array(c, dtype=float)
                                                      for c in zip(*pieces, strict=True))
    starts = np.r_[0.0, np.cumsum(spans)[:-1]]
    t_all = np.concatenate(table_t) if table_t else np.array([0.0])
    h_all = np.concatenate(table_h) if table_h else np.array([heading])
    order = np.argsort(t_all, kind="stable")
    reference = DriveReference(
        base=base, starts=starts, ends=starts + spans, kinds=kinds.astype(int), origin=origin,
        slow=slow, heading_from=heading_from, turn=turn, table_time=t_all[order],
        table_heading=h_all[order], waypoint_times=np.zeros(len(points)))
    return DriveReference(**{**vars(reference),
                             "waypoint_times": _new_times(reference, base.waypoint_times)})


def _stretch(base: TimedTrajectory, a: float, b: float, max_rate: float
             ) -> tuple[float, float, np.ndarray, np.ndarray] | None:
    """The stretch of base time [a, b] between two stops: its start, its slow-down factor
    (>= 1: at rest at both ends, a stretch slowed uniformly by s turns s times slower), its
    direction of motion (unwrapped; at rest the nearest moving sample's: next to a stop the
    path is straight) every `TURN_CHECK_DT` and those base times; None if it never moves."""
    times = np.linspace(a, b, max(math.ceil((b - a) / TURN_CHECK_DT) + 1, 2))
    _, velocity, acceleration = base.sample(times)
    speed2 = np.einsum("ij,ij->i", velocity, velocity)
    moving = speed2 > _MOVING**2
    if not moving.any():
        return None
    index = np.arange(len(times))
    ahead = np.minimum.accumulate(np.where(moving, index, len(times))[::-1])[::-1]
    behind = np.maximum.accumulate(np.where(moving, index, -1))
    nearest = np.where((ahead < len(times)) & ((behind < 0) | (ahead - index <= index - behind)),
                       ahead, behind)
    directions = np.unwrap(np.arctan2(velocity[:, 1], velocity[:, 0])[nearest])
    cross = velocity[:, 0] * acceleration[:, 1] - velocity[:, 1] * acceleration[:, 0]
    rate = float(np.abs(cross[moving] / speed2[moving]).max())
    return a, max(1.0, rate / max_rate * 1.0001), directions, times


def _new_times(reference: DriveReference, base_times: np.ndarray) -> np.ndarray:
    """The times at which the reference passes the base trajectory's times (the waypoints'):
    in the last stretch that starts at or before each."""
    stretch = np.flatnonzero(reference.kinds == 0)
    k = stretch[np.clip(np.searchsorted(reference.origin[stretch], base_times, side="right") - 1,
                        0, len(stretch) - 1)]
    out = reference.starts[k] + np.maximum(base_times - reference.origin[k], 0.0) \
        * reference.slow[k]
    return np.minimum(out, reference.ends[k])


def pose_error(pose: tuple[float, float, float], reference: tuple[float, float, float]
               ) -> tuple[float, float, float]:
    """The reference pose (x_r [m], y_r [m], theta_r [rad]) in the frame of the robot's pose
    (x, y, theta): (e_x, e_y, e_theta), e_theta wrapped to [-pi, pi]."""
    x, y, th = pose
    dx, dy = reference[0] - x, reference[1] - y
    c, s = math.cos(th), math.sin(th)
    return c * dx + s * dy, -s * dx + c * dy, math.remainder(reference[2] - th, math.tau)


def kanayama(error: tuple[float, float, float], speed: float, rate: float,
             gains: tuple[float, float, float, float] = GAINS) -> tuple[float, float]:
    """Kanayama et al.'s tracking law (1990), with an in-place heading term.

    Args:
        error: the reference pose in the robot's frame: (e_x [m], e_y [m], e_theta [rad]).
        speed: reference forward speed v_r, [m/s].
        rate: reference turn rate omega_r, [rad/s].
        gains: K_x [1/s], K_y [1/m^2], K_theta [1/m], K_h [1/s].

    Returns:
        Commanded forward speed v [m/s] and turn rate omega [rad/s]:
        v = v_r cos e_theta + K_x e_x,
        omega = omega_r + v_r (K_y e_y + K_theta sin e_theta) + K_h sin e_theta.
    """
    ex, ey, eth = error
    kx, ky, kth, kh = gains
    s = math.sin(eth)
    return (speed * math.cos(eth) + kx * ex, rate + speed * (ky * ey + kth * s) + kh * s)


def lateral_speed(velocity: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Speed across the heading, -sin(theta) v_x + cos(theta) v_y, shape (T,), [m/s], from
    velocities (T, 2) [m/s] and headings (T,) [rad]: the side slip."""
    return -np.sin(heading) * velocity[:, 0] + np.cos(heading) * velocity[:, 1]


def heading_summary(reference: np.ndarray | None, heading: np.ndarray | None,
                    lateral: np.ndarray | None) -> dict[str, float]:
    """tracking.json's diff-drive keys (docs/formats.md section 4): the largest wrapped heading
    error [deg] and side slip [m/s]; empty for the point robot (no headings)."""
    if reference is None or heading is None or lateral is None or not len(heading):
        return {}
    error = np.abs(_wrap(np.asarray(reference) - np.asarray(heading)))
    return {"max_heading_error_deg": math.degrees(float(error.max())),
            "max_lateral_speed": float(np.abs(lateral).max())}
