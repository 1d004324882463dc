"""ruckig timing: limits, waypoints, continuity, deviation, cusps, repeats and errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from paths import GOAL, START, arc, cusp, repeated, skewed, straight

from dubious_sim.errors import TimingError
from dubious_sim.execution import deviation, timing
from dubious_sim.execution.timing import (
    TimedTrajectory,
    duration_lower_bound,
    time_parameterize,
)
from dubious_sim.world.polylines import distance_to_polyline
from dubious_sim.world.scenario import RobotLimits

LIMITS = RobotLimits()
UNEVEN = RobotLimits(max_velocity=(0.5, 1.5), max_acceleration=(1.0, 3.0), max_jerk=(5.0, 20.0))
TOL = 1e-6  # numerical tolerance on limits, relative
ACCELERATION_CONTINUITY = 1e-7  # [m/s^2] where two segments meet (ruckig's precision)


PATHS = {"straight": straight(), "arc": arc(), "skewed": skewed(), "cusp": cusp(),
         "repeated": repeated()}
_CACHE: dict[tuple[str, str], TimedTrajectory] = {}


def timed(name: str, limits_name: str = "default") -> TimedTrajectory:
    key = (name, limits_name)
    if key not in _CACHE:
        limits = LIMITS if limits_name == "default" else UNEVEN
        _CACHE[key] = time_parameterize(PATHS[name], limits)
    return _CACHE[key]


CASES = [(name, "default") for name in PATHS] + [("arc", "uneven"), ("cusp", "uneven")]


@pytest.mark.parametrize(("name", "limits_name"), CASES)
def test_velocity_acceleration_and_jerk_stay_within_the_limits(name, limits_name):
    limits = LIMITS if limits_name == "default" else UNEVEN
    trajectory = timed(name, limits_name)
    dt = 1e-3
    _, _, velocity, acceleration = trajectory.sample_uniform(dt)
    jerk = np.diff(acceleration, axis=0) / dt
    assert np.all(np.abs(velocity) <= np.array(limits.max_velocity) * (1 + TOL))
    assert np.all(np.abs(acceleration) <= np.array(limits.max_acceleration) * (1 + TOL))
    assert np.all(np.abs(jerk) <= np.array(limits.max_jerk) * (1 + TOL))


@pytest.mark.parametrize(("name", "limits_name"), CASES)
def test_jerk_stays_within_the_limits_across_segment_joints(name, limits_name):
    limits = LIMITS if limits_name == "default" else UNEVEN
    trajectory = timed(name, limits_name)
    h = 1e-4
    joints = trajectory.waypoint_times[1:-1]
    before = trajectory.sample(joints - h)[2]
    after = trajectory.sample(joints + h)[2]
    assert np.all(np.abs(after - before) / (2 * h) <= np.array(limits.max_jerk) * (1 + TOL))


@pytest.mark.parametrize("name", PATHS)
def test_position_velocity_and_acceleration_are_continuous_at_every_knot(name):
    trajectory = timed(name)
    knots, c = trajectory.knots, trajectory.coefficients
    h = np.diff(knots)[:-1, None]
    p, v, a, j = c[:-1, 0], c[:-1, 1], c[:-1, 2], c[:-1, 3]
    end = np.stack([p + h * (v + h * (a / 2 + h * j / 6)), v + h * (a + h * j / 2), a + h * j],
                   axis=1)
    np.testing.assert_allclose(end, c[1:, :3], rtol=0, atol=1e-8)


@pytest.mark.parametrize("name", PATHS)
def test_the_timed_path_passes_through_every_waypoint_at_its_time(name):
    trajectory = timed(name)
    times = trajectory.waypoint_times
    assert times[0] == 0.0
    assert times[-1] == pytest.approx(trajectory.duration, abs=1e-12)
    assert np.all(np.diff(times) >= 0.0)
    np.testing.assert_allclose(trajectory.sample(times)[0], PATHS[name], rtol=0, atol=1e-6)


@pytest.mark.parametrize("name", PATHS)
def test_the_timed_path_stays_within_1_cm_of_the_polyline(name):
    trajectory = timed(name)
    position = trajectory.sample_uniform(1e-3)[1]
    assert distance_to_polyline(position, PATHS[name]).max() <= 0.01


@pytest.mark.parametrize("name", ["straight", "arc", "skewed"])
def test_realistic_plans_take_at_most_1_3_times_the_lower_bound(name):
    assert timed(name).duration <= 1.3 * duration_lower_bound(PATHS[name], LIMITS)


@pytest.mark.parametrize(("name", "limits_name"), CASES)
def test_the_lower_bound_is_a_lower_bound(name, limits_name):
    limits = LIMITS if limits_name == "default" else UNEVEN
    path = PATHS[name]
    bound = duration_lower_bound(path, limits)
    assert timed(name, limits_name).duration >= bound
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert bound >= length / np.linalg.norm(limits.max_velocity)


def test_the_robot_starts_and_ends_at_rest():
    trajectory = timed("arc")
    _, velocity, acceleration = trajectory.sample(np.array([0.0, trajectory.duration]))
    np.testing.assert_allclose(velocity, 0.0, atol=1e-9)
    np.testing.assert_allclose(acceleration, 0.0, atol=1e-9)


def test_the_robot_stops_at_a_cusp():
    path = PATHS["cusp"]
    trajectory = timed("cusp")
    reversal = 7  # the path turns back at waypoint 7
    velocity = trajectory.sample(trajectory.waypoint_times[[reversal]])[1]
    np.testing.assert_allclose(velocity, 0.0, atol=1e-9)
    # It never overshoots the turning point along the line.
    position = trajectory.sample_uniform(1e-3)[1]
    reach = np.linalg.norm(path[reversal] - path[0])
    direction = (path[reversal] - path[0]) / reach
    assert np.all((position - path[0]) @ direction <= reach + 1e-9)


def test_repeated_waypoints_share_a_time_and_change_nothing_else():
    path = PATHS["repeated"]
    trajectory = timed("repeated")
    same = np.flatnonzero(np.all(path[1:] == path[:-1], axis=1))
    assert len(same) == 4
    times = trajectory.waypoint_times
    np.testing.assert_array_equal(times[same], times[same + 1])
    unique = time_parameterize(arc(12), LIMITS)
    assert trajectory.duration == pytest.approx(unique.duration, rel=1e-12)


def test_a_path_that_never_moves_takes_no_time():
    trajectory = time_parameterize(np.tile([1.0, 2.0], (5, 1)), LIMITS)
    assert trajectory.duration == 0.0
    np.testing.assert_array_equal(trajectory.waypoint_times, np.zeros(5))
    position, velocity, _ = trajectory.sample(np.array([0.0, 1.0]))
    np.testing.assert_array_equal(position, [[1.0, 2.0], [1.0, 2.0]])
    np.testing.assert_array_equal(velocity, 0.0)


def test_duration_is_invariant_under_translation():
    shifted = time_parameterize(PATHS["skewed"] + [100.0, -50.0], LIMITS)
    assert shifted.duration == pytest.approx(timed("skewed").duration, rel=1e-9)


def test_sample_holds_the_end_states_outside_the_trajectory():
    trajectory = timed("straight")
    position, velocity, _ = trajectory.sample(np.array([-1.0, trajectory.duration + 5.0]))
    np.testing.assert_allclose(position, [START, GOAL], atol=1e-9)
    np.testing.assert_allclose(velocity, 0.0, atol=1e-9)


def test_sample_uniform_covers_the_whole_duration_at_the_given_rate():
    trajectory = timed("arc")
    times, position, velocity, acceleration = trajectory.sample_uniform(0.002)
    np.testing.assert_allclose(np.diff(times), 0.002)
    assert times[0] == 0.0 and times[-1] >= trajectory.duration > times[-2]
    assert position.shape == velocity.shape == acceleration.shape == (len(times), 2)


@pytest.mark.parametrize("dt", [0.0, -0.1, math.nan])
def test_sample_uniform_rejects_a_bad_period(dt):
    with pytest.raises(TimingError, match=r"^sample_uniform: dt = .*: must be a finite number > 0"):
        timed("arc").sample_uniform(dt)


@pytest.mark.parametrize(("field", "value", "shown"), [
    ("max_velocity", (0.0, 1.0), "[0.0, 1.0]"),
    ("max_acceleration", (2.0, -2.0), "[2.0, -2.0]"),
    ("max_jerk", (math.nan, 10.0), "[nan, 10.0]"),
    ("max_velocity", (1.0, math.inf), "[1.0, inf]"),
])
def test_bad_limits_are_rejected_with_a_clear_message(field, value, shown):
    limits = RobotLimits(**{field: value})
    with pytest.raises(TimingError) as info:
        time_parameterize(straight(), limits)
    assert str(info.value) == f"robot.{field} = {shown}: expected 2 finite numbers > 0 (x, y)"


@pytest.mark.parametrize(("waypoints", "message"), [
    (np.zeros((1, 2)), "waypoints: shape (1, 2): expected (N, 2) with N >= 2"),
    (np.zeros((4, 3)), "waypoints: shape (4, 3): expected (N, 2) with N >= 2"),
    (np.array([[0.0, 0.0], [math.nan, 1.0]]),
     "waypoints: contains NaN or infinite values: expected finite numbers"),
])
def test_bad_waypoints_are_rejected_with_a_clear_message(waypoints, message):
    with pytest.raises(TimingError) as info:
        time_parameterize(waypoints, LIMITS)
    assert str(info.value) == message


@pytest.mark.parametrize("bound", [0.0, -0.01, math.nan])
def test_a_bad_deviation_bound_is_rejected(bound):
    with pytest.raises(TimingError, match=r"^max_deviation = .*: must be a finite number > 0$"):
        time_parameterize(straight(), LIMITS, max_deviation=bound)


def test_a_tighter_deviation_bound_is_honoured_by_stopping_at_corners():
    path = PATHS["skewed"]
    loose, tight = timed("skewed"), time_parameterize(path, LIMITS, max_deviation=5e-4)
    assert distance_to_polyline(tight.sample_uniform(1e-3)[1], path).max() <= 6e-4
    assert tight.duration > loose.duration  # the price: stops at the sharper corners


def test_a_ruckig_error_is_translated_and_names_the_segment(monkeypatch):
    def too_fast(velocity, acceleration, *limits):
        return velocity + 5.0, acceleration  # beyond the velocity limit: ruckig refuses

    monkeypatch.setattr(timing, "within_limits", too_fast)  # where timing looks it up
    path = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [2.0, 1.0]])
    with pytest.raises(TimingError) as info:
        time_parameterize(path, LIMITS)
    message = str(info.value)
    assert message.startswith("segment 1 (waypoint 1 -> 2): ruckig rejected the input: ")
    assert "exceeds its maximum velocity limit" in message


def test_a_scheduled_segment_that_fails_once_falls_back_to_rest_to_rest(monkeypatch):
    """time_schedule, as time_parameterize: when ruckig rejects a segment, the next pass is
    the last resort (a stop at every waypoint), not the same pass again."""
    real = timing._time_segment
    calls = {"segment": 0, "passes": 0}

    def fails_once(name, *args, **kwargs):
        calls["segment"] += 1
        if calls["segment"] == 1:
            raise TimingError(f"{name}: ruckig returned Error")
        return real(name, *args, **kwargs)

    real_passes = timing._time_segments

    def counted(*args, **kwargs):
        calls["passes"] += 1
        return real_passes(*args, **kwargs)

    monkeypatch.setattr(timing, "_time_segment", fails_once)
    monkeypatch.setattr(timing, "_time_segments", counted)
    path = arc()
    trajectory = timing.time_schedule(path, LIMITS, 0.3)
    assert calls["passes"] == 2  # the failed pass, then rest to rest
    _, velocity, acceleration = trajectory.sample(trajectory.waypoint_times)
    np.testing.assert_allclose(velocity, 0.0, atol=1e-9)  # at rest at every waypoint
    np.testing.assert_allclose(acceleration, 0.0, atol=1e-9)
    np.testing.assert_allclose(trajectory.sample(trajectory.waypoint_times)[0], path, atol=1e-6)
    monkeypatch.setattr(timing, "_time_segment", real)
    smooth = timing.time_schedule(path, LIMITS, 0.3)  # without the failure it moves on
    assert np.abs(smooth.sample(smooth.waypoint_times[1:-1])[1]).max() > 0.1


def test_the_record_is_read_only_and_leaves_the_input_alone():
    path = arc()
    trajectory = time_parameterize(path, LIMITS)
    path[0] = 99.0  # the caller's array stays writable and the record keeps its own copy
    assert trajectory.waypoints[0, 0] == START[0]
    with pytest.raises(ValueError, match="read-only"):
        trajectory.coefficients[0, 0, 0] = 1.0


@settings(max_examples=12, deadline=None, derandomize=True)
@given(
    ends=arrays(float, (2, 2), elements=st.floats(-8.0, 8.0)),
    harmonics=arrays(float, (2,), elements=st.floats(-2.0, 2.0)),
    n=st.integers(3, 50),
    vmax=arrays(float, (2,), elements=st.floats(0.3, 2.0)),
    amax=arrays(float, (2,), elements=st.floats(0.5, 4.0)),
    jmax=arrays(float, (2,), elements=st.floats(2.0, 30.0)),
)
def test_smooth_random_paths_keep_every_promise(ends, harmonics, n, vmax, amax, jmax):
    start, goal = ends
    assume(np.linalg.norm(goal - start) > 0.5)
    s = np.linspace(0.0, 1.0, n)[:, None]
    normal = np.array([start[1] - goal[1], goal[0] - start[0]]) / np.linalg.norm(goal - start)
    offset = harmonics[0] * np.sin(np.pi * s) + harmonics[1] * np.sin(2 * np.pi * s)
    path = start + s * (goal - start) + offset * normal
    limits = RobotLimits(tuple(vmax), tuple(amax), tuple(jmax))
    trajectory = time_parameterize(path, limits)
    dt = 1e-3
    _, position, velocity, acceleration = trajectory.sample_uniform(dt)
    assert np.all(np.abs(velocity) <= vmax * (1 + TOL))
    assert np.all(np.abs(acceleration) <= amax * (1 + TOL))
    # Sampled jerk: where two waypoints' segments meet, the acceleration is continuous to
    # ruckig's precision (8e-9 m/s^2 seen, an 8e-6 m/s^3 spike over dt = 1e-3 s), not to
    # the last bit, so the finite difference gets that much absolute slack.
    slack = ACCELERATION_CONTINUITY / dt
    assert np.all(np.abs(np.diff(acceleration, axis=0)) / dt <= jmax * (1 + TOL) + slack)
    assert distance_to_polyline(position, path).max() <= 0.01
    np.testing.assert_allclose(trajectory.sample(trajectory.waypoint_times)[0], path, atol=1e-6)
    assert trajectory.duration >= duration_lower_bound(path, limits)


def test_ruckig_is_used_offline_state_to_state_never_with_intermediate_positions(monkeypatch):
    """docs/method.md section 11: intermediate_positions sends waypoints to a cloud service; it
    must never be set,
    and every calculate() call must be a plain state-to-state problem."""
    import ruckig

    calls = []

    class Guarded(ruckig.Ruckig):
        def calculate(self, inp, trajectory):
            assert not list(getattr(inp, "intermediate_positions", []) or []), \
                "intermediate_positions was set"
            calls.append(inp.degrees_of_freedom)
            return super().calculate(inp, trajectory)

    monkeypatch.setattr(timing.ruckig, "Ruckig", Guarded)
    path = np.linspace([-6.0, 0.0], [4.0, -4.0], 12) + np.sin(np.linspace(0, np.pi, 12))[:, None]
    time_parameterize(path, RobotLimits())
    assert len(calls) >= 11  # at least one state-to-state call per segment


def test_timing_far_from_the_origin_is_timing_near_it():
    """Issue 14 item 7: ruckig is given each segment relative to its start, so a path moved
    by 1e8 m is timed as the original (it once failed: ruckig's tolerances are absolute)."""
    path = arc()
    offset = np.array([1e8, -3e7])
    near = time_parameterize(path, LIMITS)
    far = time_parameterize(path + offset, LIMITS)
    assert far.duration == pytest.approx(near.duration, rel=1e-6)
    # 1e8 m holds coordinates to 1.5e-8 m: the chords, and so the times, differ by as much.
    np.testing.assert_allclose(far.waypoint_times, near.waypoint_times, atol=1e-6)
    np.testing.assert_allclose(far.sample(far.waypoint_times)[0], path + offset, atol=1e-6)


@pytest.mark.parametrize("limits", [
    RobotLimits((1e6, 1e6), (1e6, 1e6), (1e6, 1e6)),
    RobotLimits((1e3, 1e3), (1e6, 1e6), (1e6, 1e6)),
    RobotLimits((1e6, 1e6), (1e6, 1e6), (1e-3, 1e-3)),
], ids=["all-1e6", "v-1e3", "jerk-1e-3"])
def test_extreme_limits_are_timed_within_them(limits):
    """Moving states ruckig cannot reach numerically fall back to rest to rest, instead of an
    internal error."""
    path = skewed()
    trajectory = time_parameterize(path, limits)
    dt = min(trajectory.duration / 2e5, 1e-3)
    _, _, velocity, acceleration = trajectory.sample_uniform(dt)
    assert np.all(np.abs(velocity) <= np.array(limits.max_velocity) * (1 + TOL))
    assert np.all(np.abs(acceleration) <= np.array(limits.max_acceleration) * (1 + TOL))
    np.testing.assert_allclose(trajectory.sample(trajectory.waypoint_times)[0], path, atol=1e-6)
    assert trajectory.duration >= duration_lower_bound(path, limits)


@pytest.mark.parametrize("limits, name", [
    (RobotLimits((0.01, 0.01), (2.0, 2.0), (10.0, 10.0)), "robot.max_velocity"),
    (RobotLimits((1.0, 1.0), (1e-5, 1e-5), (10.0, 10.0)), "robot.max_acceleration"),
    (RobotLimits((1.0, 1.0), (2.0, 2.0), (1e-7, 1e-7)), "robot.max_jerk"),
])
def test_the_binding_limit_is_named(limits, name):
    line = straight()
    found, seconds = timing.binding_limit(line, limits)
    assert found == name and seconds == duration_lower_bound(line, limits)
    if name == "robot.max_jerk":
        assert seconds == pytest.approx((32 * 10.0 / 1e-7) ** (1 / 3))


def test_the_acceleration_bound_counts_every_reversal():
    zigzag = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    bounds = timing.duration_bounds(zigzag, LIMITS)
    assert bounds["max_acceleration"] == pytest.approx(3 * 2 * math.sqrt(1.0 / 2.0))
    assert bounds["max_jerk"] == pytest.approx((32 * 1.0 / 10.0) ** (1 / 3))
    assert time_parameterize(zigzag, LIMITS).duration >= max(bounds.values())


@settings(max_examples=20, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 60), shift=st.floats(-0.05, 0.05))
def test_the_fast_max_deviation_is_exact(seed, n, shift):
    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.normal(0.0, 1.0, (n, 2)), axis=0)
    trajectory = time_parameterize(path, UNEVEN)
    times, position, _, _ = trajectory.sample_uniform(1e-2)
    polyline = path + shift  # against another polyline too: the bound is only a heuristic
    assert deviation.max_deviation_from_polyline(position, times, polyline,
                                              trajectory.waypoint_times) == \
        distance_to_polyline(position, polyline).max()
