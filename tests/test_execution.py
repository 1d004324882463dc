"""Timing and tracking on every paper plan (issue 4): the targets hold on the real DUBIOUS paths.

Plans all ten paper scenarios at the paper's settings once per session (about 3 s), times each
plan with ruckig and tracks it in MuJoCo.
"""

from __future__ import annotations

import numpy as np
import pytest

from dubious_sim.execution import timing, tracking
from dubious_sim.experiments import reproduction
from dubious_sim.observers import belief, scores, visibility
from dubious_sim.planning import planner
from dubious_sim.world import polylines, scenario_file

pytestmark = pytest.mark.slow  # every paper plan timed and tracked in MuJoCo

DT = 0.002  # the scene's timestep [s]


@pytest.fixture(scope="module")
def executed():
    out = {}
    for scenario_id in reproduction.SCENARIOS:
        s = scenario_file.load(scenario_id)
        found = planner.plan(s)
        trajectory = timing.time_parameterize(found.waypoints, s.robot)
        log = tracking.track(tracking.build_model(s), trajectory)
        out[scenario_id] = (s, found.waypoints, trajectory, log)
    return out


@pytest.mark.parametrize("scenario_id", reproduction.SCENARIOS)
def test_paper_plan_is_timed_within_the_limits(executed, scenario_id):
    s, waypoints, trajectory, _ = executed[scenario_id]
    times, pos, vel, acc = trajectory.sample_uniform(DT / 4)
    limits = s.robot
    assert np.all(np.abs(vel) <= np.array(limits.max_velocity) * (1 + 1e-9) + 1e-12)
    assert np.all(np.abs(acc) <= np.array(limits.max_acceleration) * (1 + 1e-9) + 1e-12)
    jerk = np.diff(acc, axis=0) / np.diff(times)[:, None]
    assert np.all(np.abs(jerk) <= np.array(limits.max_jerk) * (1 + 1e-6) + 1e-9)
    # Through every waypoint, at its time.
    at, _, _ = trajectory.sample(trajectory.waypoint_times)
    np.testing.assert_allclose(at, waypoints, atol=1e-6)
    # At most 1 cm from the waypoint polyline, and at most 1.3x the duration lower bound.
    assert polylines.distance_to_polyline(pos, waypoints).max() <= 0.01
    assert trajectory.duration <= 1.3 * timing.duration_lower_bound(waypoints, limits)


@pytest.mark.parametrize("scenario_id", reproduction.SCENARIOS)
def test_paper_plan_is_tracked_within_1_mm(executed, scenario_id):
    _, _, _, log = executed[scenario_id]
    error = log.error
    assert error.max() <= 1e-3
    assert np.sqrt(np.mean(error**2)) <= 0.3e-3


@pytest.mark.parametrize("scenario_id", ["fig3a", "fig4-decoy"])
def test_live_beliefs_on_the_executed_path(executed, scenario_id):
    """docs/method.md section 11: beliefs on the executed path, with the step index t / dt_w."""
    s, waypoints, trajectory, log = executed[scenario_id]
    seen = visibility.masks(s, log.executed, times=log.time)
    live = belief.live_beliefs(log.executed, log.time, seen, s.goal_positions, s.log_prior,
                               duration=trajectory.duration, n_waypoints=len(waypoints))
    sums = live.sum(axis=-1)
    assert np.all(np.isclose(sums, 1.0) | (sums == 0.0))
    planned = scores.evaluate(s, waypoints).beliefs  # (O, N, n)
    # Nothing before the robot is first seen, as on the waypoints.
    for o in range(len(s.observers)):
        first = np.argmax(seen[o])
        assert np.all(live[o, :first] == 0.0) and np.isclose(live[o, first].sum(), 1.0)
    # The final picture names the same goal. (Not the same digits: the continuous path is seen
    # between waypoints too, and ruckig's waypoint times are not the uniform t / dt_w.)
    np.testing.assert_array_equal(live[:, -1].argmax(axis=-1), planned[:, -1].argmax(axis=-1))
