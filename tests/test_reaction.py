"""Reactive sensors stepped beside the robot, and the observer poses tracking.json records
(docs/method.md section 10)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dubious_sim.execution import closed_loop, execute, schedule
from dubious_sim.observers import reaction, scores
from dubious_sim.planning import planner, registry
from dubious_sim.planning.problem import Problem
from dubious_sim.world import scenario_file


@pytest.fixture(scope="module")
def guard():
    s = schedule.scheduled(scenario_file.load("reactive-guard"))
    return dataclasses.replace(s, planner=dataclasses.replace(s.planner, iterations=100))


@pytest.fixture(scope="module")
def carried_out(guard):
    found = planner.plan(guard)
    return found, execute.execute(guard, found.waypoints)


def test_the_recorded_poses_show_the_guard_turning_toward_the_robot(guard, carried_out):
    _, done = carried_out
    poses = np.array(done.summary.observer_poses["guard"])
    assert np.allclose(np.diff(poses[:, 0]), reaction.REACT_DT)
    path_xy, path_heading = guard.observers[0].sensor.poses(poses[:, 0])
    assert np.allclose(poses[:, 1:3], path_xy)  # it walks its path ...
    off = np.abs(poses[:, 3] - np.degrees(path_heading))
    turned = np.flatnonzero(off > 5.0)
    assert len(turned) > 0  # ... and turns its head
    t = done.log.time
    for k in turned:
        if off[k] <= off[k - 1]:
            continue  # turning back to its path
        robot = np.array([np.interp(poses[k - 1, 0], t, done.log.executed[:, i])
                          for i in range(2)])
        bearing = math.degrees(math.atan2(robot[1] - poses[k - 1, 2],
                                          robot[0] - poses[k - 1, 1]))
        gap = [abs((h - bearing + 180) % 360 - 180) for h in (poses[k - 1, 3], poses[k, 3])]
        assert gap[1] < gap[0]  # closer to the robot's bearing than a step before


def test_the_executed_objective_recomputed_from_the_recorded_poses_matches(guard, carried_out):
    _, done = carried_out
    n = guard.planner.waypoints
    seen = reaction.with_poses(guard, done.summary.observer_poses)
    again = scores.executed_evaluation(seen, done.log.time, done.log.executed, n_waypoints=n)
    assert again.objective == pytest.approx(done.summary.executed_objective, abs=1e-9)
    assert np.array_equal(again.visible, done.executed.visible)
    # What is scored is the recorded guard, not its path (which it left, test above).
    heading = seen.observers[0].sensor.poses(np.array([7.0]))[1]
    assert heading == pytest.approx(math.radians(done.summary.observer_poses["guard"][70][3]))


def test_stepping_in_chunks_is_stepping_in_one_go(guard, carried_out):
    _, done = carried_out
    t, xy = done.log.time, done.log.executed
    whole = reaction.ReactiveSensors(guard)
    whole.advance(t, xy)
    chunked = reaction.ReactiveSensors(guard)
    for end in (1.03, 4.5, 7.77, t[-1]):
        keep = t <= end
        chunked.advance(t[keep], xy[keep])
    assert reaction.observer_poses(chunked.recorded(guard), t[-1]) == \
        reaction.observer_poses(whole.recorded(guard), t[-1])


def test_the_closed_loop_records_and_scores_the_poses_it_replanned_on(guard, carried_out):
    found, _ = carried_out
    loop = closed_loop.run(Problem(guard, "reactive-guard.toml"), found,
                           planner=registry.planner_for(found.label), period=2.0)
    poses = loop.summary.observer_poses["guard"]
    assert poses[-1][0] == pytest.approx(math.floor(loop.log.time[-1] / 0.1) * 0.1)
    seen = reaction.with_poses(guard, poses)
    again = scores.executed_evaluation(seen, loop.log.time, loop.log.executed,
                                       n_waypoints=guard.planner.waypoints)
    assert again.objective == pytest.approx(loop.summary.executed_objective, abs=1e-9)


def test_every_moving_observer_is_recorded_on_its_path():
    s = schedule.scheduled(scenario_file.load("ally-alongside"))
    ally = s.observers[0].sensor
    poses = reaction.observer_poses(s, 3.0)
    rows = np.array(poses["ally"])
    assert len(rows) == 31
    xy, heading = ally.poses(rows[:, 0])
    assert np.allclose(rows[:, 1:3], xy) and np.allclose(rows[:, 3], np.degrees(heading))
    assert reaction.observer_poses(scenario_file.load("fig4-decoy"), 3.0) is None


def test_plan_says_once_that_a_reactive_pose_is_assumed_from_its_path(guard):
    note = reaction.plan_assumes_path(guard)
    assert note is not None and "guard" in note and "path" in note
    assert reaction.plan_assumes_path(scenario_file.load("patrol-guard")) is None
