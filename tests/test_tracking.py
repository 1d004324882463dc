"""MuJoCo tracking: every scene compiles and steps cleanly; the robot tracks within 1 mm."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
from paths import START, arc, cusp, straight

from dubious_sim import outputs
from dubious_sim.errors import InputError, SimulationError
from dubious_sim.execution import tracking
from dubious_sim.execution.timing import TimedTrajectory, time_parameterize
from dubious_sim.execution.tracking import (
    MAX_SIM_SECONDS,
    TrackingLog,
    build_model,
    track,
    tracking_summary,
)
from dubious_sim.world import precomputed
from dubious_sim.world import scenario_file as scenarios

PATHS = {"straight": straight(), "arc": arc(), "cusp": cusp()}
SCENARIO = scenarios.load("fig4-decoy")
_CACHE: dict[str, tuple[TimedTrajectory, TrackingLog]] = {}


@pytest.fixture(scope="module")
def model():
    return build_model(SCENARIO)


def at_rest(duration: float, point=(1.0, 2.0), nan_from: float | None = None) -> TimedTrajectory:
    """A trajectory built by hand that stays at `point` for `duration` s (x NaN from `nan_from`)."""
    knots = [0.0, duration] if nan_from is None else [0.0, nan_from, duration]
    coefficients = np.zeros((len(knots) - 1, 4, 2))
    coefficients[:, 0] = point
    if nan_from is not None:
        coefficients[1, 0, 0] = np.nan
    return TimedTrajectory(waypoints=np.array([point, point]),
                           waypoint_times=np.array([0.0, duration]), knots=np.array(knots),
                           coefficients=coefficients)


def tracked(model, name: str) -> tuple[TimedTrajectory, TrackingLog]:
    if name not in _CACHE:
        trajectory = time_parameterize(PATHS[name], SCENARIO.robot)
        _CACHE[name] = (trajectory, track(model, trajectory))
    return _CACHE[name]


@pytest.mark.parametrize("scenario_id", scenarios.shipped_ids())
def test_every_shipped_scene_compiles_and_steps_without_warnings(scenario_id):
    scenario = scenarios.load(scenario_id)
    model = build_model(scenario)
    # Hold still at the start, then a short step: every warning counter stays at zero. Around
    # obstacles along the shortest path (the straight line may run into one).
    path = (precomputed.shortest_path(scenario) if scenario.obstacles
            else np.array([scenario.start, scenario.goal_position]))
    trajectory = time_parameterize(path, scenario.robot)
    log = track(model, trajectory)
    assert log.error.max() <= 1e-3
    assert model.site(f"goal_{scenario.true_goal}").id >= 0
    for observer in scenario.observers:
        if observer.sensor is not None:  # a disc at the sensor
            edges = [model.site(f"observer_{observer.name}")]
        else:
            edges = [model.site(f"observer_{observer.name}_{k}")
                     for k in range(len(observer.region))]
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
    with pytest.raises(SimulationError) as raised:
        track(unstable, trajectory)
    # Step 4 (from t = 8 ms) is the one whose acceleration blew up: MuJoCo reset the data.
    assert str(raised.value) == (
        "MuJoCo diverged while tracking at t = 0.008 s (mjWARN_BADQACC, count 1: Nan, Inf or "
        "huge value in QACC at DOF 0. The simulation is unstable.)")
    assert raised.value.exit_status == 1
    assert list(tmp_path.iterdir()) == []  # no MUJOCO_LOG.TXT
    assert capfd.readouterr().err == ""  # the message is in the error, not printed


def test_a_warning_that_is_not_divergence_names_itself_and_its_time(model):
    with pytest.raises(SimulationError, match=r"^MuJoCo warned while tracking at t = 0\.500 s "
                       r"\(mjWARN_BADCTRL, count 1: Nan, Inf or huge value in CTRL at ACTUATOR 0"
                       r"\. The simulation is unstable\.\)$"):
        track(model, at_rest(1.0, nan_from=0.5))


def test_a_multi_line_mujoco_warning_text_becomes_one_line(model, monkeypatch):
    unstable = build_model(SCENARIO)
    unstable.actuator_gainprm[:, 0] = 0.0
    unstable.actuator_biasprm[:, 1] = -1e9
    monkeypatch.setattr(mujoco, "mju_warningText",
                        lambda warning, info: "Nan, Inf or huge value in QACC.\n  Details:\r\n  ")
    with pytest.raises(SimulationError) as raised:
        track(unstable, time_parameterize(straight(5), SCENARIO.robot))
    assert str(raised.value) == ("MuJoCo diverged while tracking at t = 0.008 s (mjWARN_BADQACC, "
                                 "count 1: Nan, Inf or huge value in QACC. Details:)")


def test_a_rollout_gone_wrong_without_a_warning_is_still_divergence(model):
    # The backstop behind MuJoCo's warnings: a non-finite state, or a rollout whose clock
    # stopped or jumped by more than a quarter step.
    dt = model.opt.timestep
    times = np.arange(5) * dt
    good = np.column_stack([times + dt, np.ones((5, 4))])
    tracking._check_rollout(mujoco.MjData(model), good, times, dt)  # passes
    drifted = good.copy()
    drifted[:, 0] += 0.2 * dt  # accumulated rounding is far smaller, but within tolerance anyway
    tracking._check_rollout(mujoco.MjData(model), drifted, times, dt)
    nan = good.copy()
    nan[2, 3] = np.nan
    with pytest.raises(SimulationError, match=r"^MuJoCo diverged while tracking at t = 0\.004 s "
                       r"\(non-finite state\)$"):
        tracking._check_rollout(mujoco.MjData(model), nan, times, dt)
    stalled = good.copy()
    stalled[3:, 0] = stalled[2, 0]
    with pytest.raises(SimulationError, match=r"^MuJoCo diverged while tracking at t = 0\.006 s "
                       r"\(simulation time 0\.006 s instead of 0\.008 s\)$"):
        tracking._check_rollout(mujoco.MjData(model), stalled, times, dt)


def test_a_400_s_trajectory_is_tracked_without_a_false_divergence_alarm(model):
    # MuJoCo accumulates time += dt: after ~181 000 steps that drifts past 1e-9 s from the
    # planned k dt, which once raised "MuJoCo diverged" at t = 361.926 s.
    slow = dataclasses.replace(SCENARIO.robot, max_velocity=(0.025, 0.025))
    trajectory = time_parameterize(np.linspace([-5.0, 0.0], [5.0, 0.0], 20), slow)
    assert 380.0 < trajectory.duration < MAX_SIM_SECONDS
    log = track(model, trajectory)
    assert log.time[-1] >= trajectory.duration
    assert log.error.max() <= 1e-3
    np.testing.assert_allclose(log.executed[-1], [5.0, 0.0], atol=1e-3)


def test_simulated_time_is_capped_at_600_s(model):
    assert MAX_SIM_SECONDS == 600.0
    assert len(track(model, at_rest(MAX_SIM_SECONDS)).time) == 300_001  # the cap itself is fine
    with pytest.raises(InputError) as raised:
        track(model, at_rest(1234.5))
    assert str(raised.value) == ("trajectory lasts 1234.5 s: longer than the 600 s cap on "
                                 "simulated time; raise the robot's limits or use a smaller map")
    assert raised.value.exit_status == 2
    # Refused before anything is allocated per sample: 5e14 samples would not fit in memory.
    with pytest.raises(InputError, match=r"^trajectory lasts 1e\+12 s: longer than the 600 s cap"):
        track(model, at_rest(1e12))
    with pytest.raises(InputError, match=r"^trajectory lasts 600\.0001 s: "):
        track(model, at_rest(600.0001))


def test_importing_tracking_loads_no_rendering_backend():
    # Headless: `import mujoco` would otherwise load GLFW, which probes it in a child process.
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    code = ("import os, sys; import dubious_sim.execution.tracking; "
            "print(os.environ['MUJOCO_GL'], 'glfw' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout
    assert out.split() == ["disable", "False"]


def test_a_path_that_never_moves_is_tracked_in_one_sample(model):
    trajectory = time_parameterize(np.tile(START, (3, 1)), SCENARIO.robot)
    log = track(model, trajectory)
    assert len(log.time) == 1
    np.testing.assert_array_equal(log.executed, [START])


def test_the_summary_has_the_tracking_json_fields(model):
    trajectory, log = tracked(model, "arc")
    record = tracking_summary(log, trajectory, PATHS["arc"])
    summary = json.loads(outputs.tracking_json(record))
    assert list(summary) == ["duration_s", "max_error_m", "rms_error_m", "max_deviation_m",
                             "peak_velocity", "peak_acceleration", "peak_jerk", "sim_wall_s",
                             "contacts", "min_clearance_m", "executed_objective",
                             "executed_objectives", "replans", "replan_ms",
                             "executed_observers", "executed_outcomes"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        record.max_error_m = 0.0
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
    assert tracking_summary(log, trajectory, PATHS["straight"]).max_deviation_m <= 1e-9
    shifted = PATHS["straight"] + [0.0, 0.05]
    assert tracking_summary(log, trajectory, shifted).max_deviation_m >= 0.04


def test_tracking_writes_no_files():
    """Tracking makes records; `outputs` writes every file (one writer)."""
    assert not hasattr(tracking, "write_trajectory_csv")
    source = Path(tracking.__file__).read_text()
    assert "open(" not in source and "savetxt" not in source and "os.replace" not in source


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


def test_outlines_are_drawn_with_few_sites_and_no_tiny_edges():
    """Issue 14 items 4 and 7: a 1000-vertex region is drawn with at most MAX_OUTLINE_EDGES
    capsules (MuJoCo places every site at every step), and an edge shorter than 1e-7 m (which
    MuJoCo refuses: "fromto points too close") is not drawn."""
    from dubious_sim.execution.tracking import MAX_OUTLINE_EDGES, drawn_ring

    circle = [(3 * math.cos(a), 3 * math.sin(a)) for a in np.linspace(0, 2 * math.pi, 1000,
                                                                      endpoint=False)]
    ring = drawn_ring(circle)
    assert 3 <= len(ring) <= MAX_OUTLINE_EDGES
    assert all(abs(math.hypot(*p) - 3.0) < 1e-12 for p in ring)  # vertices of the region
    sliver = [(-1.0, -4.0), (3.0, -4.0), (3.0, 4.0), (-1.0, 4.0), (-1.00000005, 3.99999995)]
    assert drawn_ring(sliver) == sliver[:4]
    box = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    assert drawn_ring(box) == box
    many = dataclasses.replace(SCENARIO, observers=(
        scenarios.Observer("round", 1.0, tuple(circle)),
        scenarios.Observer("sliver", -1.0, tuple(sliver))))
    model = build_model(many)  # compiles
    assert sum(model.site(k).name.startswith("observer_round_") for k in range(model.nsite)) \
        == len(ring)
