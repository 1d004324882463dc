"""The command line end to end (docs/formats.md): scenarios, validate, evaluate, plan, help."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from dubious_sim import cli
from dubious_sim.world import scenario_file

COMMANDS = ["scenarios", "validate", "evaluate", "plan", "run", "reproduce", "bench", "convert",
            "dpp", "video", "episodes", "generate", "sweep"]


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    status = cli.main(list(argv))
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_scenarios_lists_every_shipped_id(capsys):
    status, out, _ = run_cli(capsys, "scenarios")
    assert status == 0
    assert [line.split()[0] for line in out.splitlines()] == scenario_file.shipped_ids()
    # The paper's ten, three world scenarios, the direct planner's default demo, four with
    # moving observers (a walking, an escorting, a sweeping and a reactive guard) and one with
    # a team.
    assert len(scenario_file.shipped_ids()) == 19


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
    assert list(report) == ["scenario", "objective", "objectives", "length_ratio",
                            "extra_length_m", "observers", "beliefs"]
    assert report["objectives"]["J"] == report["objective"]
    assert report["length_ratio"] == pytest.approx(1.0) and report["extra_length_m"] == \
        pytest.approx(0.0, abs=1e-12)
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
    assert status == 0
    # 200 iterations leave DUBIOUS's J_decoy (0.600) below max-legible's (0.607): one note.
    comparison = json.loads((out / "plan.json").read_text())["comparison"]
    assert comparison["below"] == ["max-legible"]
    assert err == ("fig4-decoy: note: the dubious plan's J_decoy "
                   f"{comparison['objective']:.3f} is below that of max-legible "
                   f"{comparison['others']['max-legible']:.3f} (plan.json: comparison)\n")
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
    assert list(record["observers"][0]) == [
        "name", "motive", "model", "visible_steps", "legibility", "illegibility", "illeg_decoy",
        "illeg_ambiguous", "first_correct_step", "final_belief", "final_entropy",
        "truthful_fraction", "last_deceptive_step"]
    assert record["method"] == "dubious" and record["direct"] is None
    assert set(record["comparison"]["others"]) == {"straight", "max-legible", "max-decoy"}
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


@pytest.mark.slow
def test_console_script_runs_without_a_traceback():
    done = subprocess.run([sys.executable, "-m", "dubious_sim.cli", "validate", "nope"],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert done.stderr.startswith("nope: no such file or shipped scenario (shipped: "
                                  "ally-alongside, decoy-fork, fig1-decoy")


def test_progress_bar_only_on_a_terminal(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert cli.main(["plan", "fig3a", "--iterations", "100", "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert "[" + "#" * 30 + "] 100/100 STOMP on fig3a" in err and "50/100" in err
    # The bar is wiped before the result line; notes on stderr (here: 100 iterations leave the
    # plan's J_decoy below the straight line's) follow it, each on a line of its own.
    after = err.rsplit("\r\033[K", 1)[1]
    assert after == "" or all(line.startswith("fig3a: note: ")
                              for line in after.splitlines())
    assert cli.main(["plan", "fig3a", "--iterations", "100", "--out", str(tmp_path / "b"),
                     "--quiet"]) == 0
    assert "\r" not in capsys.readouterr().err  # no bar; the notes stay


@pytest.mark.slow
def test_the_api_example_script_runs(tmp_path):
    root = Path(__file__).resolve().parents[1]
    done = subprocess.run([sys.executable, str(root / "scripts" / "api_example.py"), "fig3a",
                           "--iterations", "50", "--out", str(tmp_path / "r")],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == (f"wrote plan.json, trajectory.csv, tracking.json, recording.rrd, "
                        f"figure.png to {tmp_path / 'r'}")
    assert lines[1].startswith("dubious   J = ") and lines[2].startswith("straight  J = 0.385")
    assert "tracked with max error" in lines[3]
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == [
        ".dubious-sim", "figure.png", "plan.json", "recording.rrd", "tracking.json",
        "trajectory.csv"]


def test_an_engine_error_with_many_lines_is_printed_as_one(capsys, monkeypatch):
    from dubious_sim.errors import TimingError

    def fail(args, bar):
        raise TimingError("segment 3 (waypoint 3 -> 4): ruckig refused:\n  input dump\n  more\n")

    monkeypatch.setitem(cli.COMMANDS, "validate", fail)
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
    (["--scale", "--repeats", "2"], "dubious-sim bench: --repeats, --scenario and --method do "
     "not apply with --scale (see dubious-sim bench --help)"),
    (["--scale", "--method", "direct"], "dubious-sim bench: --repeats, --scenario and --method "
     "do not apply with --scale (see dubious-sim bench --help)"),
    (["--method", "cem"], "dubious-sim bench: argument --method: 'cem': expected one of "
     "dubious, direct (see dubious-sim bench --help)"),
    (["--world", "--method", "direct"], "dubious-sim bench: --world takes only --repeats (see "
     "dubious-sim bench --help)"),
    (["--stomp", "--scale"], "dubious-sim bench: --stomp takes only --repeats (see dubious-sim "
     "bench --help)"),
    (["--sweep", "--visibility"], "dubious-sim bench: argument --visibility: not allowed with "
     "argument --sweep (see dubious-sim bench --help)"),
])
def test_bench_refuses_options_it_would_ignore(capsys, args, message):
    assert cli.main(["bench", *args]) == 2
    assert capsys.readouterr().err == message + "\n"


@pytest.mark.parametrize("iterations, message", [
    (100000, "planner work iterations x (rollouts + 1) x waypoints x (observers + goals) = "
             "1.14e+10 over 7 plans exceeds the hard cap 1e+10"),
    (30000, "bench work 1.26e+11 (the planner work of dubious and direct x (3 x 7 repeats + 4) "
            "plans) exceeds the hard cap 4e+10 (about 20 minutes); lower --repeats"),
])
def test_bench_on_a_scenario_past_the_work_caps_exits_2_at_once(tmp_path, capsys, iterations,
                                                                 message):
    """A scenario's plans are counted as `plan` counts them, and all the benchmark's plans
    together, before any is made (it planned them all, for hours)."""
    text = scenario_file.shipped_text("fig4-decoy").replace("iterations = 1000",
                                                             f"iterations = {iterations}")
    f = tmp_path / "big.toml"
    f.write_text(text)
    assert cli.main(["bench", "--scenario", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{f}: ") and message in err and err.count("\n") == 1


def test_bench_accepts_its_most_repeats_on_the_default_scenario():
    from dubious_sim.commands import bench

    s = scenario_file.load("fig4-decoy")
    bench.check_bench_work(s, "fig4-decoy.toml", ("dubious", "direct"), 20)  # raises if not


@pytest.mark.slow
def test_bench_on_a_moving_scenario(capsys):
    """Its observers' times reach the cost kernel's masks (a moving guard was exit 1)."""
    assert cli.main(["bench", "--scenario", "patrol-guard", "--repeats", "1",
                     "--method", "dubious"]) == 0
    assert "one full plan" in capsys.readouterr().out


def test_bench_times_the_visibility_stage(capsys):
    """`bench --visibility`: the masks of a planner's batch, one line per scene (its numbers
    are timings: only the shape of the report is checked)."""
    assert cli.main(["bench", "--visibility", "--repeats", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in lines] == [
        "masks, sensors  4040 points x 4 observers x 8 obstacles",
        "masks, regions  4040 points x 2 observers x 0 obstacles"]


@pytest.mark.slow
def test_reproduce_writes_the_table_and_one_figure_per_scenario(reproduced):
    from dubious_sim.experiments import reproduction

    status, stdout, err, out = reproduced
    assert (status, err) == (0, "")
    assert stdout.startswith(f"{out / 'table.md'}: 14 of 15 of the paper's claims hold\n")
    # The direct planner's, outcomes first (tests/test_reproduction_methods.py pins each).
    assert f"{out / 'table.md'}: 11 of 15 of the direct planner's claims hold\n" in stdout
    names = {p.name for p in out.iterdir()}
    assert names == {".dubious-sim", "table.md", "table.json", "over-optimisation.png",
                     *(f"{s}.png" for s in (*reproduction.SCENARIOS,
                                            *reproduction.WORLD_SCENARIOS))}


def test_version(capsys):
    import importlib.metadata

    with pytest.raises(SystemExit) as stop:
        cli.main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out == f"dubious-sim {importlib.metadata.version('dubious-sim')}\n"


def test_scenarios_show_prints_a_template_that_validates(capsys, tmp_path):
    status, out, err = run_cli(capsys, "scenarios", "--show", "fig4-decoy")
    assert (status, err) == (0, "")
    assert out == scenario_file.shipped_text("fig4-decoy")
    (tmp_path / "mine.toml").write_text(out)
    assert run_cli(capsys, "validate", str(tmp_path / "mine.toml"))[0] == 0


def test_scenarios_show_of_an_unknown_id_is_one_line(capsys):
    status, out, err = run_cli(capsys, "scenarios", "--show", "fig9")
    assert (status, out) == (2, "")
    assert err == f"fig9: no shipped scenario of that id (shipped: " \
                  f"{', '.join(scenario_file.shipped_ids())})\n"


def test_evaluate_warns_when_the_plan_belongs_to_another_scenario(capsys, tmp_path):
    out = tmp_path / "p"
    assert run_cli(capsys, "plan", "fig4-decoy", "--out", str(out), "--iterations", "20")[0] == 0
    status, stdout, err = run_cli(capsys, "evaluate", "fig4-ambiguous", "--waypoints",
                                  str(out / "plan.json"))
    assert status == 0
    assert err == (f"{out / 'plan.json'}: warning: planned for scenario 'fig4-decoy'; scored "
                   "against 'fig4-ambiguous'\n")
    assert json.loads(stdout)["scenario"] == "fig4-ambiguous"
    status, _, err = run_cli(capsys, "evaluate", "fig4-decoy", "--waypoints",
                             str(out / "plan.json"))
    assert (status, err) == (0, "")


def test_a_scenario_name_in_a_plan_json_is_shown_safely(capsys, tmp_path):
    record = {"scenario": "x\n" * 200, "waypoints": [[-6, 0], [-1, -2], [4, -4]]}
    (tmp_path / "p.json").write_text(json.dumps(record))
    status, _, err = run_cli(capsys, "evaluate", "fig4-decoy", "--waypoints",
                             str(tmp_path / "p.json"))
    assert status == 0 and err.count("\n") == 1 and len(err) < 200 + len(str(tmp_path))


def test_the_method_option_is_recorded(capsys, tmp_path):
    out = tmp_path / "p"
    assert run_cli(capsys, "plan", "fig3a", "--iterations", "5", "--method", "dubious",
                   "--out", str(out))[0] == 0
    assert json.loads((out / "plan.json").read_text())["settings"]["method"] == "dubious"


def test_the_progress_line_is_wiped_before_an_error(capsys, tmp_path, monkeypatch):
    """Issue 14: the error starts its own line instead of trailing a half-drawn bar."""
    text = scenario_file.shipped_text("fig3a").replace("max_velocity = [1.0, 1.0]",
                                                       "max_velocity = [0.01, 0.01]")
    (tmp_path / "slow.toml").write_text(text)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert cli.main(["run", str(tmp_path / "slow.toml"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err == ("\r\033[KSTOMP on fig3a (a helper process; the paths it is compared with "
                   "follow)\r\033[K"
                   "trajectory lasts at least 1000 s: longer than the 600 s cap on simulated "
                   "time; raise robot.max_velocity or use a smaller map\n")


@pytest.mark.parametrize("make", [
    lambda: ImportError("initialization failed"),  # pybind11: raised from the interrupt
    lambda: RuntimeError("engine gave up"),
])
def test_an_error_caused_by_ctrl_c_is_an_interruption(capsys, monkeypatch, make):
    def fail(args, bar):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise make() from exc

    monkeypatch.setitem(cli.COMMANDS, "validate", fail)
    assert cli.main(["validate", "fig3a"]) == 130
    assert capsys.readouterr().err == "dubious-sim: interrupted\n"


def test_a_swallowed_ctrl_c_is_still_an_interruption(capsys, monkeypatch):
    """An engine's C code may print the interrupt and raise an unrelated ImportError (numba
    does), or a callback may swallow it: the handler remembers that Ctrl-C came."""
    import os
    import signal

    def fail(args, bar):
        try:
            os.kill(os.getpid(), signal.SIGINT)
        except KeyboardInterrupt:
            pass
        raise ImportError("numba._devicearray failed to import")

    monkeypatch.setitem(cli.COMMANDS, "validate", fail)
    assert cli.main(["validate", "fig3a"]) == 130
    assert capsys.readouterr().err == "dubious-sim: interrupted\n"

    def swallow(args, bar):
        try:
            os.kill(os.getpid(), signal.SIGINT)
        except KeyboardInterrupt:
            pass
        return 0

    monkeypatch.setitem(cli.COMMANDS, "validate", swallow)
    assert cli.main(["validate", "fig3a"]) == 130


@pytest.mark.slow
def test_ctrl_c_at_any_moment_of_start_up_is_exit_130(tmp_path):
    """Real SIGINTs while `run` imports numba, MuJoCo, Rerun and matplotlib and forks its
    planner: always one line and exit 130 (or, if it was quicker, the finished result)."""
    import signal
    import time

    for k, delay in enumerate((0.3, 0.45, 0.6, 0.75, 0.9, 1.05, 1.2, 1.4, 1.7)):
        out = tmp_path / f"r{k}"
        proc = subprocess.Popen([sys.executable, "-m", "dubious_sim.cli", "run", "fig3a",
                                 "--quiet", "--iterations", "100", "--out", str(out)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
        if stdout.startswith("fig3a: J = "):  # it finished before the signal came
            assert sorted(p.name for p in out.iterdir())[0] == ".dubious-sim"
            continue
        assert (proc.returncode, stderr) == (130, "dubious-sim: interrupted\n"), delay
        assert not out.exists() and list(tmp_path.glob(f".r{k}.*")) == []


def test_an_error_line_is_cut_short(capsys, monkeypatch):
    def fail(args, bar):
        raise RuntimeError("x" * 5_000_000)

    monkeypatch.setitem(cli.COMMANDS, "validate", fail)
    assert cli.main(["validate", "fig3a"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("dubious-sim: internal error: RuntimeError: xxx")
    assert err.endswith("...\n")
    assert len(err) == cli.MAX_MESSAGE_CHARS + 1


@pytest.mark.slow
def test_the_measurement_scenarios_are_accepted_and_at_the_caps(tmp_path):
    """scripts/measure_run.py's scenarios: issue 14's 64 x 64 example, and one at the caps."""
    import importlib.util

    from dubious_sim import pipeline

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("measure_run", root / "scripts" /
                                                  "measure_run.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for name, text in (("stress", module.stress_toml()), ("largest", module.stress_toml(
            vertices=1000, waypoints=1000, rollouts=37, iterations=1000))):
        path = tmp_path / f"{name}.toml"
        path.write_text(text)
        s = scenario_file.load(path)
        assert (len(s.goals), len(s.observers)) == (64, 64)
        work, _ = pipeline.plan_work(s, baselines=True)
        assert work <= pipeline.MAX_PLAN_WORK
        if name == "largest":
            assert work > 0.9 * pipeline.MAX_PLAN_WORK


def test_ctrl_c_is_held_back_while_engines_load_and_delivered_after():
    """background.interrupts_deferred: a SIGINT inside the block interrupts right after it."""
    import os
    import signal

    from dubious_sim import background

    reached_the_end = False
    with pytest.raises(KeyboardInterrupt):
        with background.interrupts_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            reached_the_end = True  # an engine's import would finish here
    assert reached_the_end


@pytest.mark.slow
def test_bench_times_the_direct_planner(capsys):
    """Every line of the direct planner's benchmark is there (its numbers are timings, not
    checked)."""
    assert cli.main(["bench", "--repeats", "1", "--method", "direct", "--scenario",
                     "fig3a"]) == 0
    out = capsys.readouterr().out
    assert "direct plan       median" in out and "helper processes meanwhile" in out
    assert "search alone" in out and "existing alone" in out
    assert "result          J_decoy" in out and "one full plan" not in out
