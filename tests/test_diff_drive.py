"""The diff-drive robot: its scene steps cleanly, its reference keeps its limits, and it drives
paper, world and moving scenarios without contact, side slip or a missed goal."""

from __future__ import annotations

import dataclasses
import io
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from paths import arc, cusp, straight

from dubious_sim import outputs
from dubious_sim.errors import ScenarioError
from dubious_sim.execution import diff_drive, execute, schedule, tracking
from dubious_sim.planning import planner
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Scenario

MODELS = Path(tracking.__file__).parent.parent / "models"
SLIP = 0.05  # side slip bound, [m/s]
REACH = 0.05  # the robot stops this close to the goal, [m]


def as_diff_drive(s: Scenario, *, start_heading: float | None = None,
                  goal_heading: float | None = None) -> Scenario:
    """`s` driven by the diff drive at its default limits, as a scenario file would say it."""
    text = (f'name = "{s.name}-dd"\n[environment]\nbounds = {list(s.bounds)}\n'
            f"start = {list(s.start)}\n"
            + ("" if start_heading is None else f"start_heading_deg = {start_heading}\n")
            + '[[goals]]\nname = "A"\nposition = [1.0, 1.0]\n'
            + '[[goals]]\nname = "B"\nposition = [2.0, 1.0]\n'
            + '[task]\ntrue_goal = "A"\n[[observers]]\nname = "o"\nmotive = 1.0\n'
            + "box = [0.0, 0.0, 1.0, 1.0]\n"
            + '[robot]\nmodel = "diff_drive"\n')
    parsed = scenario_file.loads(text)
    goals = tuple(dataclasses.replace(g, heading_deg=goal_heading if g.name == s.true_goal
                                      else None) for g in s.goals)
    robot = dataclasses.replace(parsed.robot, radius=s.robot.radius)
    return dataclasses.replace(s, robot=robot, goals=goals,
                               start_heading_deg=parsed.start_heading_deg)


@pytest.mark.parametrize("scene", ["scene.xml", "diff_drive_scene.xml"])
def test_every_scene_compiles_and_steps_without_any_mujoco_warning(scene):
    model = mujoco.MjModel.from_xml_path(str(MODELS / scene))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for _ in range(2000):
        data.ctrl[:] = rng.uniform(-1.0, 1.0, model.nu) * (10.0 if model.nu == 2 else 1.0)
        mujoco.mj_step(model, data)
    assert [w.number for w in data.warning] == [0] * len(data.warning)
    assert np.isfinite(data.qpos).all()


def test_the_diff_drive_model_names_every_joint_actuator_and_site():
    model = mujoco.MjModel.from_xml_path(str(MODELS / "diff_drive_scene.xml"))
    names = {mujoco.mjtObj.mjOBJ_JOINT: model.njnt, mujoco.mjtObj.mjOBJ_ACTUATOR: model.nu,
             mujoco.mjtObj.mjOBJ_SITE: model.nsite}
    for kind, count in names.items():
        assert all(mujoco.mj_id2name(model, kind, i) for i in range(count))
    assert [model.joint(i).name for i in range(model.njnt)] == [
        "x", "y", "z", "yaw", "left_wheel", "right_wheel"]
    assert model.nu == 2 and model.opt.gravity[2] < 0


def test_the_robot_table_takes_diff_drive_limits_and_refuses_mixed_ones():
    base = scenario_file.shipped_text("fig1-decoy").split("[robot]")[0]
    s = scenario_file.loads(base + '[robot]\nmodel = "diff_drive"\nmax_forward_speed = 0.5\n'
                            "max_turn_rate_deg = 90.0\n", label="x.toml")
    assert s.robot.diff_drive and s.robot.max_forward_speed == 0.5
    assert s.robot.max_velocity == pytest.approx((0.5 / math.sqrt(2),) * 2)
    with pytest.raises(ScenarioError, match=r"robot\.max_velocity.*per-axis"):
        scenario_file.loads(base + '[robot]\nmodel = "diff_drive"\nmax_velocity = [1, 1]\n')
    with pytest.raises(ScenarioError, match=r'robot\.max_turn_rate_deg.*"diff_drive"'):
        scenario_file.loads(base + "[robot]\nmax_turn_rate_deg = 90.0\n")
    with pytest.raises(ScenarioError, match=r"robot\.model.*point, diff_drive"):
        scenario_file.loads(base + '[robot]\nmodel = "tank"\n')
    with pytest.raises(ScenarioError, match=r"robot\.max_forward_speed.*> 0"):
        scenario_file.loads(base + '[robot]\nmodel = "diff_drive"\nmax_forward_speed = 0\n')


@pytest.mark.parametrize("path", [straight(), arc(), cusp()], ids=["straight", "arc", "cusp"])
def test_the_reference_keeps_the_limits_and_moves_only_along_its_heading(path):
    s = as_diff_drive(scenario_file.load("fig4-decoy"), start_heading=90.0, goal_heading=180.0)
    reference = diff_drive.time_diff_drive(s, path)
    t = np.arange(0.0, reference.duration, 0.001)
    _, velocity, acceleration = reference.sample(t)
    heading, rate = reference.sample_heading(t)
    speed = np.linalg.norm(velocity, axis=1)
    assert speed.max() <= s.robot.max_forward_speed + 1e-9
    assert np.linalg.norm(acceleration, axis=1).max() <= s.robot.max_forward_acceleration + 1e-9
    assert np.abs(rate).max() <= math.radians(s.robot.max_turn_rate_deg) * (1 + 1e-6)
    lateral = -np.sin(heading) * velocity[:, 0] + np.cos(heading) * velocity[:, 1]
    assert np.abs(lateral).max() <= 1e-9  # the reference itself never slides sideways
    assert np.abs(np.diff(heading)).max() < 0.01  # continuous (unwrapped)
    assert heading[0] == pytest.approx(math.pi / 2)
    end, _ = reference.sample_heading(np.array([reference.duration]))
    assert math.remainder(end[0] - math.pi, math.tau) == pytest.approx(0.0, abs=1e-9)
    at, _, _ = reference.sample(reference.waypoint_times)
    assert np.abs(at - path).max() <= 1e-6  # it passes every waypoint


def csv_columns(text: str) -> dict[str, np.ndarray]:
    header = text.split("\n", 1)[0].split(",")
    values = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1)
    return {name: values[:, k] for k, name in enumerate(header)}


def check_run(s: Scenario, path: np.ndarray) -> None:
    """Executed: no contact, side slip below SLIP, the goal reached within REACH, and the
    reported errors are those of trajectory.csv."""
    done = execute.execute(s, path)
    summary = done.summary
    assert summary.contacts == 0
    assert summary.min_clearance_m is None or summary.min_clearance_m > 0
    assert summary.max_lateral_speed < SLIP
    assert np.linalg.norm(done.log.executed[-1] - path[-1]) < REACH
    columns = csv_columns(outputs.trajectory_csv(done.log))
    error = np.hypot(columns["x"] - columns["x_ref"], columns["y"] - columns["y_ref"])
    assert summary.max_error_m == pytest.approx(error.max(), rel=1e-6, abs=1e-8)
    heading_error = np.abs(np.remainder(columns["heading_ref"] - columns["heading"] + math.pi,
                                        math.tau) - math.pi)
    assert summary.max_heading_error_deg == pytest.approx(np.degrees(heading_error.max()),
                                                          rel=1e-5, abs=1e-6)
    lateral = (-np.sin(columns["heading"]) * columns["vx"]
               + np.cos(columns["heading"]) * columns["vy"])
    assert summary.max_lateral_speed == pytest.approx(np.abs(lateral).max(), rel=1e-5, abs=1e-8)
    assert summary.max_heading_error_deg < 20.0
    assert summary.max_error_m < 0.1
    record = outputs.tracking_json(summary)
    assert '"max_heading_error_deg"' in record and '"max_lateral_speed"' in record


def test_the_diff_drive_tracks_a_curved_path_and_a_cusp():
    s = as_diff_drive(scenario_file.load("fig4-decoy"), start_heading=-90.0)
    check_run(s, arc())
    check_run(s, cusp() + np.array([-6.0, 0.0]))


def test_point_runs_keep_their_files_unchanged():
    s = scenario_file.load("fig4-decoy")
    done = execute.execute(s, straight())
    assert outputs.trajectory_csv(done.log).split("\n", 1)[0] == outputs.CSV_HEADER
    assert "heading" not in outputs.tracking_json(done.summary)


@pytest.mark.slow
@pytest.mark.parametrize("scenario_id", ["fig4-decoy", "hide-behind-wall", "patrol-guard"])
def test_the_diff_drive_drives_planned_paths_without_contact_or_slip(scenario_id):
    s = as_diff_drive(scenario_file.load(scenario_id), start_heading=45.0)
    s = schedule.scheduled(dataclasses.replace(
        s, planner=dataclasses.replace(s.planner, iterations=200)))
    found = planner.plan(s)
    check_run(planner.as_planned(s, found), found.waypoints)


def test_the_figure_and_the_recording_draw_the_heading():
    from dubious_sim.review import figures, recording

    s = as_diff_drive(scenario_file.load("fig4-decoy"), start_heading=90.0)
    done = execute.execute(s, arc())
    log = done.log
    beliefs = {o.name: np.zeros((len(log.time), len(s.goals))) for o in s.observers}
    k = np.linspace(0, len(log.time) - 1, 12).round().astype(int)
    plain = figures.plan_figure(s, {"dubious": arc()}, beliefs, log.time)
    posed = figures.plan_figure(s, {"dubious": arc()}, beliefs, log.time,
                                robot_poses=(log.executed[k], log.heading[k]))
    assert posed != plain
    review = dict(scenario=s, paths={"dubious": arc()}, snapshots={}, sim_time=log.time,
                  reference=log.reference, executed=log.executed, beliefs=beliefs,
                  tracking_error=log.error)
    with_heading = recording.rrd_bytes(recording.Review(**review, heading=log.heading))
    assert len(with_heading) > len(recording.rrd_bytes(recording.Review(**review)))
    with pytest.raises(ValueError, match="heading"):
        recording.Review(**review, heading=log.heading[:-1])


EXAMPLE = Path(__file__).parent.parent / "examples" / "diff-drive.toml"


def test_the_closed_loop_refuses_the_diff_drive_with_one_line(tmp_path, capsys):
    from dubious_sim import cli

    assert cli.main(["run", str(EXAMPLE), "--replan", "1", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert "closed loop drives the point robot only" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "r").exists()
    text = EXAMPLE.read_text().replace("[task]\n", "[task]\nreplan_period = 1.0\n")
    with pytest.raises(ScenarioError, match=r"task\.replan_period.*point robot only"):
        scenario_file.loads(text)


def test_the_example_starts_and_ends_in_its_headings():
    s = scenario_file.load(EXAMPLE)
    assert s.robot.diff_drive and s.start_heading_deg == 90.0
    assert s.goals[s.true_index].heading_deg == 0.0
    reference = diff_drive.time_diff_drive(s, straight())
    heading, _ = reference.sample_heading(np.array([0.0, reference.duration]))
    assert heading[0] == pytest.approx(math.pi / 2)
    assert math.remainder(heading[1], math.tau) == pytest.approx(0.0, abs=1e-9)


def test_the_heading_observer_reads_the_robots_real_heading():
    from dubious_sim.observers import scores

    text = scenario_file.shipped_text("fig1-decoy").replace(
        "motive = -1.0\n", 'motive = -1.0\nmodel = "heading"\n')
    s = as_diff_drive(scenario_file.loads(text), start_heading=90.0)
    done = execute.execute(s, straight())
    log = done.log
    real = scores.executed_evaluation(s, log.time, log.executed, n_waypoints=40,
                                      headings=log.heading)
    of_the_path = scores.executed_evaluation(s, log.time, log.executed, n_waypoints=40)
    assert np.array_equal(done.executed.beliefs, real.beliefs)
    # Turning in place at the start, facing G1 (+y): the real heading says so, the path not.
    assert not np.allclose(real.beliefs, of_the_path.beliefs)
    assert done.summary.executed_objective == pytest.approx(float(real.objectives.J))
