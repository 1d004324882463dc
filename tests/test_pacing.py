"""Waypoints at uniform execution times (planning/pacing.py) against the timing stage it models:
the same constants, the same speed profile, and waypoints that ruckig passes on time."""

from __future__ import annotations

import numpy as np
import paths
import pytest

from dubious_sim.execution import speed_profile, timing
from dubious_sim.planning import curves, pacing
from dubious_sim.world.scenario import RobotLimits

LIMITS = RobotLimits()


def test_constants_are_the_timing_stages():
    assert pacing.STOP_SPEED == speed_profile.STOP_SPEED
    assert pacing.SPEED_MARGIN == speed_profile.SPEED_MARGIN
    assert pacing.LATERAL_SHARE == speed_profile.LATERAL_SHARE
    assert pacing.TANGENTIAL_SHARE == speed_profile._TANGENTIAL_SHARE
    assert pacing.TIMING_MAX_DEVIATION == timing.DEFAULT_MAX_DEVIATION


@pytest.mark.parametrize("seed", range(6))
def test_profile_durations_equal_the_speed_profile(seed):
    rng = np.random.default_rng(seed)
    u = np.linspace(0.0, 1.0, 50)[:, None]
    bend = np.sin(np.pi * u * rng.integers(1, 4)) * rng.normal(0, 2, 2)
    points = paths.START + u * (paths.GOAL - paths.START) + bend + rng.normal(0, 0.02, (50, 2))
    limits = RobotLimits(max_velocity=tuple(rng.uniform(0.5, 2, 2)),
                         max_acceleration=tuple(rng.uniform(1, 3, 2)))
    vmax, amax = np.array(limits.max_velocity), np.array(limits.max_acceleration)
    polyline = speed_profile.Polyline(points, amax)
    cruise = speed_profile.SPEED_MARGIN * polyline.along(vmax)
    speeds = polyline.vertex_speeds(
        polyline.turn_caps(speed_profile.LATERAL_SHARE * float(amax.min())), cruise)
    np.testing.assert_allclose(pacing.profile_durations(points, limits),
                               polyline.segment_durations(speeds, cruise), rtol=1e-12)


def smooth_curve(bulge: float = 1.0, n: int = 160) -> np.ndarray:
    f = curves.frame(paths.START, paths.GOAL, (-8.0, -6.0, 8.0, 6.0))
    coordinates = np.array([[[0.2, bulge * 0.1], [0.4, bulge * 0.2], [0.6, bulge * 0.2],
                             [0.8, bulge * 0.1]]])
    return curves.curves(f, coordinates, n)


def test_waypoints_are_passed_at_uniform_times_when_the_timing_adds_no_stops():
    """With the deviation bound out of the way, ruckig's timing is the speed profile's: the
    waypoints come at t_j = j T / (N - 1), but for ruckig's jerk-limited starts and stops,
    which take a few tenths of a second longer than the profile's constant acceleration."""
    dense = smooth_curve()
    timed, duration, deviation = pacing.uniform_time_waypoints(dense, LIMITS, 40)
    waypoints = timed[0, 0]
    assert np.array_equal(waypoints[0], dense[0, 0])
    assert np.array_equal(waypoints[-1], dense[0, -1])
    trajectory = timing.time_parameterize(waypoints, LIMITS, max_deviation=1.0)
    assert trajectory.duration == pytest.approx(float(duration[0]), rel=0.05)
    uniform = np.linspace(0.0, trajectory.duration, 40)
    assert np.abs(trajectory.waypoint_times - uniform).max() < 0.03 * trajectory.duration
    # Away from the ramps every step takes the same time.
    middle = np.diff(trajectory.waypoint_times)[5:-5]
    assert middle.max() - middle.min() < 0.02 * middle.mean()
    assert deviation.shape == (1, 39)


def test_shifted_laws_watch_the_same_motion_early_and_late():
    dense = smooth_curve()
    timed, _, _ = pacing.uniform_time_waypoints(
        dense, LIMITS, 40, laws=((0.5, 0.0), (0.5, 0.5), (0.5, -0.5), (0.1, 0.0)))
    plain, late, early, slow = timed[:, 0]
    along = np.linalg.norm(plain - paths.START, axis=1)
    # Half a step later the robot is further along, half a step earlier not as far.
    assert np.all(np.linalg.norm(late - paths.START, axis=1)[1:-1] > along[1:-1])
    assert np.all(np.linalg.norm(early - paths.START, axis=1)[1:-1] < along[1:-1])
    for law in timed[:, 0]:
        assert np.array_equal(law[[0, -1]], plain[[0, -1]])
    # Slower turns take longer, so the same samples are spread differently.
    assert not np.allclose(slow, plain)


def test_a_straight_line_takes_the_profile_time_and_accelerates_from_rest():
    line = np.linspace(paths.START, paths.GOAL, 200)[None]
    timed, duration, deviation = pacing.uniform_time_waypoints(line, LIMITS, 40)
    step = np.linalg.norm(np.diff(timed[0, 0], axis=0), axis=1)
    assert step[0] < step[10] and step[-1] < step[-10]  # ramps at both ends
    assert float(duration[0]) == pytest.approx(pacing.profile_durations(line[0], LIMITS).sum())
    assert deviation.max() < 1e-12


def test_arc_length_waypoints_are_evenly_spaced():
    dense = smooth_curve(n=2000)
    even = pacing.arc_length_waypoints(dense, 40)[0]
    step = np.linalg.norm(np.diff(even, axis=0), axis=1)
    assert step.max() - step.min() < 1e-3 * step.mean()


def test_executed_samples_add_stops_only_where_a_chord_strays():
    dense = smooth_curve(bulge=3.0)
    timed, _, deviation = pacing.uniform_time_waypoints(dense, LIMITS, 40)
    calm = pacing.executed_samples(timed[0], np.zeros_like(deviation), LIMITS)
    np.testing.assert_allclose(calm, timed[0], atol=0.01)  # the polyline's profile ~ curve's
    assert deviation.max() > pacing.TIMING_MAX_DEVIATION  # this bend strays somewhere
    stopped = pacing.executed_samples(timed[0], deviation, LIMITS)
    assert np.abs(stopped - timed[0]).max() > 0.01
    assert np.array_equal(stopped[0, [0, -1]], timed[0, 0, [0, -1]])


def test_repeated_curve_points_are_harmless():
    dense = np.repeat(smooth_curve(n=40), 3, axis=1)
    timed, duration, _ = pacing.uniform_time_waypoints(dense, LIMITS, 40)
    assert np.all(np.isfinite(timed)) and float(duration[0]) > 0
    still = np.zeros((1, 10, 2))
    assert np.array_equal(pacing.uniform_time_waypoints(still, LIMITS, 5)[0][0, 0],
                          np.zeros((5, 2)))
