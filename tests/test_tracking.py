"""MuJoCo tracking: every scene compiles and steps cleanly; the robot tracks within 1 mm."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from paths import START, arc, cusp, straight

from dubious_sim import scenario as scenarios
from dubious_sim.errors import OutputError, SimulationError
from dubious_sim.timing import TimedTrajectory, time_parameterize
from dubious_sim.tracking import (
    CSV_HEADER,
    TrackingLog,
    build_model,
    track,
    tracking_summary,
    write_trajectory_csv,
)

PATHS = {"straight": straight(), "arc": arc(), "cusp": cusp()}
SCENARIO = scenarios.load("fig4-decoy")
_CACHE: dict[str, tuple[TimedTrajectory, TrackingLog]] = {}


@pytest.fixture(scope="module")
def model():
    return build_model(SCENARIO)


def tracked(model, name: str) -> tuple[TimedTrajectory, TrackingLog]:
    if name not in _CACHE:
        trajectory = time_parameterize(PATHS[name], SCENARIO.robot)
        _CACHE[name] = (trajectory, track(model, trajectory))
    return _CACHE[name]


@pytest.mark.parametrize("scenario_id", scenarios.shipped_ids())
def test_every_shipped_scene_compiles_and_steps_without_warnings(scenario_id):
    scenario = scenarios.load(scenario_id)
    model = build_model(scenario)
    # Hold still at the start, then a short step: every warning counter stays at zero.
    trajectory = time_parameterize(np.array([scenario.start, scenario.goal_position]),
                                   scenario.robot)
    log = track(model, trajectory)
    assert log.error.max() <= 1e-3
    assert model.site(f"goal_{scenario.true_goal}").id >= 0
    for observer in scenario.observers:
        edges = [model.site(f"observer_{observer.name}_{k}") for k in range(len(observer.region))]
        green, red = edges[0].rgba[1], edges[0].rgba[0]
        assert (green > red) == observer.positive


def test_the_point_robot_is_as_specified(model):
    assert model.nu == 6 and model.nactuator == 2  # two PID actuators with [pos, vel, ff] each
    assert model.opt.timestep == 0.002
    np.testing.assert_array_equal(model.opt.gravity, 0.0)
    assert model.body("robot").mass[0] == pytest.approx(1.0)
    assert [model.joint(name).type[0] for name in ("x", "y")] == [2, 2]  # mjJNT_SLIDE
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)


@pytest.mark.parametrize("name", PATHS)
def test_tracking_error_stays_below_1_mm_max_and_0_3_mm_rms(model, name):
    _, log = tracked(model, name)
    assert log.error.max() <= 1e-3
    assert np.sqrt(np.mean(log.error**2)) <= 3e-4


@pytest.mark.parametrize("name", PATHS)
def test_the_log_covers_the_trajectory_at_the_simulation_rate(model, name):
    trajectory, log = tracked(model, name)
    np.testing.assert_allclose(np.diff(log.time), model.opt.timestep)
    assert log.time[0] == 0.0 and log.time[-1] >= trajectory.duration
    for field in ("reference", "reference_velocity", "reference_acceleration", "executed",
                  "executed_velocity", "effort"):
        assert getattr(log, field).shape == (len(log.time), 2)
    np.testing.assert_allclose(log.executed[0], PATHS[name][0], atol=1e-12)
    np.testing.assert_allclose(log.executed[-1], PATHS[name][-1], atol=1e-3)


def test_feed_forward_does_most_of_the_work(model):
    _, log = tracked(model, "arc")
    feed_forward = log.reference_acceleration * 1.0  # 1 kg
    assert np.abs(log.effort - feed_forward).max() <= 0.1 * np.abs(feed_forward).max()


def test_a_mujoco_warning_raises_a_simulation_error_and_leaves_no_log_file(
        tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    unstable = build_model(SCENARIO)
    unstable.actuator_gainprm[:, 0] = 0.0
    unstable.actuator_biasprm[:, 1] = -1e9  # kp far beyond what a 2 ms step can integrate
    trajectory = time_parameterize(straight(5), SCENARIO.robot)
    with pytest.raises(SimulationError, match=r"^MuJoCo warned while tracking: .*mjWARN_BADQACC"):
        track(unstable, trajectory)
    assert list(tmp_path.iterdir()) == []  # no MUJOCO_LOG.TXT
    assert capfd.readouterr().err == ""  # the message is in the error, not printed


def test_a_path_that_never_moves_is_tracked_in_one_sample(model):
    trajectory = time_parameterize(np.tile(START, (3, 1)), SCENARIO.robot)
    log = track(model, trajectory)
    assert len(log.time) == 1
    np.testing.assert_array_equal(log.executed, [START])


def test_the_summary_has_the_tracking_json_fields(model):
    trajectory, log = tracked(model, "arc")
    summary = tracking_summary(log, trajectory, PATHS["arc"])
    assert set(summary) == {"duration_s", "max_error_m", "rms_error_m", "max_deviation_m",
                            "peak_velocity", "peak_acceleration", "peak_jerk", "sim_wall_s"}
    json.dumps(summary)  # plain floats and lists only
    assert summary["duration_s"] == trajectory.duration
    assert summary["rms_error_m"] <= summary["max_error_m"] <= 1e-3
    assert 0.0 < summary["max_deviation_m"] <= 0.01
    limits = SCENARIO.robot
    for key, limit in (("peak_velocity", limits.max_velocity),
                       ("peak_acceleration", limits.max_acceleration),
                       ("peak_jerk", limits.max_jerk)):
        assert len(summary[key]) == 2
        assert np.all(np.array(summary[key]) <= np.array(limit) * (1 + 1e-6))
        assert np.all(np.array(summary[key]) >= 0.5 * np.array(limit))  # the plan uses them


def test_the_summary_measures_deviation_against_the_waypoints(model):
    trajectory, log = tracked(model, "straight")
    assert tracking_summary(log, trajectory, PATHS["straight"])["max_deviation_m"] <= 1e-9
    shifted = PATHS["straight"] + [0.0, 0.05]
    assert tracking_summary(log, trajectory, shifted)["max_deviation_m"] >= 0.04


def test_trajectory_csv_has_the_spec_columns_at_the_simulation_rate(model, tmp_path):
    _, log = tracked(model, "cusp")
    path = tmp_path / "trajectory.csv"
    write_trajectory_csv(path, log)
    lines = path.read_text().splitlines()
    assert lines[0] == "t,x_ref,y_ref,vx_ref,vy_ref,ax_ref,ay_ref,x,y,vx,vy" == CSV_HEADER
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    assert table.shape == (len(log.time), 11)
    np.testing.assert_allclose(table[:, 0], log.time, atol=1e-9)
    np.testing.assert_allclose(table[:, 7:9], log.executed, atol=1e-8)
    np.testing.assert_allclose(table[:, 5:7], log.reference_acceleration, atol=1e-8)
    assert [p.name for p in tmp_path.iterdir()] == ["trajectory.csv"]  # no temporary left


def test_trajectory_csv_into_a_missing_folder_is_an_output_error(model, tmp_path):
    _, log = tracked(model, "cusp")
    target = tmp_path / "missing" / "trajectory.csv"
    with pytest.raises(OutputError, match=r"trajectory\.csv: cannot write: "):
        write_trajectory_csv(target, log)
    assert not (tmp_path / "missing").exists()


def test_scenario_geometry_is_drawn_from_the_record():
    triangle = scenarios.Observer(name="foe", motive=-0.25, region=((0.0, 0.0), (2.0, 0.0),
                                                                    (0.0, 1.5)))
    friend = scenarios.Observer(name="friend", motive=1.0, region=((-1.0, -1.0), (1.0, -1.0),
                                                                   (1.0, 1.0), (-1.0, 1.0)))
    scenario = dataclasses.replace(SCENARIO, observers=(triangle, friend))
    model = build_model(scenario)
    edges = [model.site(f"observer_foe_{k}") for k in range(3)]
    with pytest.raises(KeyError):
        model.site("observer_foe_3")
    # Each edge is a capsule from one vertex to the next, in the floor plane.
    centres = np.array([edge.pos[:2] for edge in edges])
    np.testing.assert_allclose(centres, [[1.0, 0.0], [1.0, 0.75], [0.0, 0.75]], atol=1e-9)
    foe, ally = edges[0].rgba, model.site("observer_friend_0").rgba
    assert foe[0] > foe[1] and ally[1] > ally[0]  # red for M_o < 0, green for M_o >= 0
    assert ally[3] > foe[3]  # stronger with |M_o|
    for goal in scenario.goals:
        np.testing.assert_allclose(model.site(f"goal_{goal.name}").pos[:2], goal.position)
    assert model.site("bounds_0").id >= 0 and model.site("bounds_3").id >= 0
