"""Hardening (issue 6): killed runs, determinism end to end, limits of scale, odd geometry."""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from stderr_notes import without_notes

from dubious_sim import cli, folders
from dubious_sim.errors import OutputError
from dubious_sim.experiments import benchmark
from dubious_sim.observers import scores
from dubious_sim.planning import planner
from dubious_sim.review import recording
from dubious_sim.world import scenario, scenario_file
from dubious_sim.world import scenario_file as scenario_file_module
from dubious_sim.world.scenario import Goal, Observer

RUN_FILES = [".dubious-sim", "figure.png", "plan.json", "recording.rrd", "tracking.json",
             "trajectory.csv"]  # the manifest first (sorted)
# docs/formats.md section 7: the only fields allowed to differ
WALL_CLOCK = {"elapsed_s", "sim_wall_s"}


def without_wall_clock(record: dict) -> dict:
    return {k: v for k, v in record.items() if k not in WALL_CLOCK}


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    for name in ("a", "b"):
        assert cli.main(["run", "fig3b-decoy", "--out", str(root / name), "--quiet"]) == 0
    return root / "a", root / "b"


@pytest.mark.slow
def test_run_writes_every_result(two_runs):
    a, _ = two_runs
    assert sorted(p.name for p in a.iterdir()) == RUN_FILES
    with open(a / "trajectory.csv") as handle:
        header = next(csv.reader(handle))
    assert header == ["t", "x_ref", "y_ref", "vx_ref", "vy_ref", "ax_ref", "ay_ref", "x", "y",
                      "vx", "vy"]
    summary = json.loads((a / "tracking.json").read_text())
    for key in ("duration_s", "max_error_m", "rms_error_m", "max_deviation_m", "peak_velocity",
                "peak_acceleration", "peak_jerk", "sim_wall_s"):
        assert key in summary


def test_same_scenario_and_seed_give_identical_results(two_runs):
    a, b = two_runs
    assert (a / "trajectory.csv").read_bytes() == (b / "trajectory.csv").read_bytes()
    for name in ("plan.json", "tracking.json"):
        ra, rb = (json.loads((d / name).read_text()) for d in (a, b))
        assert without_wall_clock(ra) == without_wall_clock(rb), name


def processes_with(text: str) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and int(entry.name) != os.getpid():
            try:
                cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            if text in cmdline:
                found.append(int(entry.name))
    return found


def wait_for_no_process_with(text: str, timeout: float = 10.0) -> bool:
    import time

    deadline = time.monotonic() + timeout
    while processes_with(text):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.1)
    return True


@pytest.mark.slow
def test_a_killed_run_leaves_all_or_nothing(tmp_path):
    """SIGKILL `dubious-sim run` at several moments, replacing the same folder with --force:
    the folder is always whole (this run's or the previous one's) or absent."""
    out = tmp_path / "k"
    outcomes = []
    for delay in (0.5, 1.2, 2.0, 60.0, 1.6, 2.4):
        proc = subprocess.Popen([sys.executable, "-m", "dubious_sim.cli", "run", "fig3a",
                                 "--out", str(out), "--quiet", "--force"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            proc.wait(timeout=delay)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
        outcomes.append(proc.returncode == 0)
        if out.exists():
            assert sorted(p.name for p in out.iterdir()) == RUN_FILES
            json.loads((out / "plan.json").read_text())
            json.loads((out / "tracking.json").read_text())
        else:
            assert not any(outcomes), "a finished result disappeared"
    assert outcomes[3], "the unhurried run must finish"
    # The forked baseline planner dies with its parent (same command line: it was forked).
    assert wait_for_no_process_with(str(out)), "a killed run left a process behind"
    assert not all(outcomes), "no run was killed mid-way"
    # The next run clears what the killed ones left half-built beside the folder.
    assert cli.main(["run", "fig3a", "--out", str(out), "--quiet", "--force",
                     "--iterations", "20"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["k"]


def test_limits_of_scale_plan_correctly():
    s = benchmark.scale_scenario(iterations=15)
    assert (len(s.observers), len(s.goals), s.planner.waypoints, s.planner.rollouts) == \
        (20, 8, 200, 500)
    found = planner.plan(s)
    path = found.waypoints
    assert path.shape == (200, 2)
    np.testing.assert_array_equal(path[0], s.start)
    np.testing.assert_array_equal(path[-1], s.goal_position)
    xmin, ymin, xmax, ymax = s.bounds
    assert np.all((path >= [xmin, ymin]) & (path <= [xmax, ymax]))
    assert found.result is not None and np.all(np.isfinite(found.result.costs))
    e = scores.evaluate(s, path)
    assert np.all(np.isfinite(e.objective)) and np.all(np.isfinite(e.beliefs))
    np.testing.assert_array_equal(planner.plan(s).waypoints, path)


def shifted(s: scenario.Scenario, dx: float, dy: float) -> scenario.Scenario:
    def f(p):
        return (p[0] + dx, p[1] + dy)
    xmin, ymin, xmax, ymax = s.bounds
    return dataclasses.replace(
        s, bounds=(xmin + dx, ymin + dy, xmax + dx, ymax + dy), start=f(s.start),
        goals=tuple(Goal(g.name, f(g.position)) for g in s.goals),
        observers=tuple(Observer(o.name, o.motive, tuple(f(p) for p in o.region))
                        for o in s.observers))


def test_far_away_scenario_plans_like_the_original():
    s = scenario_file.load("fig3a")
    s = dataclasses.replace(s, planner=dataclasses.replace(s.planner, iterations=300))
    far = shifted(s, 1e6, -1e6)
    near_j = float(scores.evaluate(s, planner.plan(s).waypoints).objective)
    far_j = float(scores.evaluate(far, planner.plan(far).waypoints).objective)
    assert np.isfinite(far_j)
    assert far_j == pytest.approx(near_j, abs=0.02)


def test_regions_touching_start_and_goal_and_paths_along_edges():
    s = scenario_file.load("fig1-legible")
    line = planner.straight_line(s.start, s.goal_position, 40)
    # A region whose edge runs exactly along the straight line and whose corners are S and G_R.
    touching = Observer("edge", 1.0, ((-6.0, 0.0), (4.0, -4.0), (4.0, 6.0), (-6.0, 6.0)))
    e = scores.evaluate(dataclasses.replace(s, observers=(touching,)), line)
    assert int(e.scores.visible_steps[0]) == 40  # every waypoint lies on the closed boundary
    full = scores.evaluate(s, line)
    assert float(e.scores.legibility[0]) == pytest.approx(float(full.scores.legibility[0]))
    # A box that only touches the start.
    corner = Observer("corner", 1.0, ((-7.0, 0.0), (-6.0, 0.0), (-6.0, 1.0), (-7.0, 1.0)))
    e = scores.evaluate(dataclasses.replace(s, observers=(corner,)), line)
    assert int(e.scores.visible_steps[0]) == 1
    assert float(e.scores.legibility[0]) == pytest.approx(1 / 3)


def test_default_output_folder_is_never_overwritten_silently(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["plan", "fig3a", "--iterations", "10", "--quiet"]) == 0
    first = Path("runs/fig3a-plan/plan.json").read_bytes()
    assert cli.main(["plan", "fig3a", "--iterations", "20", "--quiet"]) == 2
    assert Path("runs/fig3a-plan/plan.json").read_bytes() == first
    assert os.listdir("runs") == ["fig3a-plan"]


def test_run_recording_holds_the_beliefs_of_the_executed_path(two_runs):
    """End to end: recompute the live beliefs (docs/method.md section 11) from trajectory.csv's
    executed positions
    and find them, value for value, in recording.rrd's belief series."""
    from test_recording import read_recording

    from dubious_sim.observers import belief, visibility

    a, _ = two_runs
    s = scenario_file.load("fig3b-decoy")
    data = np.loadtxt(a / "trajectory.csv", delimiter=",", skiprows=1)
    t, executed = data[:, 0], data[:, 7:9]
    duration = json.loads((a / "tracking.json").read_text())["duration_s"]
    live = belief.live_beliefs(executed, t, visibility.masks(s, executed),
                               s.goal_positions, s.log_prior, duration=duration, n_waypoints=40)
    content = read_recording(a / "recording.rrd")
    for o, obs in enumerate(s.observers):
        # From the first sight on: before it the observer believes nothing, and has no line.
        seen = np.any(live[o] > 0, axis=1)
        assert 0 < seen.sum() < len(t)
        for g, goal in enumerate(s.goal_names):
            series = content[recording.belief_entity(obs.name, g, goal)]["sim_time"]
            np.testing.assert_allclose(np.asarray(series["times"]) * 1e-9, t[seen], atol=1e-9)
            # The CSV rounds positions to 10 significant digits, so compare to 1e-6.
            np.testing.assert_allclose(np.ravel(series["Scalars:scalars"]), live[o, seen, g],
                                       atol=1e-6)
    for entity in ("world/bounds", "world/goals", "world/robot", "tracking/error",
                   "world/stomp", "world/plan/dubious", "world/plan/straight",
                   "world/plan/max-legible", "world/plan/max-decoy", "world/observers/red"):
        assert entity in content, entity


@pytest.mark.parametrize("content", ["notes.txt", "subfolder", "figure.png/"])
def test_force_never_replaces_a_folder_that_is_not_a_result(capsys, tmp_path, content):
    """--force replaces a result folder, never a folder holding anything else (e.g. --out ~)."""
    out = tmp_path / "mine"
    out.mkdir()
    (out / "plan.json").write_text("{}")
    target = out / content.rstrip("/")
    if content.endswith("/") or "." not in content:
        target.mkdir()
    else:
        target.write_text("keep me")
    assert cli.main(["plan", "fig3a", "--iterations", "10", "--out", str(out), "--force",
                     "--quiet"]) == 2
    assert capsys.readouterr().err == (f"{out}: exists and is not a dubious-sim result folder; "
                                       "refusing to replace it, even with --force\n")
    assert target.exists() and (out / "plan.json").read_text() == "{}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine"]


def test_force_refuses_a_file(capsys, tmp_path):
    out = tmp_path / "a-file"
    out.write_text("keep me")
    assert cli.main(["plan", "fig3a", "--iterations", "10", "--out", str(out), "--force"]) == 2
    assert out.read_text() == "keep me"


# --- output folders (folders.output_folder) ------------------------------------------------------

def make_result(out: Path) -> None:
    with folders.output_folder(out) as work:
        (work / "plan.json").write_text("{}")


def test_force_replaces_only_an_unchanged_result_folder(tmp_path):
    out = tmp_path / "r"
    make_result(out)
    with folders.output_folder(out, force=True) as work:  # unchanged: replaced
        (work / "plan.json").write_text('{"new": 1}')
    assert (out / "plan.json").read_text() == '{"new": 1}'
    (out / "holiday.png").write_bytes(b"\x89PNG")  # the user adds a file: now it is theirs
    with pytest.raises(OutputError) as caught:
        with folders.output_folder(out, force=True):
            pass
    assert str(caught.value) == (f"{out}: holds 'holiday.png', which dubious-sim did not "
                                 "write; refusing to replace it, even with --force")
    assert (out / "holiday.png").exists()


def test_force_refuses_a_folder_of_look_alike_files(tmp_path):
    photos = tmp_path / "photos"
    photos.mkdir()
    (photos / "holiday.png").write_bytes(b"\x89PNG")
    (photos / "table.json").write_text("{}")
    with pytest.raises(OutputError, match="not a dubious-sim result folder"):
        with folders.output_folder(photos, force=True):
            pass
    assert sorted(p.name for p in photos.iterdir()) == ["holiday.png", "table.json"]


def test_a_folder_that_appears_meanwhile_is_left_alone(tmp_path):
    out = tmp_path / "race"
    with pytest.raises(OutputError, match="race: appeared while this command was running; "
                       "left it alone"):  # checked again at the end, atomically
        with folders.output_folder(out) as work:
            (work / "plan.json").write_text("{}")
            out.mkdir()
            (out / "theirs.txt").write_text("keep")
    assert [p.name for p in out.iterdir()] == ["theirs.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["race"]  # no partial left


def test_failure_removes_the_folders_it_created_and_names_the_real_path(tmp_path):
    out = tmp_path / "new" / "deeper" / "r"
    with pytest.raises(OutputError) as caught:
        with folders.output_folder(out) as work:
            raise OutputError(f"{work / 'figure.png'}: cannot write: No space left on device")
    assert str(caught.value) == f"{out / 'figure.png'}: cannot write: No space left on device"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", [".", ".."])
def test_dot_is_not_an_output_folder(tmp_path, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(OutputError, match="expected the name of a folder to create"):
        with folders.output_folder(Path(name), force=True):
            pass


def test_a_broken_symlink_or_a_file_in_the_way(tmp_path):
    (tmp_path / "link").symlink_to(tmp_path / "missing")
    with pytest.raises(OutputError, match="link: already exists"):
        with folders.output_folder(tmp_path / "link"):
            pass
    (tmp_path / "afile").write_text("x")
    with pytest.raises(OutputError, match=r"afile/sub: .*afile is not a folder"):
        with folders.output_folder(tmp_path / "afile" / "sub"):
            pass


def test_a_run_too_long_to_simulate_is_refused_before_planning(capsys, tmp_path):
    text = scenario_file.shipped_text("fig3a").replace("max_velocity = [1.0, 1.0]",
                                                  "max_velocity = [0.01, 0.01]")
    (tmp_path / "slow.toml").write_text(text)
    out = tmp_path / "o"
    assert cli.main(["run", str(tmp_path / "slow.toml"), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err == ("trajectory lasts at least 1000 s: longer than the 600 s cap on simulated "
                   "time; raise robot.max_velocity or use a smaller map\n")
    assert list(tmp_path.iterdir()) == [tmp_path / "slow.toml"]


# --- valid input never ends in an internal error (issue 14 item 7) -----------------------------

def far_away(text: str, dx: float) -> str:
    """The base scenario's every x coordinate moved by `dx`."""
    import re

    def move(match: re.Match) -> str:
        return f"[{float(match.group(1)) + dx!r}, {match.group(2)}"

    body = text.split("[planner]")[0]
    body = re.sub(r"\[(-?[0-9.]+), (-?[0-9.]+\])", move, body)  # [x, y] pairs
    body = re.sub(r"box = \[(-?[0-9.]+), (-?[0-9.]+), (-?[0-9.]+), ",
                  lambda m: f"box = [{float(m.group(1)) + dx!r}, {m.group(2)}, "
                            f"{float(m.group(3)) + dx!r}, ", body)
    body = body.replace("bounds = [-8.0, -6.0, 8.0, 6.0]",
                        f"bounds = [{-8.0 + dx!r}, -6.0, {8.0 + dx!r}, 6.0]")
    return body + "[planner]" + text.split("[planner]")[1]


def test_a_scenario_far_from_the_origin_runs_like_the_original(run_cli, scenario_file, workdir,
                                                              base_toml):
    near = scenario_file(("iterations = 1000", "iterations = 30"), name="near.toml")
    far = scenario_file(text=far_away((workdir / near).read_text(), 1e8), name="far.toml")
    moved = scenario_file_module.load(workdir / far)
    assert moved.start == (1e8 - 6.0, 0.0) and moved.bounds[0] == 1e8 - 8.0
    for name in (near, far):
        status, _, err = run_cli("run", name, "--out", name + ".out", "--quiet")
        assert (status, without_notes(err)) == (0, "")
    a, b = (json.loads((workdir / f"{n}.out" / "tracking.json").read_text()) for n in (near, far))
    assert b["duration_s"] == pytest.approx(a["duration_s"], rel=1e-6)
    assert b["max_error_m"] <= 1e-3
    pa, pb = (json.loads((workdir / f"{n}.out" / "plan.json").read_text()) for n in (near, far))
    assert pb["objective"] == pytest.approx(pa["objective"], abs=1e-9)


@pytest.mark.parametrize("edits", [
    [("max_velocity = [1.0, 1.0]", "max_velocity = [1e6, 1e6]"),
     ("max_acceleration = [2.0, 2.0]", "max_acceleration = [1e6, 1e6]"),
     ("max_jerk = [10.0, 10.0]", "max_jerk = [1e6, 1e6]")],
    [("region = [[-1.0, -4.0], [3.0, -4.0], [3.0, 4.0], [-1.0, 4.0]]",
      "region = [[-1.0, -4.0], [3.0, -4.0], [3.0, 4.0], [-1.0, 4.0], "
      "[-1.00000005, 3.99999995]]")],
], ids=["limits-1e6", "edge-5e-8-m"])
def test_extreme_but_valid_input_runs(run_cli, scenario_file, edits):
    name = scenario_file(("iterations = 1000", "iterations = 20"), *edits)
    status, out, err = run_cli("run", name, "--out", "out", "--quiet")
    assert (status, without_notes(err)) == (0, ""), err
    assert out.startswith("base: J = ")


@pytest.mark.parametrize("edits, limit, seconds", [
    ([("max_jerk = [10.0, 10.0]", "max_jerk = [1e-7, 1e-7]")], "robot.max_jerk", "1473.612599"),
    ([("max_acceleration = [2.0, 2.0]", "max_acceleration = [1e-4, 1e-4]")],
     "robot.max_acceleration", "632.455532"),
    ([("max_velocity = [1.0, 1.0]", "max_velocity = [0.01, 0.01]")], "robot.max_velocity",
     "1000"),
])
def test_a_run_too_long_names_the_limit_that_binds(run_cli, scenario_file, edits, limit,
                                                   seconds):
    status, out, err = run_cli("run", scenario_file(*edits), "--out", "out", "--quiet")
    assert (status, out) == (2, "")
    assert err == (f"trajectory lasts at least {seconds} s: longer than the 600 s cap on "
                   f"simulated time; raise {limit} or use a smaller map\n")


# --- bounded work and memory (issue 14 items 3 and 4) ------------------------------------------

def test_planning_beyond_the_work_cap_is_refused_before_anything_runs(run_cli, scenario_file):
    name = scenario_file(("waypoints = 40", "waypoints = 1000"),
                         ("rollouts = 100", "rollouts = 2000"))
    message = ("s.toml: planner work iterations x (rollouts + 1) x waypoints x (observers + "
               "goals) = {} over {} plans exceeds the hard cap 1e+10 (about 5 minutes); lower "
               "planner.iterations, planner.rollouts or planner.waypoints\n")
    work = 1000 * 2001 * 1000
    # Both plan the baselines too: plan to compare with them (docs/method.md section 8).
    for command, plans, total in (("plan", 3, work * (5 + 4 + 4)), ("run", 3, work * (5 + 4 + 4))):
        status, out, err = run_cli(command, name, "--out", "out")
        assert (status, out, err) == (2, "", message.format(f"{total:.3g}", plans))


def test_live_beliefs_beyond_the_review_cap_are_thinned(run_cli, workdir, monkeypatch):
    """With observers x goals x steps past the cap the beliefs are recorded and drawn at
    evenly spaced steps (the first and the last kept); the robot keeps every step."""
    from test_recording import read_recording

    from dubious_sim import pipeline
    from dubious_sim.commands import common

    monkeypatch.setattr(common, "MAX_REVIEW_VALUES", 6000)  # where review_steps reads it
    status, _, err = run_cli("run", "fig4-decoy", "--iterations", "20", "--out", "r", "--quiet")
    assert (status, without_notes(err)) == (0, "")
    content = read_recording(workdir / "r" / "recording.rrd")
    robot = content["world/robot"]["sim_time"]["times"]
    series = content["belief/green/00-G1"]["sim_time"]["times"]
    steps = pipeline.review_steps(len(robot), 2, 3)
    thinned = np.asarray(robot)[steps]
    assert len(steps) <= 6000 // 6 + 1 < len(robot)
    assert thinned[0] == robot[0] and thinned[-1] == robot[-1]
    # From the observer's first sight on (a belief, once held, is held to the end): a suffix of
    # the thinned steps.
    assert 0 < len(series) <= len(steps)
    np.testing.assert_array_equal(series, thinned[len(thinned) - len(series):])


def test_review_steps_keep_every_step_within_the_cap():
    from dubious_sim import pipeline

    assert len(pipeline.review_steps(300_001, 2, 3)) == 300_001  # 600 s, fig4's observers
    thinned = pipeline.review_steps(300_001, 64, 64)
    assert len(thinned) * 64 * 64 <= pipeline.MAX_REVIEW_VALUES + 64 * 64
    assert thinned[0] == 0 and thinned[-1] == 300_000


def test_a_nearly_flat_obstacle_piece_builds_without_qhull_noise(capfd) -> None:
    """MuJoCo's mesh compiler let Qhull print a 6-line precision warning to fd 2 for a sliver
    piece of a non-convex obstacle; the run succeeded, the noise stayed on stderr."""
    from conftest import BASE_TOML

    from dubious_sim.execution import tracking

    sliver = "[[-2.0, 1.0], [2.0, 1.0], [2.0, 2.0], [0.0, 1.000000001], [-2.0, 2.0]]"
    text = BASE_TOML.replace("[planner]\n", f'[[obstacles]]\nname = "w"\npolygon = {sliver}\n\n'
                             "[planner]\n")
    capfd.readouterr()
    model = tracking.build_model(scenario_file.loads(text, label="s.toml"))
    assert model.ngeom > 0
    out, err = capfd.readouterr()
    assert (out, err) == ("", "")
