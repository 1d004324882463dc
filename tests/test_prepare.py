"""The one prepare step: the schedule, the planner, the replan period checked once, for every
entry point (the Python API, the commands, the sweep's jobs); a sweep over every shipped
scenario."""

from __future__ import annotations

import dataclasses
import json

import pytest

from dubious_sim import pipeline
from dubious_sim.errors import InputError, ScenarioError
from dubious_sim.execution import prepare, schedule, timing
from dubious_sim.experiments import sweep, sweep_file
from dubious_sim.planning import planner
from dubious_sim.planning.direct_planner import DirectPlanner
from dubious_sim.planning.dubious_planner import DubiousPlanner
from dubious_sim.world import scenario_file


def test_a_moving_world_is_put_on_its_schedule_once():
    raw = scenario_file.load("patrol-guard")
    assert raw.duration is None and raw.waypoint_step is None and not raw.on_schedule
    ready = prepare.prepare(raw, label="patrol-guard.toml")
    s = ready.scenario
    line = planner.straight_line(s.start, s.goal_position, s.planner.waypoints)
    assert s.duration == pytest.approx(1.3 * timing.minimum_time(line, s.robot), rel=1e-12)
    assert s.on_schedule and s.waypoint_step == schedule.step(s) == s.duration / 39
    assert ready.problem.label == "patrol-guard.toml" and ready.replan_period is None
    assert isinstance(ready.planner, DubiousPlanner)
    assert pipeline.load("patrol-guard") == s  # the Python API prepares the same way


def test_a_still_world_is_unchanged_and_its_planner_chosen_by_name():
    raw = scenario_file.load("fig4-decoy")
    direct = dataclasses.replace(raw, planner=dataclasses.replace(raw.planner,
                                                                  method="direct"))
    ready = prepare.prepare(direct, label="fig4-decoy.toml")
    assert ready.scenario is direct and ready.scenario.waypoint_step is None
    assert isinstance(ready.planner, DirectPlanner)


@pytest.mark.parametrize(("lines", "message"), [
    ("duration = 39.0\nreplan_period = 0.5\n",
     "p.toml: task.replan_period = 0.5: must be at least one waypoint step, task.duration / "
     "(planner.waypoints - 1) = 1 s"),
    ("duration = 20.0\nreplan_period = 0.5\n",
     "p.toml: task.replan_period = 0.5: must be at least one waypoint step, task.duration / "
     "(planner.waypoints - 1) = 0.512821 s"),
])
def test_the_files_replan_period_is_checked_against_the_step(lines, message):
    text = scenario_file.shipped_text("patrol-guard").replace(
        'observer_knowledge = "current"\n', 'observer_knowledge = "current"\n' + lines)
    s = scenario_file.loads(text, label="p.toml")  # the file's own checks pass
    with pytest.raises(InputError) as info:
        prepare.prepare(s, label="p.toml")
    assert str(info.value) == message


def test_a_replan_period_without_a_moving_observer_is_refused_and_the_option_wins():
    s = dataclasses.replace(scenario_file.load("fig3a"), replan_period=1.0)
    with pytest.raises(InputError, match=r"^f\.toml: task\.replan_period = 1: scenario fig3a "
                                         r"has no moving observer"):
        prepare.prepare(s, label="f.toml")
    moving = scenario_file.load("patrol-guard")
    with pytest.raises(InputError, match=r"^--replan = 0\.0: must be a finite number"):
        prepare.prepare(moving, label="p.toml", replan=0.0)
    assert prepare.prepare(moving, label="p.toml", replan=2.0).replan_period == 2.0


def test_a_duration_too_short_is_the_projects_error():
    s = dataclasses.replace(scenario_file.load("patrol-guard"), duration=1.0)
    with pytest.raises(ScenarioError, match=r"^p\.toml: task\.duration = 1: too short"):
        prepare.prepare(s, label="p.toml")


def test_a_sweep_job_on_a_moving_scenario_is_planned_on_its_schedule(workdir):
    path = workdir / "sweep.toml"
    path.write_text('scenarios = ["patrol-guard"]\n[grid]\niterations = [3]\nrollouts = [6]\n')
    (job,) = sweep_file.load(path).jobs
    record = sweep.run_job(job)
    assert record["status"] == "ok", record["error"]
    assert len(record["waypoints"]) == 40


@pytest.mark.slow
def test_a_sweep_over_every_shipped_scenario_exits_0(workdir, run_cli):
    ids = scenario_file.shipped_ids()
    assert {"patrol-guard", "ally-alongside"} <= set(ids)  # the moving ones among them
    (workdir / "all.toml").write_text(
        "scenarios = [" + ", ".join(f'"{i}"' for i in ids) + "]\n"
        '[grid]\nmethod = ["dubious", "direct"]\niterations = [4]\nrollouts = [8]\n')
    status, _, err = run_cli("sweep", "all.toml", "--out", "swept", "--quiet")
    assert status == 0, err
    records = [json.loads(p.read_text()) for p in (workdir / "swept" / "jobs").glob("*.json")]
    assert len(records) == 2 * len(ids)
    assert [r["error"] for r in records if r["status"] != "ok"] == []
