"""`run --replan SECONDS`, `--live`, and the schedule through the command line (docs/method.md
section 10, docs/formats.md sections 1, 4 and 5): the closed loop's files, and bad input in one
line, exit status 2, nothing written."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from stderr_notes import without_notes

from dubious_sim import cli
from dubious_sim.world import scenario_file


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    status = cli.main(list(argv))
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def edited(tmp_path: Path, scenario_id: str, replace: tuple[str, str]) -> Path:
    text = scenario_file.shipped_text(scenario_id)
    assert replace[0] in text
    path = tmp_path / f"{scenario_id}-edited.toml"
    path.write_text(text.replace(*replace))
    return path


@pytest.mark.slow
def test_run_replan_writes_a_closed_loop(capsys, tmp_path, monkeypatch):
    from dubious_sim.review import figures
    from dubious_sim.review.palette import EXECUTED

    drawn: dict = {}
    plan_figure = figures.plan_figure

    def spy(scenario, paths, *args, **kwargs):
        drawn.update(paths)
        return plan_figure(scenario, paths, *args, **kwargs)

    monkeypatch.setattr(figures, "plan_figure", spy)
    out = tmp_path / "loop"
    status, stdout, err = run_cli(capsys, "run", "patrol-guard", "--replan", "1",
                                  "--iterations", "100", "--out", str(out), "--quiet")
    # The figure draws what the robot drove beside the plan made at t = 0.
    executed = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)[:, 7:9]
    np.testing.assert_allclose(drawn[EXECUTED], executed[::10], atol=1e-9)
    assert not np.array_equal(drawn["dubious"][-2], drawn[EXECUTED][-2])
    assert (status, without_notes(err)) == (0, "")
    tracking = json.loads((out / "tracking.json").read_text())
    assert tracking["replans"] == 13
    assert set(tracking["replan_ms"]) == {"median", "max"}
    assert 0 < tracking["replan_ms"]["median"] <= tracking["replan_ms"]["max"]
    assert tracking["contacts"] == 0
    assert "closed loop: 13 replans (median " in stdout
    assert {p.name for p in out.iterdir()} == {".dubious-sim", "plan.json", "trajectory.csv",
                                              "tracking.json", "recording.rrd", "figure.png"}


@pytest.mark.slow
def test_an_open_loop_reports_no_replans(capsys, tmp_path):
    out = tmp_path / "open"
    status, stdout, err = run_cli(capsys, "run", "ally-alongside", "--iterations", "100",
                                  "--out", str(out), "--quiet")
    assert (status, without_notes(err)) == (0, "")
    tracking = json.loads((out / "tracking.json").read_text())
    assert (tracking["replans"], tracking["replan_ms"]) == (0, None)
    assert "closed loop" not in stdout


@pytest.mark.parametrize(("argv", "message"), [
    (("patrol-guard", "--replan", "0.1"),
     "--replan = 0.1: must be at least one waypoint step, task.duration / (planner.waypoints "
     "- 1) = 0.370271 s"),
    (("fig4-decoy", "--replan", "1"),
     "--replan = 1: scenario fig4-decoy has no moving observer: the closed loop replans on the "
     "schedule of moving observers (docs/method.md section 10); with none, run it open loop"),
    (("patrol-guard", "--replan", "0"),
     "dubious-sim run: argument --replan: 0: expected a finite number of seconds > 0 (see "
     "dubious-sim run --help)"),
    (("patrol-guard", "--replan", "soon"),
     "dubious-sim run: argument --replan: 'soon': expected a number of seconds (see "
     "dubious-sim run --help)"),
    (("patrol-guard", "--live", "localhost:9876"),
     "--live 'localhost:9876': expected a Rerun viewer's address, rerun+http://HOST:PORT/proxy "
     "(or --live alone to spawn a viewer)"),
], ids=["shorter-than-a-step", "nothing-moves", "zero", "not-a-number", "bad-viewer"])
def test_bad_replan_and_live_values_fail_in_one_line(capsys, tmp_path, argv, message):
    out = tmp_path / "never"
    status, stdout, err = run_cli(capsys, "run", *argv, "--out", str(out), "--quiet")
    assert (status, stdout, err) == (2, "", message + "\n")
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_a_replan_period_in_the_file_is_checked_against_the_defaulted_duration(capsys,
                                                                             tmp_path):
    """The parser cannot check task.replan_period without task.duration; the run does, once
    the duration's default is known, and names the file's field."""
    path = edited(tmp_path, "patrol-guard", ('observer_knowledge = "current"\n',
                                             'observer_knowledge = "current"\n'
                                             'replan_period = 0.2\n'))
    out = tmp_path / "never"
    status, stdout, err = run_cli(capsys, "run", str(path), "--out", str(out), "--quiet")
    assert status == 2 and stdout == ""
    assert err == (f"{path}: task.replan_period = 0.2: must be at least one waypoint step, "
                   "task.duration / (planner.waypoints - 1) = 0.370271 s\n")
    assert not out.exists()


@pytest.mark.parametrize("command", ["plan", "run", "evaluate"])
def test_a_duration_too_short_for_the_limits_fails_naming_task_duration(capsys, tmp_path,
                                                                      command):
    path = edited(tmp_path, "ally-alongside", ('observer_knowledge = "current"\n',
                                               'observer_knowledge = "current"\n'
                                               'duration = 6.0\n'))
    extra = ("--waypoints", str(path)) if command == "evaluate" else (
        "--out", str(tmp_path / "never"), "--quiet")
    status, stdout, err = run_cli(capsys, command, str(path), *extra)
    assert (status, stdout) == (2, "")
    assert err == (f"{path}: task.duration = 6: too short for the robot's limits: the initial "
                   "path alone takes 11.11 s at its fastest; expected at least that (without "
                   "task.duration: 1.3 x that)\n")
    assert not (tmp_path / "never").exists()


def test_evaluate_scores_a_path_on_the_schedule_of_a_moving_world(capsys, tmp_path):
    plan_out = tmp_path / "p"
    assert run_cli(capsys, "plan", "ally-alongside", "--iterations", "50", "--out",
                   str(plan_out), "--quiet")[0] == 0
    status, stdout, err = run_cli(capsys, "evaluate", "ally-alongside", "--waypoints",
                                  str(plan_out / "plan.json"))
    assert (status, without_notes(err)) == (0, "")
    planned = json.loads((plan_out / "plan.json").read_text())
    assert json.loads(stdout)["objective"] == planned["objective"]
