"""The Python API (issue 13 item 11): typed options in, typed results out, no printing."""

from __future__ import annotations

import ast
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from dubious_sim import outputs, pipeline
from dubious_sim.errors import InputError
from dubious_sim.execution.tracking import TrackingSummary
from dubious_sim.world import scenario_file


@pytest.fixture(scope="module")
def ran(tmp_path_factory) -> tuple[pipeline.RunResult, list[pipeline.Progress], str]:
    out = tmp_path_factory.mktemp("api") / "r"
    events: list[pipeline.Progress] = []
    result = pipeline.run("fig3a", pipeline.RunOptions(out=out, iterations=200, seed=2),
                          progress=events.append)
    return result, events, str(out)


def test_run_is_one_call_with_a_typed_result(ran):
    result, _, out = ran
    assert result.out == Path(out)
    assert [p.name for p in result.files] == ["plan.json", "trajectory.csv", "tracking.json",
                                              "recording.rrd", "figure.png"]
    assert all(p.is_file() for p in result.files)
    assert isinstance(result.tracking, TrackingSummary)
    assert result.tracking.duration_s == result.trajectory.duration
    assert result.tracking.max_error_m == float(result.log.error.max())
    record = json.loads((result.out / "plan.json").read_text())
    assert record == json.loads(outputs.plan_json(result.record))
    assert record["seed"] == 2 and record["settings"]["iterations"] == 200
    assert record["objective"] == result.record.objective
    np.testing.assert_array_equal(result.record.waypoints, result.plan.waypoints)
    assert set(result.baselines) == {"straight", "max-legible", "max-decoy"}
    tracking = json.loads((result.out / "tracking.json").read_text())
    assert tracking == json.loads(outputs.tracking_json(result.tracking))


def test_records_are_frozen(ran):
    result = ran[0]
    for record in (result, result.record, result.tracking):
        with pytest.raises(dataclasses.FrozenInstanceError):
            record.out = None


def test_progress_reaches_the_callback_in_this_process_in_order(ran):
    _, events, _ = ran
    stages = [e.stage for e in events]
    stomp = "STOMP on fig3a (a helper process; the baselines follow)"
    firsts = list(dict.fromkeys(stages))
    assert firsts == [stomp, "timing with ruckig and simulating in MuJoCo",
                      "waiting for the baselines", "writing results", "recording"]
    counted = [e for e in events if e.stage == stomp and e.total]
    assert [e.done for e in counted] == list(range(4, 201, 4))  # every 2 %, the last included
    assert all(e.total == 200 for e in counted)


def test_plan_writes_plan_json_and_returns_its_record(tmp_path, capsys):
    result = pipeline.plan("fig4-decoy", pipeline.PlanOptions(out=tmp_path / "p", iterations=50,
                                                              strategy="ambiguous"))
    assert result.files == (tmp_path / "p" / "plan.json",)
    assert json.loads(result.files[0].read_text()) == json.loads(outputs.plan_json(result.record))
    assert result.record.strategy == result.record.requested_strategy == "ambiguous"
    assert capsys.readouterr() == ("", "")  # the API prints nothing


def test_a_scenario_record_and_the_method_option(tmp_path):
    s = scenario_file.load("fig3a")
    result = pipeline.plan(s, pipeline.PlanOptions(out=tmp_path / "p", iterations=20,
                                                   method="dubious"))
    assert result.record.settings.method == "dubious"
    assert result.scenario.planner.iterations == 20 and s.planner.iterations == 1000


def test_the_default_folder_is_under_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = pipeline.plan("fig3a", pipeline.PlanOptions(iterations=5))
    assert result.out == Path("runs/fig3a-plan") and result.files[0].is_file()


@pytest.mark.parametrize("options, message", [
    (dict(seed=-1), "PlanOptions.seed = -1: must be >= 0"),
    (dict(iterations=0), "PlanOptions.iterations = 0: must be >= 1"),
    (dict(iterations=2.5), "PlanOptions.iterations = 2.5: expected an integer"),
    (dict(strategy="sneaky"), "PlanOptions.strategy = 'sneaky': expected one of decoy, "
     "ambiguous, auto"),
    (dict(method="magic"), "PlanOptions.method = 'magic': expected one of dubious, direct"),
])
def test_bad_options_are_refused_up_front(options, message):
    with pytest.raises(InputError) as caught:
        pipeline.PlanOptions(**options)
    assert str(caught.value) == message
    with pytest.raises(InputError, match=r"^RunOptions"):
        pipeline.RunOptions(**options)


def test_evaluate_returns_the_report_and_warns_about_another_scenario(tmp_path):
    plan = pipeline.plan("fig4-decoy", pipeline.PlanOptions(out=tmp_path / "p", iterations=20))
    same = pipeline.evaluate("fig4-decoy", plan.files[0])
    assert same.warnings == ()
    assert same.report["objective"] == plan.record.objective
    other = pipeline.evaluate("fig4-ambiguous", plan.files[0])
    assert other.warnings == (f"{plan.files[0]}: warning: planned for scenario 'fig4-decoy'; "
                              "scored against 'fig4-ambiguous'",)
    array = pipeline.evaluate("fig4-decoy", plan.record.waypoints)
    assert array.report == same.report and array.warnings == ()


def test_shipped_text_is_a_template(tmp_path):
    text = pipeline.shipped_text("fig4-decoy")
    assert text == scenario_file.shipped_text("fig4-decoy")
    (tmp_path / "mine.toml").write_text(text)
    assert scenario_file.load(tmp_path / "mine.toml") == scenario_file.load("fig4-decoy")
    with pytest.raises(InputError, match=r"^nope: no shipped scenario of that id \(shipped: "):
        pipeline.shipped_text("nope")


@pytest.mark.parametrize("path", [Path(pipeline.__file__), *sorted(
    (Path(pipeline.__file__).parent / "commands").glob("*.py"))], ids=lambda p: p.name)
def test_pipeline_prints_nothing_and_knows_no_argparse(path):
    tree = ast.parse(path.read_text())
    names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import | ast.ImportFrom)
                for a in n.names} | {n.module for n in ast.walk(tree)
                                     if isinstance(n, ast.ImportFrom)}
    assert "print" not in names and "argparse" not in imported and "sys" not in imported


@pytest.mark.parametrize("path, message", [
    (np.zeros((40, 3)), "waypoints: shape (40, 3); expected (N, 2) with 3 <= N <= 1000"),
    (np.array([[-6.0, 0.0], [np.nan, 0.0], [4.0, -4.0]]),
     "waypoints: waypoints[1] = [nan, 0.0]: expected [x, y] with finite numbers"),
    (np.array([[-6.0, 0.0], [0.0, 9.0], [4.0, -4.0]]),
     "waypoints: waypoints[1] = [0, 9]: must lie inside the bounds [-8.0, -6.0, 8.0, 6.0]"),
    (np.array([[-5.0, 0.0], [0.0, 0.0], [4.0, -4.0]]),
     "waypoints: waypoints[0] = [-5, 0]: must equal the start [-6, 0]"),
])
def test_evaluate_checks_an_array_as_it_checks_a_file(path, message):
    with pytest.raises(InputError) as caught:
        pipeline.evaluate("fig4-decoy", path)
    assert str(caught.value) == message
