"""The command line end to end (SPEC 10): scenarios, validate, evaluate, plan, help."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from dubious_sim import cli
from dubious_sim.world import scenario_file

COMMANDS = ["scenarios", "validate", "evaluate", "plan", "run", "reproduce", "bench"]


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    status = cli.main(list(argv))
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_scenarios_lists_every_shipped_id(capsys):
    status, out, _ = run_cli(capsys, "scenarios")
    assert status == 0
    assert [line.split()[0] for line in out.splitlines()] == scenario_file.shipped_ids()
    assert len(scenario_file.shipped_ids()) == 10


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help(command, capsys):
    with pytest.raises(SystemExit) as stop:
        cli.main([command, "--help"])
    assert stop.value.code == 0
    assert "usage: dubious-sim" in capsys.readouterr().out


def test_validate_by_id_and_by_path(capsys, tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(scenario_file.shipped_text("fig3a"))
    for source in ("fig3a", str(path)):
        status, out, err = run_cli(capsys, "validate", source)
        assert (status, err) == (0, "")
        assert out.startswith(f"{source}: ok (3 goals, 1 observer, strategy decoy)")


def test_evaluate_prints_the_spec_12_fixture(capsys, tmp_path):
    line = [[-6 + 10 * j / 39, -4 * j / 39] for j in range(40)]
    path = tmp_path / "line.json"
    path.write_text(json.dumps(line))
    status, out, err = run_cli(capsys, "evaluate", "fig3a", "--waypoints", str(path))
    assert (status, err) == (0, "")
    report = json.loads(out)
    assert set(report) == {"scenario", "objective", "observers", "beliefs"}
    green = report["observers"][0]
    assert green["visible_steps"] == 22
    assert green["legibility"] == pytest.approx(0.384931, abs=1e-6)
    assert green["illeg_decoy"] == pytest.approx(0.268271, abs=1e-6)
    assert green["illeg_ambiguous"] == pytest.approx(0.948402, abs=1e-6)
    assert len(report["beliefs"]["green"]) == 40


def test_plan_writes_plan_json_and_evaluate_reads_it_back(capsys, tmp_path):
    out = tmp_path / "p"
    status, stdout, err = run_cli(capsys, "plan", "fig4-decoy", "--out", str(out),
                                  "--iterations", "200", "--seed", "3")
    assert (status, err) == (0, "")
    assert sorted(p.name for p in out.iterdir()) == [".dubious-sim", "plan.json"]
    manifest = json.loads((out / ".dubious-sim").read_text())  # what --force may replace
    assert manifest["files"] == {"plan.json": {
        "size": (out / "plan.json").stat().st_size,
        "sha256": hashlib.sha256((out / "plan.json").read_bytes()).hexdigest()}}
    record = json.loads((out / "plan.json").read_text())
    for key in ("scenario", "settings", "seed", "elapsed_s", "waypoints", "objective",
                "strategy", "observers", "beliefs"):
        assert key in record
    assert record["seed"] == 3 and record["settings"]["iterations"] == 200
    assert len(record["waypoints"]) == 40
    assert {o["name"] for o in record["observers"]} == {"green", "red"}
    assert set(record["observers"][0]) == {
        "name", "motive", "visible_steps", "legibility", "illegibility", "illeg_decoy",
        "illeg_ambiguous", "first_correct_step"}
    status, stdout, err = run_cli(capsys, "evaluate", "fig4-decoy", "--waypoints",
                                  str(out / "plan.json"))
    assert status == 0
    again = json.loads(stdout)
    assert again["objective"] == pytest.approx(record["objective"], abs=1e-12)
    assert again["beliefs"] == record["beliefs"]


def test_plan_is_deterministic_and_refuses_to_overwrite(capsys, tmp_path):
    args = ["plan", "fig3a", "--iterations", "100"]
    run_cli(capsys, *args, "--out", str(tmp_path / "a"))
    run_cli(capsys, *args, "--out", str(tmp_path / "b"))
    a = json.loads((tmp_path / "a" / "plan.json").read_text())
    b = json.loads((tmp_path / "b" / "plan.json").read_text())
    del a["elapsed_s"], b["elapsed_s"]  # wall time: the one field that may differ
    assert a == b
    before = (tmp_path / "a" / "plan.json").read_bytes()
    status, _, err = run_cli(capsys, *args, "--out", str(tmp_path / "a"))
    assert status == 2
    assert err == f"{tmp_path / 'a'}: already exists; choose another --out or pass --force " \
                  "to replace it\n"
    assert (tmp_path / "a" / "plan.json").read_bytes() == before
    status, _, _ = run_cli(capsys, *args, "--out", str(tmp_path / "a"), "--force",
                           "--seed", "5")
    assert status == 0
    assert json.loads((tmp_path / "a" / "plan.json").read_text())["seed"] == 5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b"]


def test_plan_auto_reports_the_winner(capsys, tmp_path):
    status, _, _ = run_cli(capsys, "plan", "fig3b-decoy", "--strategy", "auto",
                           "--iterations", "100", "--out", str(tmp_path / "auto"))
    assert status == 0
    record = json.loads((tmp_path / "auto" / "plan.json").read_text())
    assert record["requested_strategy"] == "auto"
    best = max(record["candidates"], key=lambda c: c["objective"])
    assert (record["strategy"], record["decoy_goal"]) == (best["strategy"], best["decoy_goal"])


def test_console_script_runs_without_a_traceback():
    done = subprocess.run([sys.executable, "-m", "dubious_sim.cli", "validate", "nope"],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert done.stderr.startswith("nope: no such file or shipped scenario (shipped: fig1-decoy")


def test_progress_bar_only_on_a_terminal(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert cli.main(["plan", "fig3a", "--iterations", "100", "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert "[" + "#" * 30 + "] 100/100 STOMP on fig3a" in err and "50/100" in err
    assert err.endswith("\r\033[K")  # the bar is wiped before the result line
    assert cli.main(["plan", "fig3a", "--iterations", "100", "--out", str(tmp_path / "b"),
                     "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_the_api_example_script_runs():
    root = Path(__file__).resolve().parents[1]
    done = subprocess.run([sys.executable, str(root / "scripts" / "api_example.py"), "fig3a",
                           "--iterations", "50"], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("dubious   J = ") and lines[1].startswith("straight  J = 0.385")
    assert "tracked with max error" in lines[2]


def test_an_engine_error_with_many_lines_is_printed_as_one(capsys, monkeypatch):
    from dubious_sim import pipeline
    from dubious_sim.errors import TimingError

    def fail(args):
        raise TimingError("segment 3 (waypoint 3 -> 4): ruckig refused:\n  input dump\n  more\n")

    monkeypatch.setitem(pipeline.COMMANDS, "validate", fail)
    assert cli.main(["validate", "fig3a"]) == 1
    assert capsys.readouterr().err == \
        "segment 3 (waypoint 3 -> 4): ruckig refused:; input dump; more\n"


def test_auto_scores_illeg_decoy_against_the_decoy_it_chose(capsys, tmp_path):
    out = tmp_path / "auto"
    assert cli.main(["plan", "fig3b-decoy", "--strategy", "auto", "--iterations", "60",
                     "--out", str(out)]) == 0
    record = json.loads((out / "plan.json").read_text())
    s = scenario_file.load("fig3b-decoy")
    assert record["decoy_goal"] == "G2" != s.decoy_goal  # auto chose another decoy
    import dataclasses

    import numpy as np

    from dubious_sim.observers import scores
    chosen = dataclasses.replace(s, decoy_goal=record["decoy_goal"])
    e = scores.evaluate(chosen, np.array(record["waypoints"]))
    assert [o["illeg_decoy"] for o in record["observers"]] == pytest.approx(
        e.scores.illeg_decoy.tolist(), abs=1e-12)


@pytest.mark.parametrize("args, message", [
    (["--iterations", "5"], "dubious-sim bench: --iterations applies only with --scale (the "
     "benchmark uses the scenario's own; see dubious-sim bench --help)"),
    (["--scale", "--repeats", "2"], "dubious-sim bench: --repeats and --scenario do not apply "
     "with --scale (see dubious-sim bench --help)"),
])
def test_bench_refuses_options_it_would_ignore(capsys, args, message):
    assert cli.main(["bench", *args]) == 2
    assert capsys.readouterr().err == message + "\n"


def test_reproduce_writes_the_table_and_one_figure_per_scenario(capsys, tmp_path):
    from dubious_sim.experiments import reproduction

    out = tmp_path / "rep"
    status, stdout, err = run_cli(capsys, "reproduce", "--out", str(out), "--quiet")
    assert (status, err) == (0, "")
    assert stdout.startswith(f"{out / 'table.md'}: 14 of 15 of the paper's claims hold\n")
    names = {p.name for p in out.iterdir()}
    assert names == {".dubious-sim", "table.md", "table.json", "over-optimisation.png",
                     *(f"{s}.png" for s in reproduction.SCENARIOS)}
