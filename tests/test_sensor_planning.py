"""Sensors through the stages that consume masks: the planner's cost, the scores, the schedule."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dubious_sim.errors import ScenarioError
from dubious_sim.observers import scores, visibility
from dubious_sim.planning import planner
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Keyframe, Observer, Sensor

GUARD = Observer("guard", -1.0, sensor=Sensor((0.0, -5.5), 90.0, 100.0, 7.0))
PATROL = Observer("patrol", 1.0, sensor=Sensor((-6.0, 5.0), -60.0, 120.0, 6.0, path=(
    Keyframe(0.0, (-6.0, 5.0), -60.0), Keyframe(8.0, (2.0, 5.0), -120.0))))


def sensor_scenario(**changes) -> object:
    base = scenario_file.load("fig4-decoy")
    settings = dataclasses.replace(base.planner, iterations=60)
    return dataclasses.replace(base, observers=(GUARD, PATROL), planner=settings, **changes)


def test_the_schedule_is_uniform_over_the_duration_once_an_observer_moves():
    s = sensor_scenario(duration=13.0)
    np.testing.assert_allclose(visibility.waypoint_times(s, 40), np.arange(40) * (13.0 / 39))
    still = dataclasses.replace(s, observers=(GUARD,))
    assert visibility.waypoint_times(still, 40) is None


def test_a_moving_observer_without_a_duration_is_refused_in_one_line():
    s = sensor_scenario()
    with pytest.raises(ScenarioError, match=r"^fig4-decoy: observer 'patrol' moves: planning "
                                            r"and scoring need \[task\] duration \(the prepare "
                                            r"step, execution\.prepare\.prepare, fills in the "
                                            r"default"):
        planner.plan(s)


def test_plans_among_sensors_are_scored_at_the_planned_times():
    s = sensor_scenario(duration=13.0)
    found = planner.plan(s)
    assert found.waypoints.shape == (40, 2)
    again = planner.plan(s)
    np.testing.assert_array_equal(found.waypoints, again.waypoints)  # deterministic by seed
    times = visibility.waypoint_times(s, 40)
    seen = visibility.masks(s, found.waypoints, times=times)
    evaluation = scores.evaluate(s, found.waypoints)
    np.testing.assert_array_equal(evaluation.visible, seen)
    np.testing.assert_array_equal(evaluation.scores.visible_steps, seen.sum(axis=-1))
    # Seen at other times, the patrol sees other steps: the schedule matters.
    late = scores.evaluate(s, found.waypoints, times=times + 4.0)
    assert not np.array_equal(late.visible[1], seen[1])
    assert 0 < seen[0].sum() < 40 and 0 < seen[1].sum() < 40


def test_the_simulation_scene_builds_with_sensors():
    """A sensor has no fixed region: MuJoCo draws it as a disc at its pose with a heading line,
    not as an outline."""
    from dubious_sim.execution import tracking

    s = sensor_scenario(duration=13.0)
    model = tracking.build_model(s)
    names = [model.site(i).name for i in range(model.nsite)]
    assert "observer_guard" in names  # the disc
    assert not any(name.startswith("observer_guard_") and name[15:].isdigit() for name in names)
    boxed = tracking.build_model(scenario_file.load("fig4-decoy"))
    assert any(boxed.site(i).name.startswith("observer_") for i in range(boxed.nsite))
