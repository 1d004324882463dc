"""ruckig, offline, state to state, one segment per waypoint pair -> TimedTrajectory.

docs/method.md section 11 describes the timing, section 10 the schedule (`time_schedule`:
waypoint j at t_j = j dt, from rest or from any moving state).

The only module that imports ruckig. Never `intermediate_positions` (a cloud call in the
community build): each segment is its own `Ruckig.calculate` from the previous segment's end
state to the next waypoint's state, so position, velocity and acceleration are continuous.
The speed profile and the waypoint states that set each segment's target come from
`speed_profile`; this module times them and slows down what ruckig could not keep to.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import ruckig

from dubious_sim.errors import TimingError
from dubious_sim.execution.speed_profile import (
    LATERAL_SHARE,
    SPEED_MARGIN,
    STOP_SPEED,
    Polyline,
    scheduled_states,
    waypoint_states,
    within_limits,
)
from dubious_sim.world.scenario import RobotLimits

DEFAULT_MAX_DEVIATION = 0.009
"""Default bound on each segment's distance from its chord, [m] (the timed path stays within
1 cm, docs/method.md section 11)."""

_SAME_POINT = 1e-9  # consecutive waypoints closer than this [m] are one point
_STRETCH_TOLERANCE = 0.05  # ruckig may take this much longer than planned before we slow down
_JERK_SHARE = 0.6  # budget for the planned jerk: waypoint acceleration change / duration
_SLOWEST_STEP = 0.6  # one re-timing pass slows a segment by at most this factor
_MAX_PASSES = 40  # then the last resort: rest to rest at every waypoint
_ON_LINE = 1e-6  # states this close to a chord's line [m/s, m/s^2] are on it (ruckig's precision)
_CHECK_SAMPLES = 16  # samples per segment for the deviation check


@dataclass(frozen=True)
class TimedTrajectory:
    """A jerk-limited trajectory through every waypoint: piecewise constant jerk in x and y.

    Sections are the union of both axes' ruckig phases, so one knot vector serves both axes.
    """

    waypoints: np.ndarray
    """Waypoints q_j, shape (N, 2), [m]."""
    waypoint_times: np.ndarray
    """Time at which the path passes each waypoint, shape (N,), [s]; repeats share one."""
    knots: np.ndarray
    """Section boundaries, shape (K + 1,), [s], from 0 to the duration."""
    coefficients: np.ndarray
    """State at the start of each section and its jerk, shape (K, 4, 2): rows position [m],
    velocity [m/s], acceleration [m/s^2], jerk [m/s^3]; columns x, y."""

    def __post_init__(self) -> None:
        for value in vars(self).values():
            value.setflags(write=False)

    @property
    def duration(self) -> float:
        """Total duration, [s]."""
        return float(self.knots[-1])

    def sample(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The state at any times, clamped to [0, duration] (at rest before and after).

        Args:
            times: shape (T,), [s].

        Returns:
            Position (T, 2) [m], velocity (T, 2) [m/s], acceleration (T, 2) [m/s^2].
        """
        t = np.clip(np.asarray(times, dtype=float).reshape(-1), 0.0, self.duration)
        index = np.clip(np.searchsorted(self.knots, t, side="right") - 1, 0, len(self.knots) - 2)
        state = _advance(self.coefficients[index], t - self.knots[index])
        return state[:, 0], state[:, 1], state[:, 2]

    def sample_uniform(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Samples every `dt` [s] from 0 to the first sample at or past the end.

        Returns:
            Times (T,) [s], then position, velocity and acceleration (T, 2) as `sample`.
        """
        if not (math.isfinite(dt) and dt > 0):
            raise TimingError(f"sample_uniform: dt = {dt}: must be a finite number > 0")
        times = np.arange(math.ceil(self.duration / dt - 1e-9) + 1) * dt
        return (times, *self.sample(times))


def duration_bounds(waypoints: np.ndarray, limits: RobotLimits) -> dict[str, float]:
    """True lower bounds on the duration of any motion through the waypoints in order, from
    rest to rest, one per kind of limit, [s] (docs/method.md section 11).

    - "max_velocity": each axis covers each segment's displacement at most at its own limit,
      so segment i takes at least max(|dx_i| / vmax_x, |dy_i| / vmax_y); summed.
    - "max_acceleration": between two reversals of an axis (where its velocity is 0) the
      robot covers the distance d between them no faster than bang-bang, 2 sqrt(d / amax);
      summed over the runs of each axis, the larger axis.
    - "max_jerk": from rest to rest an axis covers its net displacement d no faster than the
      bang-bang jerk profile, (32 d / jmax)^(1/3); the larger axis.

    The largest names the limit that binds when a trajectory is too long.
    """
    points = np.asarray(waypoints, dtype=float)
    steps = np.diff(points, axis=0)
    velocity = float(np.max(np.abs(steps) / np.asarray(limits.max_velocity, dtype=float),
                            axis=1).sum()) if len(steps) else 0.0
    acceleration = jerk = 0.0
    for axis in range(2):
        d = steps[:, axis][steps[:, axis] != 0.0]
        runs = np.add.reduceat(np.abs(d), np.flatnonzero(np.r_[True, np.diff(np.sign(d)) != 0])) \
            if len(d) else np.zeros(0)
        acceleration = max(acceleration, float(
            2.0 * np.sqrt(runs / limits.max_acceleration[axis]).sum()))
        net = abs(float(points[-1, axis] - points[0, axis]))
        jerk = max(jerk, float(np.cbrt(32.0 * net / limits.max_jerk[axis])))
    return {"max_velocity": velocity, "max_acceleration": acceleration, "max_jerk": jerk}


def duration_lower_bound(waypoints: np.ndarray, limits: RobotLimits) -> float:
    """A true lower bound on the duration of any motion through the waypoints in order, [s]:
    the largest of `duration_bounds`."""
    return max(duration_bounds(waypoints, limits).values())


def binding_limit(waypoints: np.ndarray, limits: RobotLimits) -> tuple[str, float]:
    """The robot limit whose lower bound on the duration is largest, and that bound [s]."""
    bounds = duration_bounds(waypoints, limits)
    name = max(bounds, key=lambda k: bounds[k])
    return f"robot.{name}", bounds[name]


def time_parameterize(waypoints: np.ndarray, limits: RobotLimits, *,
                      max_deviation: float = DEFAULT_MAX_DEVIATION) -> TimedTrajectory:
    """Time a waypoint path with ruckig, segment by segment (docs/method.md section 11).

    A speed profile along the polyline (cruise near each axis' velocity limit, slow for turns,
    stop at cusps and at both ends) gives each segment a duration; the cubic spline through
    the timed waypoints gives each a velocity and acceleration consistent with those
    durations; ruckig times each segment from the previous one's actual end state to the next
    waypoint's state, held to the planned duration. Segments that ruckig had to stretch or
    that need too much jerk are slowed down; a curved segment straying more than
    `max_deviation` from its chord gets a stop at its sharper corner (slowing does not
    straighten it); then everything is timed again.

    Args:
        waypoints: shape (N, 2), [m], N >= 2; consecutive repeats share one time.
        limits: per-axis velocity, acceleration and jerk limits.
        max_deviation: bound on each segment's distance from its chord, [m].

    Raises:
        TimingError: bad waypoints or limits, or ruckig rejected a segment (named in the message).
    """
    points = _checked_waypoints(waypoints)
    vmax, amax, jmax = _checked_limits(limits)
    if not (math.isfinite(max_deviation) and max_deviation > 0):
        raise TimingError(f"max_deviation = {max_deviation}: must be a finite number > 0")
    moved = np.linalg.norm(np.diff(points, axis=0), axis=1) > _SAME_POINT
    first = np.flatnonzero(np.r_[True, moved])  # the first waypoint of each run of repeats
    run = np.cumsum(np.r_[True, moved]) - 1  # each waypoint's index into `first`
    unique = points[first]
    if len(unique) == 1:
        coefficients = np.zeros((1, 4, 2))
        coefficients[0, 0] = unique[0]
        return TimedTrajectory(points, np.zeros(len(points)), np.zeros(2), coefficients)

    path = Polyline(unique, amax)
    caps = path.turn_caps(LATERAL_SHARE * float(np.min(amax)))
    cruise = SPEED_MARGIN * path.along(vmax)
    names = [f"segment {f - 1} (waypoint {f - 1} -> {f})" for f in first[1:]]
    attempt = 0
    while attempt <= _MAX_PASSES:
        if attempt == _MAX_PASSES:
            caps[1:-1] = 0.0  # last resort: rest to rest everywhere, always straight
        speeds = path.vertex_speeds(caps, cruise)
        planned = path.segment_durations(speeds, cruise)
        stops, velocity, acceleration = waypoint_states(unique, planned, speeds, path.directions)
        velocity, acceleration = within_limits(velocity, acceleration, vmax, amax, jmax)
        targets = np.stack([unique, velocity, acceleration], axis=1)  # (M, 3, 2)
        try:
            segments = _time_segments(targets, (vmax, amax, jmax), planned, names)
        except TimingError:
            if attempt == _MAX_PASSES:
                raise
            # Extreme limits (1e6 m/s^3 on a decimetre, say) can put moving states out of
            # ruckig's numerical reach; rest to rest is a plain 1-DoF move it always solves.
            attempt = _MAX_PASSES
            continue
        ends = np.r_[0.0, np.cumsum([s.trajectory.duration for s in segments])]
        trajectory = _assemble(points, ends[run], segments)

        actual = np.diff(ends)
        stretched = actual > planned * (1 + _STRETCH_TOLERANCE)
        jerk = np.max(np.abs(np.diff(acceleration, axis=0)) / jmax, axis=1) / planned
        strayed = _segment_deviation(trajectory, unique, ends) > max_deviation
        straight = np.array([s.unit is not None for s in segments])
        factor = np.maximum(_SLOWEST_STEP, np.minimum.reduce([  # jerk ~ speed^3
            np.where(stretched, planned / actual, 1.0),
            np.where(jerk > _JERK_SHARE, np.cbrt(_JERK_SHARE / np.maximum(jerk, 1e-300)), 1.0),
            np.where(strayed & straight, _SLOWEST_STEP, 1.0)]))  # overshoots its end
        corners = np.flatnonzero(strayed & ~stretched & ~straight)
        if attempt == _MAX_PASSES or (factor.min() == 1.0 and len(corners) == 0):
            break
        attempt += 1
        cruise = cruise * factor
        caps = np.minimum(caps, speeds) * np.minimum(np.r_[factor, 1.0], np.r_[1.0, factor])
        first_end = (path.turns[corners] >= path.turns[corners + 1]) & ~stops[corners]
        caps[np.where(first_end | stops[corners + 1], corners, corners + 1)] = 0.0
        caps[caps < STOP_SPEED] = 0.0
    for segment in segments:
        segment.check()
    return trajectory


SCHEDULE_MAX_DEVIATION = 0.05
"""Default bound on a scheduled segment's distance from its chord, [m]: looser than
`DEFAULT_MAX_DEVIATION`, because the stop that enforces the bound costs a schedule dearly: the
robot must brake within one step, so the stop slips the schedule by several steps and its
approach curves stray further than the motion it replaced (measured: a 2 cm stray became a
4-step slip and 13 cm), while a smooth motion through the waypoints strays 1 to 3 cm at a
turn taken at speed (docs/method.md section 10)."""


def time_schedule(waypoints: np.ndarray, limits: RobotLimits, dt: float, *,
                  state: np.ndarray | None = None,
                  max_deviation: float = SCHEDULE_MAX_DEVIATION) -> TimedTrajectory:
    """Time a path on a schedule: each segment in exactly `dt` where the limits allow, longer
    where they do not (the plan slips), state to state with ruckig's `minimum_duration`
    (docs/method.md section 10).

    The waypoint states are the C2 cubic spline's through the waypoints at the schedule's
    times (from `state`'s velocity, or from rest, to rest at the last waypoint), scaled into
    ruckig's reach. A segment ruckig had to stretch is given the time it took and everything is
    timed again (so the states stay consistent with the timing); a curved segment straying
    more than `max_deviation` from its chord gets a stop at its sharper corner, a straight one
    more time. Past the passes of `time_parameterize`, rest to rest at every waypoint.

    Args:
        waypoints: shape (N, 2), [m], N >= 2; consecutive repeats share one time (the segment
            after them gets their steps).
        limits: per-axis velocity, acceleration and jerk limits.
        dt: the schedule's step, [s], > 0.
        state: where the motion starts: position, velocity, acceleration, shape (3, 2) (the
            robot's current state, for a replan); it replaces waypoints[0]. None: at rest at
            waypoints[0].
        max_deviation: bound on each segment's distance from its chord, [m].

    Returns:
        The trajectory; `waypoint_times[j]` is j dt until the first slip.

    Raises:
        TimingError: bad input, or ruckig rejected a segment.
    """
    points = _checked_waypoints(waypoints)
    vmax, amax, jmax = _checked_limits(limits)
    if not (math.isfinite(dt) and dt > 0):
        raise TimingError(f"dt = {dt}: must be a finite number > 0")
    if not (math.isfinite(max_deviation) and max_deviation > 0):
        raise TimingError(f"max_deviation = {max_deviation}: must be a finite number > 0")
    start = None
    if state is not None:
        start = np.array(state, dtype=float)
        if start.shape != (3, 2) or not np.isfinite(start).all():
            raise TimingError(f"state: shape {start.shape}: expected finite (3, 2) rows "
                              "position, velocity, acceleration")
        points[0] = start[0]
    moved = np.linalg.norm(np.diff(points, axis=0), axis=1) > _SAME_POINT
    first = np.flatnonzero(np.r_[True, moved])
    run = np.cumsum(np.r_[True, moved]) - 1
    unique = points[first]
    if len(unique) == 1:
        return _settle(points, start, (vmax, amax, jmax))

    path = Polyline(unique, amax)
    planned = np.diff(first) * dt
    stops = np.zeros(len(unique), dtype=bool)
    names = [f"segment {f - 1} (waypoint {f - 1} -> {f})" for f in first[1:]]
    velocity0 = None if start is None else start[1]
    acceleration0 = None if start is None else start[2]
    attempt = 0
    while attempt <= _MAX_PASSES:
        if attempt == _MAX_PASSES:
            stops[:] = True  # ruckig failed: rest to rest everywhere, always straight
        stops, velocity, acceleration = scheduled_states(unique, planned, stops,
                                                         path.directions, velocity0,
                                                         acceleration0)
        velocity, acceleration = within_limits(velocity, acceleration, vmax, amax, jmax)
        targets = np.stack([unique, velocity, acceleration], axis=1)  # (M, 3, 2)
        try:
            segments = _time_segments(targets, (vmax, amax, jmax), planned, names,
                                      start=start, hold=True)
        except TimingError:
            if attempt == _MAX_PASSES:
                raise
            attempt = _MAX_PASSES  # as time_parameterize: rest to rest on the next pass
            continue
        ends = np.r_[0.0, np.cumsum([s.trajectory.duration for s in segments])]
        trajectory = _assemble(points, ends[run], segments)
        if attempt >= _MAX_PASSES - 1:
            break  # what the passes reached (or rest to rest) is the trajectory
        actual = np.diff(ends)
        stretched = actual > planned * (1 + _STRETCH_TOLERANCE)
        strayed = _segment_deviation(trajectory, unique, ends) > max_deviation
        straight = np.array([s.unit is not None for s in segments])
        longer = strayed & straight & ~stretched
        # A curved segment that strays gets a stop at its sharper end, or at the other end if
        # that one is already a stop; with neither, it stays as it is. The first segment from a
        # moving state keeps its curve (a stop there would wreck the schedule): it bends from
        # the robot's heading to the new chord, and `max_deviation_m` reports it.
        corners = np.flatnonzero(strayed & ~stretched & ~straight)
        if start is not None:
            corners = corners[corners > 0]
        free = ~stops.copy()
        if start is not None:
            free[0] = False
        sharper = np.where(path.turns[corners] >= path.turns[corners + 1], corners, corners + 1)
        other = np.where(sharper == corners, corners + 1, corners)
        stop_at = np.where(free[sharper], sharper, np.where(free[other], other, -1))
        stop_at = stop_at[stop_at >= 0]
        if not (longer.any() or len(stop_at)):
            break
        # A segment ruckig stretched has slipped, and stays so: giving it its actual time
        # would make the states around it slower and the next segment slip more. A straight
        # segment that overshoots its end (it arrives too fast to brake in its chord) gets more
        # time, and so does the one before it: more time alone would not slow the arrival.
        slower = longer | np.r_[longer[1:], False]
        planned = np.where(slower, planned / _SLOWEST_STEP, planned)
        stops[stop_at] = True
        attempt += 1
    for segment in segments:
        segment.check()
    return trajectory


def _settle(points: np.ndarray, start: np.ndarray | None,
            limits: tuple[np.ndarray, ...]) -> TimedTrajectory:
    """Every waypoint at one point: at rest there, or (moving) brought back to rest there."""
    if start is None or not np.any(start[1:]):
        coefficients = np.zeros((1, 4, 2))
        coefficients[0, 0] = points[0]
        return TimedTrajectory(points, np.zeros(len(points)), np.zeros(2), coefficients)
    target = np.zeros((3, 2))
    target[0] = start[0]
    # Braking and coming back: a 2-DoF problem whatever the chord (which is empty here).
    inp = ruckig.InputParameter(2)
    inp.current_position = [0.0, 0.0]
    inp.current_velocity, inp.current_acceleration = start[1].tolist(), start[2].tolist()
    inp.target_position = [0.0, 0.0]
    inp.target_velocity = inp.target_acceleration = [0.0, 0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = (x.tolist() for x in limits)
    trajectory = ruckig.Trajectory(2)
    try:
        result = ruckig.Ruckig(2).calculate(inp, trajectory)
    except ruckig.RuckigError as exc:
        message = str(exc).strip().removeprefix("[ruckig]").strip()
        raise TimingError(f"coming to rest: ruckig rejected the input: {message}") from None
    if result != ruckig.Result.Working:
        raise TimingError(f"coming to rest: ruckig returned {result.name}")
    segment = _Segment(trajectory, "coming to rest", start[0].copy())
    return _assemble(points, np.full(len(points), trajectory.duration), [segment])


def spliced(before: TimedTrajectory, at: float, after: TimedTrajectory) -> TimedTrajectory:
    """`before` up to time `at`, then `after` (which starts at its own t = 0 at `at`): the
    reference of a closed loop that replanned at `at` (docs/method.md section 10).

    Args:
        before: the reference so far, from 0.
        at: the replan time, [s], in [0, before.duration].
        after: the new remainder, timed from `before`'s state at `at`.

    Returns:
        One trajectory from 0 to at + after.duration; its waypoints and waypoint times are
        `after`'s (shifted by `at`), preceded by `before`'s waypoints passed before `at`.
    """
    if not (math.isfinite(at) and 0.0 <= at <= before.duration + 1e-9):
        raise TimingError(f"spliced: at = {at}: must lie in [0, {before.duration}]")
    keep = np.searchsorted(before.knots, at, side="left")  # sections starting before `at`
    knots = np.r_[before.knots[:keep], at + after.knots]
    coefficients = np.concatenate([before.coefficients[:keep], after.coefficients])
    passed = before.waypoint_times < at
    return TimedTrajectory(np.concatenate([before.waypoints[passed], after.waypoints]),
                           np.r_[before.waypoint_times[passed], at + after.waypoint_times],
                           knots, coefficients)


def minimum_time(waypoints: np.ndarray, limits: RobotLimits) -> float:
    """The duration of the fastest timing this module gives the path (`time_parameterize`),
    [s]: what a schedule's default duration is 1.3 times (docs/method.md section 10)."""
    return time_parameterize(waypoints, limits).duration


_ZERO = np.zeros(1)
_ZERO.setflags(write=False)


@dataclass(frozen=True)
class _Segment:
    """One segment's ruckig trajectory: 2 DoF, or 1 DoF along the chord of a straight one."""

    trajectory: ruckig.Trajectory
    name: str
    origin: np.ndarray  # the segment's start (2,) [m]: ruckig works relative to it
    unit: np.ndarray | None = None  # the chord direction of a straight segment (2,)

    def in_plane(self, rows: np.ndarray) -> np.ndarray:
        """States (..., R, dofs), rows p, v, a[, j], relative to the origin, in the plane
        (..., R, 2)."""
        plane = rows.copy() if self.unit is None else rows[..., :1] * self.unit
        plane[..., 0, :] += self.origin
        return plane

    def state(self, t: float) -> np.ndarray:
        """Position, velocity and acceleration at local time t [s], shape (3, 2)."""
        return self.in_plane(np.array(self.trajectory.at_time(t)[:3], dtype=float))

    def sections(self) -> tuple[np.ndarray, np.ndarray]:
        """Every axis' constant-jerk phases on one knot vector: (K + 1,) [s] and (K, 4, 2)
        (computed once: the trajectory is assembled from them and checked against them)."""
        return self._sections

    @functools.cached_property
    def _sections(self) -> tuple[np.ndarray, np.ndarray]:
        # Plain concatenations, not np.r_ and np.clip: a replan times some 20 segments, and
        # their overhead on arrays of a few phases was most of this (the same numbers).
        duration = self.trajectory.duration
        phases = [_phases(profile, duration) for profile in self.trajectory.profiles[0]]
        ends = [np.cumsum(t) for t, _ in phases]
        knots = np.sort(np.concatenate([_ZERO, *ends]))
        knots = knots[np.concatenate(([True], knots[1:] != knots[:-1]))]  # np.unique's
        knots = np.append(knots[knots < duration - 1e-12], duration)
        rows = np.empty((len(knots) - 1, 4, len(phases)))
        for axis, ((t, start), end) in enumerate(zip(phases, ends, strict=True)):
            begin = np.concatenate((_ZERO, end[:-1]))
            index = np.searchsorted(begin, knots[:-1], side="right") - 1
            index = np.minimum(np.maximum(index, 0), len(t) - 1)
            rows[:, :, axis] = _advance(start[index], knots[:-1] - begin[index])
        return knots, self.in_plane(rows)

    def check(self) -> None:
        """Guard against misreading ruckig's profile layout: compare with its own at_time."""
        knots, coefficients = self.sections()
        middle = (knots[:-1] + knots[1:]) / 2
        ours = _advance(coefficients, middle - knots[:-1])[:, :3]
        # ruckig's states at the middles, put in the plane all at once.
        theirs = self.in_plane(np.array([self.trajectory.at_time(t)[:3] for t in middle],
                                        dtype=float))
        if not np.allclose(ours, theirs, rtol=1e-7, atol=1e-9):
            raise TimingError(f"internal: {self.name}: ruckig's profile phases do not match its "
                              "own trajectory (has ruckig's layout changed?)")


def _time_segments(targets: np.ndarray, limits: tuple[np.ndarray, ...], planned: np.ndarray,
                   names: list[str], *, start: np.ndarray | None = None,
                   hold: bool = False) -> list[_Segment]:
    """Time each segment with its own ruckig instance, from the previous segment's end state
    (the first from `start` (3, 2), or at rest at the first target)."""
    segments = []
    if start is None:
        state = np.zeros((3, 2))
        state[0] = targets[0, 0]
    else:
        state = np.array(start, dtype=float)
    for i, minimum in enumerate(planned):
        segment = _time_segment(names[i], state, targets[i + 1], limits, float(minimum),
                                hold=hold)
        if hold and segment.trajectory.duration > minimum * (1 + _STRETCH_TOLERANCE):
            segment = _unblocked(segment, names[i], state, targets[i + 1], limits,
                                 float(minimum))
        segments.append(segment)
        state = segments[-1].state(segments[-1].trajectory.duration)
    return segments


_RETRY_TARGETS = ((1.0, 0.0), (0.85, 0.0), (1.15, 0.0), (0.7, 0.0))
"""(velocity factor, acceleration factor) of the target states a stretched scheduled segment
retries (`_unblocked`)."""


def _unblocked(segment: _Segment, name: str, state: np.ndarray, target: np.ndarray,
               limits: tuple[np.ndarray, ...], minimum: float) -> _Segment:
    """A scheduled segment that ruckig stretched, retried with nearby target states.

    Held to a duration, ruckig may find no profile of that length and return a much longer
    one (its "blocked" durations: measured, a target acceleration that made a 0.37 s segment
    last 2 s, looping 14 cm off its chord, where 0 gave 0.38 s). The waypoint's velocity
    scaled a little, and no acceleration, are tried; the shortest is kept (the next segment
    starts from wherever this one ends, so the states stay continuous).
    """
    best = segment
    for velocity_factor, acceleration_factor in _RETRY_TARGETS:
        trial = target.copy()
        trial[1] = target[1] * velocity_factor
        trial[2] = target[2] * acceleration_factor
        try:
            candidate = _time_segment(name, state, trial, limits, minimum, hold=True)
        except TimingError:
            continue
        if candidate.trajectory.duration < best.trajectory.duration:
            best = candidate
        if best.trajectory.duration <= minimum * (1 + _STRETCH_TOLERANCE):
            break
    return best


def _time_segment(name: str, state: np.ndarray, target: np.ndarray,
                  limits: tuple[np.ndarray, ...], minimum: float, *,
                  hold: bool = False) -> _Segment:
    """One ruckig call from state to target (3, 2) (rows p, v, a).

    When both states lie on the chord's line the segment is timed in 1 DoF along it, at
    ruckig's shortest duration: the straight line that phase synchronisation would give, which
    ruckig only finds for exactly collinear input and its own duration (with `hold`, a
    schedule's segment, it is held to `minimum` too). Otherwise both axes are
    time-synchronised in 2 DoF and held to the planned duration `minimum` [s].
    """
    chord = target[0] - state[0]
    unit = chord / np.linalg.norm(chord)
    straight = all(abs(unit[0] * x[1] - unit[1] * x[0]) <= _ON_LINE * (1 + abs(x).max())
                   for x in (*state[1:], *target[1:]))
    straight = straight and min(unit @ state[1], unit @ target[1]) >= -_ON_LINE
    if straight:
        vmax, amax, jmax = (float(np.min(x / np.maximum(np.abs(unit), 1e-300))) for x in limits)
        v, a = float(target[1] @ unit), float(target[2] @ unit)
        a = math.copysign(min(abs(a), 0.9 * amax,  # as within_limits, for the chord's limits
                              math.sqrt(2 * jmax * max(0.99 * vmax - abs(v), 0.0))), a)
        inp = ruckig.InputParameter(1)
        inp.current_position = [0.0]
        inp.current_velocity, inp.current_acceleration = [state[1] @ unit], [state[2] @ unit]
        inp.target_position = [float(np.linalg.norm(chord))]
        inp.target_velocity, inp.target_acceleration = [v], [a]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [vmax], [amax], [jmax]
        if hold:
            inp.minimum_duration = minimum
    else:
        # Relative to the segment's start: ruckig's tolerances are absolute, so far from the
        # origin (1e8 m, say) a chord of a few decimetres would drown in rounding.
        inp = ruckig.InputParameter(2)
        inp.current_position = [0.0, 0.0]
        inp.current_velocity, inp.current_acceleration = state[1].tolist(), state[2].tolist()
        inp.target_position = chord.tolist()
        inp.target_velocity, inp.target_acceleration = target[1].tolist(), target[2].tolist()
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = (x.tolist() for x in limits)
        inp.minimum_duration = minimum
    trajectory = ruckig.Trajectory(inp.degrees_of_freedom)
    try:
        result = ruckig.Ruckig(inp.degrees_of_freedom).calculate(inp, trajectory)
    except ruckig.RuckigError as exc:
        message = str(exc).strip().removeprefix("[ruckig]").strip()
        raise TimingError(f"{name}: ruckig rejected the input: {message}") from None
    except ValueError:  # a Result code the binding cannot name, e.g. -101 (duration too long)
        raise TimingError(f"{name}: ruckig failed (trajectory duration out of range)") from None
    if result != ruckig.Result.Working:
        raise TimingError(f"{name}: ruckig returned {result.name}")
    return _Segment(trajectory, name, state[0].copy(), unit if straight else None)


def _phases(profile: ruckig.Profile, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """One axis' phases: durations (P,) [s] and start states, rows (p, v, a, j), shape (P, 4)."""
    t, rows = [], []
    accel = getattr(profile, "accel", None)  # a post-profile, in recent ruckig only
    parts = [(profile.brake, 2)] if profile.brake.duration > 0 else []
    parts += [(profile, 7)] + ([(accel, 2)] if accel is not None and accel.duration > 0 else [])
    for part, count in parts:
        # Each of the binding's array attributes is a new list at every access: read once.
        pt, pp, pv, pa, pj = part.t, part.p, part.v, part.a, part.j
        for k in range(count):
            if pt[k] > 0:
                t.append(pt[k])
                rows.append((pp[k], pv[k], pa[k], pj[k]))
    rest = duration - sum(t)
    if rest > 1e-12 or not t:  # ruckig holds the final acceleration past an axis' own profile
        t.append(max(rest, 0.0))
        rows.append((profile.pf, profile.vf, profile.af, 0.0))
    return np.array(t), np.array(rows, dtype=float)


def _advance(rows: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Constant-jerk states (K, 4, D), rows p, v, a, j, advanced by h (K,) [s]."""
    h = h.reshape(-1, *([1] * (rows.ndim - 2)))
    p, v, a, j = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3]
    out = np.empty(rows.shape)  # one h per row: h broadcasts into rows' shape
    out[:, 0] = p + h * (v + h * (a / 2 + h * j / 6))
    out[:, 1] = v + h * (a + h * j / 2)
    out[:, 2] = a + h * j
    out[:, 3] = j
    return out


def _assemble(points: np.ndarray, times: np.ndarray, segments: list[_Segment]) -> TimedTrajectory:
    """One TimedTrajectory from the chained segments."""
    knots, blocks, offset = [np.zeros(1)], [], 0.0
    for segment in segments:
        local, coefficients = segment.sections()
        knots.append(offset + local[1:])
        blocks.append(coefficients)
        offset += segment.trajectory.duration
    return TimedTrajectory(points, times, np.concatenate(knots), np.concatenate(blocks))


def _segment_deviation(trajectory: TimedTrajectory, points: np.ndarray,
                       ends: np.ndarray) -> np.ndarray:
    """Largest distance of each segment's timed path to its own chord, shape (S,), [m]."""
    times = ends[:-1, None] + np.diff(ends)[:, None] * np.linspace(0.0, 1.0, _CHECK_SAMPLES)
    position = trajectory.sample(times.reshape(-1))[0].reshape(len(ends) - 1, -1, 2)
    a, d = points[:-1, None], np.diff(points, axis=0)[:, None]
    s = np.clip(np.sum((position - a) * d, axis=2) / np.sum(d * d, axis=2), 0.0, 1.0)
    return np.linalg.norm(position - a - s[..., None] * d, axis=2).max(axis=1)


def _checked_waypoints(waypoints: np.ndarray) -> np.ndarray:
    points = np.array(waypoints, dtype=float)  # a copy: the record freezes it
    if points.ndim != 2 or points.shape[1] != 2 or len(points) < 2:
        raise TimingError(f"waypoints: shape {points.shape}: expected (N, 2) with N >= 2")
    if not np.isfinite(points).all():
        raise TimingError("waypoints: contains NaN or infinite values: expected finite numbers")
    return points


def _checked_limits(limits: RobotLimits) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    values = []
    for name in ("max_velocity", "max_acceleration", "max_jerk"):
        raw = getattr(limits, name)
        vec = np.asarray(raw, dtype=float)
        if vec.shape != (2,) or not np.isfinite(vec).all() or (vec <= 0).any():
            raise TimingError(f"robot.{name} = {list(raw) if vec.ndim else raw}: "
                              "expected 2 finite numbers > 0 (x, y)")
        values.append(vec)
    return values[0], values[1], values[2]
