"""`dubious-sim sweep`: the same rows on every backend (serial, 2 processes, a local Ray
instance), a sweep killed with SIGKILL and resumed gives the results of an uninterrupted one,
the summary's statistics, and bad input in one line with exit status 2."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from dubious_sim import cli, pipeline
from dubious_sim.errors import InputError
from dubious_sim.experiments import bounded_glob, generate, sweep, sweep_file, sweep_summary

SMALL_GRID = """
[grid]
method = ["dubious", "direct"]
seed = [0, 1]
iterations = [15]
rollouts = [20]
"""


def write_suite(folder: Path, count: int = 2, **options) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for g in generate.generate(generate.SuiteSettings(count=count, seed=7, **options)):
        (folder / f"{g.name}.toml").write_text(g.text, encoding="utf-8")


def write_sweep(folder: Path, body: str, name: str = "sweep.toml") -> Path:
    path = folder / name
    path.write_text(body, encoding="utf-8")
    return path


def rows(out: Path) -> list[dict[str, str]]:
    """results.csv without the one column that may differ between runs."""
    found = list(csv.DictReader(io.StringIO((out / "results.csv").read_text("utf-8"))))
    for r in found:
        del r["elapsed_s"]
    return found


@pytest.fixture
def small(workdir: Path) -> Path:
    """A sweep of 2 generated scenarios (one with an obstacle) x {dubious, direct} x 2 seeds,
    simulated, at tiny settings."""
    write_suite(workdir / "suite", count=1)
    write_suite(workdir / "world", count=1, obstacles=1)
    (workdir / "world" / "gen-7-0001.toml").rename(workdir / "world" / "w.toml")
    text = (workdir / "world" / "w.toml").read_text().replace('"gen-7-0001"', '"w-0001"')
    (workdir / "world" / "w.toml").write_text(text)
    return write_sweep(workdir, 'scenarios = ["suite/*.toml", "world/w.toml"]\n'
                       "simulate = true\n" + SMALL_GRID)


@pytest.mark.slow
def test_every_backend_gives_the_same_rows(small, workdir, run_cli):
    status, out, err = run_cli("sweep", small, "--out", "serial")
    assert status == 0, err
    assert out.startswith("serial/: 8 jobs (8 run), 0 failed; results.csv summary.md "
                          "summary.png")
    reference = rows(workdir / "serial")
    assert len(reference) == 8 and {r["status"] for r in reference} == {"ok"}
    assert {r["method"] for r in reference} == {"dubious", "direct"}
    assert all(r["executed_objective"] for r in reference)
    assert run_cli("sweep", small, "--out", "process", "--backend", "process",
                   "--workers", 2)[0] == 0
    assert rows(workdir / "process") == reference
    assert run_cli("sweep", small, "--out", "ray", "--backend", "ray", "--workers", 2)[0] == 0
    assert rows(workdir / "ray") == reference
    for name in ("serial", "process", "ray"):
        folder = workdir / name
        ids = sorted(p.stem for p in (folder / "jobs").glob("*.json"))
        assert ids == sorted(r["job"] for r in reference)
        assert (folder / "summary.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert "## Against DUBIOUS" in (folder / "summary.md").read_text()


def test_rows_carry_the_job_metrics(small, workdir):
    result = pipeline.sweep(small, pipeline.SweepOptions(out="out"))
    header = (workdir / "out" / "results.csv").read_text().splitlines()[0].split(",")
    for column in ("job", "scenario", "overrides", "method", "strategy", "seed", "objective",
                   "straight_objective", "J", "J_decoy", "J_ambiguous", "length_ratio",
                   "executed_objective", "obs0_final_entropy", "obs1_last_deceptive_step",
                   "obs1_truthful_fraction", "obs0_final_true"):
        assert column in header
    assert header[-1] == "elapsed_s"
    for record in result.records:
        assert record["status"] == "ok"
        assert record["objective"] == pytest.approx(
            record["metrics"]["objectives"]["J_decoy"])  # the strategy's own objective
        assert record["metrics"]["length_ratio"] >= 1.0 - 1e-9
        if record["method"] == "dubious":  # collision-free around the obstacle, executed too
            assert record["executed"]["contacts"] == 0
        assert len(record["waypoints"]) == record["settings"]["waypoints"]


LAUNCHERS = {
    "forked workers": ["-m", "dubious_sim.cli"],
    # Ray loaded in the sweep's process: its workers are spawned, not forked.
    "spawned workers": ["-c", "import sys, ray; from dubious_sim import cli; "
                              "sys.exit(cli.main(sys.argv[1:]))"],
}


@pytest.mark.parametrize("launcher", LAUNCHERS)
def test_a_sweep_killed_at_a_random_moment_resumes_to_the_same_results(small, workdir,
                                                                        launcher):
    reference = pipeline.sweep(small, pipeline.SweepOptions(out="reference"))
    assert reference.ran == 8
    rng = np.random.default_rng(int(time.time()))  # a new moment each run; printed on failure
    command = [sys.executable, *LAUNCHERS[launcher], "sweep", str(small), "--out", "killed",
               "--backend", "process", "--workers", "2", "--quiet"]
    mark = f"{os.getpid()}-{time.monotonic_ns()}"
    proc = subprocess.Popen(command, cwd=workdir, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env={**os.environ, "SWEEP_TEST_MARK": mark})
    jobs = workdir / "killed" / "jobs"
    deadline = time.monotonic() + 300
    while not (jobs.is_dir() and any(jobs.glob("*.json"))) and time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.01)
    # A moment inside the run: within the first 60 % of the time the other 7 jobs take on 2
    # workers, each as long as the reference's median job (a fixed 0.5 s window let a fast
    # machine finish all 8 first).
    per_job = float(np.median([r["elapsed_s"] for r in reference.records]))
    delay = float(rng.uniform(0.0, 0.6 * per_job * 7 / 2))
    time.sleep(delay)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    kept = sorted(jobs.glob("*.json"))
    assert proc.returncode == -signal.SIGKILL
    assert not (workdir / "killed" / "results.csv").exists(), f"finished before the kill " \
        f"({delay:.3f} s after the first job)"
    assert 1 <= len(kept) < 8
    assert not [p for p in jobs.iterdir() if p.suffix != ".json"], "a half-written record"
    _wait_for_no_process_marked(mark)
    resumed = pipeline.sweep(small, pipeline.SweepOptions(out="killed", resume=True))
    assert resumed.ran == 8 - len(kept)
    assert rows(workdir / "killed") == rows(workdir / "reference")


def _wait_for_no_process_marked(mark: str) -> None:
    """The killed sweep's workers die with it: no process is left with its environment."""
    needle = f"SWEEP_TEST_MARK={mark}".encode()
    deadline = time.monotonic() + 10
    while True:
        alive = []
        for entry in Path("/proc").iterdir():
            try:
                if entry.name.isdigit() and needle in (entry / "environ").read_bytes():
                    alive.append(entry.name)
            except OSError:
                continue
        if not alive:
            return
        if time.monotonic() > deadline:
            for pid in alive:  # ours: end them, then fail
                os.kill(int(pid), signal.SIGKILL)
            raise AssertionError(f"workers of the killed sweep still run: {alive}")
        time.sleep(0.05)


@pytest.mark.slow
def test_resume_runs_only_missing_or_broken_records(small, workdir):
    first = pipeline.sweep(small, pipeline.SweepOptions(out="out"))
    jobs = sorted((workdir / "out" / "jobs").glob("*.json"))
    jobs[0].unlink()
    jobs[1].write_text("{not json")
    record = json.loads(jobs[2].read_text())
    record["id"] = "0" * 16  # a record of another job under this job's name
    jobs[2].write_text(json.dumps(record))
    again = pipeline.sweep(small, pipeline.SweepOptions(out="out", resume=True))
    assert again.ran == 3
    assert [r["objective"] for r in again.records] == [r["objective"] for r in first.records]
    assert pipeline.sweep(small, pipeline.SweepOptions(out="out", resume=True)).ran == 0


@pytest.mark.slow
def test_a_grown_grid_reuses_the_finished_jobs(small, workdir):
    assert pipeline.sweep(small, pipeline.SweepOptions(out="out")).ran == 8
    small.write_text(small.read_text().replace("seed = [0, 1]", "seed = [0, 1, 2]"))
    grown = pipeline.sweep(small, pipeline.SweepOptions(out="out", resume=True))
    assert (grown.ran, len(grown.records)) == (4, 12)


def test_an_existing_folder_needs_resume_and_must_be_a_sweep_folder(small, workdir, run_cli):
    (workdir / "mine").mkdir()
    (workdir / "mine" / "notes.txt").write_text("keep")
    status, _, err = run_cli("sweep", small, "--out", "mine")
    assert (status, err) == (2, "mine: already exists; choose another --out, or pass --resume "
                                "to finish the sweep in it\n")
    status, _, err = run_cli("sweep", small, "--out", "mine", "--resume")
    assert (status, err) == (2, "mine: exists and is not a dubious-sim sweep folder; refusing "
                                "to write into it\n")
    assert [p.name for p in (workdir / "mine").iterdir()] == ["notes.txt"]


def test_progress_counts_jobs_and_estimates_the_rest(small):
    events: list[pipeline.Progress] = []
    pipeline.sweep(small, pipeline.SweepOptions(out="out"), progress=events.append)
    counted = [e for e in events if e.total]
    assert [e.done for e in counted] == list(range(9))
    assert all(e.eta_s is not None and e.eta_s >= 0 for e in counted[1:])
    assert counted[-1].eta_s == 0.0


def test_the_progress_line_shows_the_eta():
    assert cli._duration(42.4) == "42 s" and cli._duration(185) == "3 min 05 s"
    assert cli._duration(7620) == "2 h 07 min"


def test_a_job_that_cannot_be_served_is_a_failed_row(workdir):
    write_suite(workdir / "suite", count=1)
    slow = (workdir / "suite" / "gen-7-0001.toml").read_text()
    # 2 mm/s: the trajectory lasts far past the 600 s simulation cap.
    slow += "\n[robot]\nmax_velocity = [0.002, 0.002]\n"
    (workdir / "suite" / "gen-7-0001.toml").write_text(slow)
    path = write_sweep(workdir, 'scenarios = ["suite/gen-7-0001.toml"]\nsimulate = true\n'
                       "[grid]\niterations = [5]\n")
    result = pipeline.sweep(path, pipeline.SweepOptions(out="out"))
    (record,) = result.records
    assert result.failed == 1 and record["status"] == "failed"
    assert "600 s cap on simulated time" in record["error"]
    (row,) = rows(workdir / "out")  # planned, then refused by the simulation's cap
    assert row["status"] == "failed" and row["objective"] and not row["executed_objective"]
    summary = (workdir / "out" / "summary.md").read_text()
    assert "1 job over 1 scenario, 1 failed." in summary  # not "1 jobs over 1 scenarios"
    assert "| all jobs | 1 | 1 | - | - | - |" in summary


def test_job_ids_hash_the_inputs(small):
    jobs = sweep_file.load(small).jobs
    assert len({j.id for j in jobs}) == len(jobs) == 8
    again = sweep_file.load(small).jobs
    assert [j.id for j in again] == [j.id for j in jobs]
    j = jobs[0]
    assert sweep_file.job_id(j.text, j.overrides, j.simulate) == j.id
    assert sweep_file.job_id(j.text + "\n", j.overrides, j.simulate) != j.id
    assert sweep_file.job_id(j.text, j.overrides, not j.simulate) != j.id
    assert sweep_file.job_id(j.text, (*j.overrides[:-1], ("rollouts", 21)), j.simulate) != j.id


def test_the_same_job_gives_the_same_record_wherever_it_runs(small):
    job = sweep_file.load(small).jobs[1]
    a, b = sweep.run_job(job), sweep.run_job(job)
    a.pop("elapsed_s"), b.pop("elapsed_s")
    assert a == b


# --- statistics ------------------------------------------------------------------------------


def test_sign_test_and_bootstrap():
    assert sweep_summary.sign_test(10, 0) == pytest.approx(2 / 1024)
    assert sweep_summary.sign_test(5, 5) == 1.0 and sweep_summary.sign_test(0, 0) == 1.0
    assert sweep_summary.sign_test(7, 3) == pytest.approx(2 * 176 / 1024)
    values = np.random.default_rng(1).normal(0.3, 0.1, 200)
    low, high = sweep_summary.bootstrap_interval(values)
    assert low < values.mean() < high and high - low < 0.05
    assert (low, high) == sweep_summary.bootstrap_interval(values)
    c = sweep_summary.compare(np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.0, 2.0, 5.0, 1.0]))
    assert (c.pairs, c.wins, c.ties, c.losses) == (4, 2, 1, 1)
    assert c.mean_gain == pytest.approx(0.5) and c.win_rate == 0.5


def record(source: str, method: str, seed: int, objective: float, straight: float) -> dict:
    return {"id": f"{source}{method}{seed}", "scenario": source, "source": source,
            "overrides": {"method": method, "seed": seed, "iterations": 10},
            "simulate": False, "method": method, "strategy": "decoy", "seed": seed,
            "settings": {"iterations": 10}, "status": "ok", "error": None,
            "strategy_used": "decoy", "decoy_goal": "G1", "true_goal": "G2",
            "objective": objective, "straight_objective": straight,
            "metrics": {"objectives": {"J": objective, "J_decoy": objective,
                                       "J_ambiguous": objective}, "length_ratio": 1.1,
                        "extra_length_m": 0.5, "observers": []},
            "executed": None, "elapsed_s": 0.1}


def test_groups_pair_each_job_with_dubious_on_the_same_scenario_and_seed():
    records = [record("a", "dubious", 0, 0.5, 0.4), record("a", "direct", 0, 0.7, 0.4),
               record("a", "dubious", 1, 0.6, 0.4), record("a", "direct", 1, 0.55, 0.4),
               record("b", "dubious", 0, 0.2, 0.2), record("b", "direct", 0, 0.2, 0.2)]
    dubious, direct = sweep_summary.groups(records)
    assert (dubious.label, direct.label) == ("method=dubious", "method=direct")
    assert dubious.dubious is None
    c = direct.dubious
    assert (c.pairs, c.wins, c.ties, c.losses) == (3, 1, 1, 1)
    assert c.mean_gain == pytest.approx((0.2 - 0.05 + 0.0) / 3)
    assert direct.straight.wins == 2 and direct.straight.ties == 1
    text = sweep_summary.summary_markdown(records, title="t")
    assert "| method=direct | 3 | 1 | 1 | 1 | 33% |" in text
    assert "iterations=10" not in text  # the same for every job: not a configuration


# --- bad input -------------------------------------------------------------------------------


@pytest.mark.parametrize(("body", "message"), [
    ('scenarios = ["fig3a"]\nsimulat = true\n[grid]\nseed = [0]\n',
     "s.toml: unknown key 'simulat' (valid keys: description, scenarios, simulate, grid)"),
    ('scenarios = ["fig3a"]\n[grid]\nseeds = [0]\n',
     "s.toml: unknown key 'grid.seeds' (valid keys: method, strategy, seed, iterations, "
     "rollouts, waypoints, temperature, noise_divisor, weighting, normalize, tolerance, "
     "max_length_ratio)"),
    ('scenarios = ["fig3a"]\n[grid]\n',
     "s.toml: grid: empty; expected at least one override (method, strategy, seed, "
     "iterations, rollouts, waypoints, temperature, noise_divisor, weighting, normalize, "
     "tolerance, max_length_ratio) with a list of values"),
    ('scenarios = ["fig3a"]\n',
     "s.toml: grid: missing; expected a [grid] table of overrides (method, strategy, seed, "
     "iterations, rollouts, waypoints, temperature, noise_divisor, weighting, normalize, "
     "tolerance, max_length_ratio), each a list of values"),
    ('scenarios = ["fig3a"]\n[grid]\nseed = []\n',
     "s.toml: grid.seed = []: expected a non-empty list of values"),
    ('scenarios = ["nothing/*.toml"]\n[grid]\nseed = [0]\n',
     "s.toml: scenarios[0] = 'nothing/*.toml': matches no file (relative to ./)"),
    ('scenarios = ["fig3a", "nope.toml"]\n[grid]\nseed = [0]\n',
     "s.toml: scenarios[1] = 'nope.toml': no such file (relative to ./) or shipped scenario "
     "(shipped: "),
    ('scenarios = []\n[grid]\nseed = [0]\n',
     "s.toml: scenarios = []: expected a non-empty list of shipped ids, paths and globs"),
    ('scenarios = ["fig3a"]\n[grid]\nmethod = ["dubious", "fast"]\n',
     "s.toml: grid.method[1] = 'fast': expected one of dubious, direct, pi_d1, pi_d2, pi_d3, "
     "pi_d4"),
    ('scenarios = ["fig3a"]\n[grid]\nstrategy = ["decoy", "sneaky"]\n',
     "s.toml: grid.strategy[1] = 'sneaky': expected one of decoy, ambiguous, auto"),
    ('scenarios = ["fig3a"]\n[grid]\niterations = [0]\n',
     "s.toml: grid.iterations[0] = 0: must be >= 1"),
    ('scenarios = ["fig3a"]\n[grid]\nseed = [1, 1]\n',
     "s.toml: grid.seed[1] = 1: repeated; expected distinct values"),
    ('scenarios = ["fig3a"]\nsimulate = "yes"\n[grid]\nseed = [1]\n',
     "s.toml: simulate = 'yes': expected true or false"),
    ('scenarios = ["fig3a"]\n[grid]\niterations = [1000000]\n',
     "s.toml: fig3a: planner work iterations x (rollouts + 1) x waypoints x (observers + "
     "goals) = 1.62e+10 over 1 plans exceeds the hard cap 1e+10"),
    ('scenarios = ["fig3a"\n',
     "s.toml: not valid TOML: "),
])
def test_bad_sweep_files_are_one_line_and_exit_2(run_cli, workdir, body, message):
    write_sweep(workdir, body, "s.toml")
    status, out, err = run_cli("sweep", "s.toml", "--out", "out")
    assert status == 2 and not out
    assert err.startswith(message) and err.count("\n") == 1, err
    assert not (workdir / "out").exists()


def test_the_rollout_cap_holds_for_overrides(run_cli, workdir):
    write_suite(workdir / "suite", count=1, observers=3)
    write_sweep(workdir, 'scenarios = ["suite/*.toml"]\n[grid]\nrollouts = [5000]\n'
                "waypoints = [1000]\n", "s.toml")
    status, _, err = run_cli("sweep", "s.toml", "--out", "out")
    assert (status, err) == (2, "s.toml: grid gives suite/gen-7-0001.toml rollouts x waypoints "
                                "x (observers + 2) = 25000000; at most 20000000 (hard cap)\n")


def test_duplicate_scenario_names_are_refused(run_cli, workdir):
    write_suite(workdir / "a", count=1)
    write_suite(workdir / "b", count=1)
    write_sweep(workdir, 'scenarios = ["a/*.toml", "b/*.toml"]\n[grid]\nseed = [0]\n', "s.toml")
    status, _, err = run_cli("sweep", "s.toml", "--out", "out")
    assert status == 2
    assert err == ("s.toml: scenarios[1] = 'b/*.toml': b/gen-7-0001.toml has the name "
                   "'gen-7-0001', as a/gen-7-0001.toml has; scenario names must be unique in a "
                   "sweep\n")


def test_globs_are_relative_to_the_sweep_file(workdir, run_cli):
    write_suite(workdir / "study" / "suite", count=2)
    write_sweep(workdir / "study", 'scenarios = ["suite/*.toml", "fig3a", "suite/*.toml"]\n'
                "[grid]\niterations = [2]\nrollouts = [4]\n")
    loaded = sweep_file.load(workdir / "study" / "sweep.toml")
    assert [source for source, _ in loaded.scenarios] == [
        "suite/gen-7-0001.toml", "suite/gen-7-0002.toml", "fig3a"]


@pytest.mark.parametrize(("args", "message"), [
    (("--backend", "slurm"), "dubious-sim sweep: argument --backend: 'slurm': expected one of "
                             "serial, process, ray (see dubious-sim sweep --help)"),
    (("--workers", "2"), "--workers applies to the process and ray backends; the serial "
                         "backend runs one job at a time"),
    (("--address", "auto"), "--address applies only to --backend ray (the Ray cluster to "
                            "join)"),
    (("--workers", "0", "--backend", "process"),
     "dubious-sim sweep: argument --workers: 0: expected an integer number of workers in "
     "[1, 100000] (see dubious-sim sweep --help)"),
])
def test_bad_backend_options_are_one_line_and_exit_2(run_cli, workdir, args, message):
    write_sweep(workdir, 'scenarios = ["fig3a"]\n[grid]\niterations = [2]\n', "s.toml")
    status, _, err = run_cli("sweep", "s.toml", "--out", "out", *args)
    assert (status, err) == (2, message + "\n")


def test_ray_missing_says_how_to_install_it(run_cli, workdir, monkeypatch):
    write_sweep(workdir, 'scenarios = ["fig3a"]\n[grid]\niterations = [2]\n', "s.toml")
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    status, _, err = run_cli("sweep", "s.toml", "--out", "out", "--backend", "ray")
    assert (status, err) == (2, "--backend ray: Ray is not installed; install it with pip "
                                "install 'dubious-sim[ray]'\n")
    with pytest.raises(InputError, match="Ray is not installed"):
        sweep.check_backend("ray")


def test_the_command_line_backends_and_bench_methods_are_the_experiments():
    from dubious_sim.experiments import benchmark

    assert cli.BACKENDS == sweep.BACKENDS
    assert cli.BENCH_METHODS == benchmark.METHODS


def test_help():
    with pytest.raises(SystemExit) as stop:
        cli.main(["sweep", "--help"])
    assert stop.value.code == 0


def test_the_example_sweep_names_its_fifty_scenarios():
    root = Path(__file__).resolve().parents[1]
    example = sweep_file.load(root / "examples" / "sweep.toml")
    assert len(example.scenarios) == 50 and len(example.jobs) == 200
    assert example.simulate and dict(example.grid) == {"method": ("dubious", "direct"),
                                                       "seed": (0, 1)}


def test_the_backend_benchmark_runs_and_compares_rows():
    from dubious_sim.experiments import sweep_bench

    report = sweep_bench.run(jobs=8, repeats=1, ray=False)
    assert report["jobs"] == 8
    for name in ("serial", "process_1", "process_2"):
        assert report[name]["same_rows"] is True and report[name]["wall_s"] > 0
    assert "process_1" in sweep_bench.format_report(report)


# --- issue 23: resume, dead workers, hostile records and folders, caps ------------------------

TINY_GRID = "[grid]\nseed = [0, 1, 2, 3]\niterations = [5]\nrollouts = [10]\n"
_RUN_JOB = sweep.run_job


@pytest.fixture
def tiny(workdir: Path) -> Path:
    """One generated scenario x 4 seeds at 5 iterations, not simulated: seconds."""
    write_suite(workdir / "suite", count=1)
    return write_sweep(workdir, 'scenarios = ["suite/*.toml"]\n' + TINY_GRID)


def test_resume_when_every_job_is_done_finishes_on_the_process_backend(tiny, workdir, run_cli):
    """Killed after its last record, before results.csv: --resume has nothing left to run."""
    assert run_cli("sweep", tiny, "--out", "out", "--quiet")[0] == 0
    reference = rows(workdir / "out")
    for name in pipeline.SWEEP_FILES:
        (workdir / "out" / name).unlink()
    status, out, err = run_cli("sweep", tiny, "--out", "out", "--resume", "--backend", "process",
                               "--quiet")
    assert (status, err) == (0, "")
    assert "(0 run, 4 already done)" in out
    assert rows(workdir / "out") == reference


def _dying_job(job):
    """A job whose worker is killed (the OOM killer, a user's kill -9) while it runs."""
    if dict(job.overrides)["seed"] == 2:
        time.sleep(1.0)  # the jobs beside it finish first: their records must be kept
        os.kill(os.getpid(), signal.SIGKILL)
    return _RUN_JOB(job)


def test_a_killed_worker_keeps_the_finished_records_and_says_resume(tiny, workdir, run_cli,
                                                                   monkeypatch, capsys):
    monkeypatch.setattr(sweep, "run_job", _dying_job)  # the forked workers inherit it
    capsys.readouterr()
    status = cli.main(["sweep", str(tiny), "--out", "out", "--backend", "process",
                       "--workers", "2", "--quiet"])  # not run_cli: the folder is kept
    out, err = capsys.readouterr()
    assert (status, out) == (3, "")
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("out: the sweep stopped: --backend process: a worker process died")
    assert "run the same command with --resume" in err
    kept = sorted(p.stem for p in (workdir / "out" / "jobs").iterdir())
    seeds = {json.loads((workdir / "out" / "jobs" / f"{k}.json").read_text())["seed"]
             for k in kept}
    assert 2 not in seeds and {0, 1} <= seeds  # finished before the kill: on disk
    assert not (workdir / "out" / "results.csv").exists()
    monkeypatch.setattr(sweep, "run_job", _RUN_JOB)
    status, out, err = run_cli("sweep", tiny, "--out", "out", "--resume", "--quiet")
    assert (status, err) == (0, "")
    assert f"({4 - len(kept)} run, {len(kept)} already done)" in out  # the lost ones run again
    assert len(rows(workdir / "out")) == 4


def _break(record: dict, how: str) -> str | dict:
    if how == "no overrides":
        del record["overrides"]
    elif how == "simulate as text":
        record["simulate"] = "false"
    elif how == "objective as text":
        record["objective"] = str(record["objective"])
    elif how == "seed as text":
        record["seed"] = str(record["seed"])
    elif how == "other overrides":
        record["overrides"] = {"seed": 99}
    elif how == "no metrics":
        del record["metrics"]
    elif how == "observers not a list":
        record["metrics"]["observers"] = {"name": "x"}
    elif how == "NaN objective":
        return json.dumps(record).replace(f'"objective": {record["objective"]!r}',
                                          '"objective": NaN', 1)
    return record


BROKEN = ["no overrides", "simulate as text", "objective as text", "seed as text",
          "other overrides", "no metrics", "observers not a list", "NaN objective"]


@pytest.mark.parametrize("how", BROKEN)
def test_a_record_with_a_missing_or_mistyped_key_runs_again(tiny, workdir, run_cli, how):
    assert run_cli("sweep", tiny, "--out", "out", "--quiet")[0] == 0
    reference = rows(workdir / "out")
    path = sorted((workdir / "out" / "jobs").iterdir())[0]
    broken = _break(json.loads(path.read_text()), how)
    text = broken if isinstance(broken, str) else json.dumps(broken)
    assert text != path.read_text()
    path.write_text(text)
    status, out, err = run_cli("sweep", tiny, "--out", "out", "--resume", "--quiet")
    assert (status, err) == (0, "")
    assert "(1 run, 3 already done)" in out
    assert rows(workdir / "out") == reference
    assert "nan" not in (workdir / "out" / "results.csv").read_text().lower()


def test_a_nan_objective_fails_the_job_instead_of_reaching_the_rows(tiny, monkeypatch):
    from dubious_sim.observers import scores

    evaluate = scores.evaluate

    def nan_scores(*args, **kwargs):
        found = evaluate(*args, **kwargs)
        return dataclasses.replace(found, objectives=dataclasses.replace(
            found.objectives, J_decoy=np.full_like(found.objectives.J_decoy, np.nan)))

    monkeypatch.setattr(scores, "evaluate", nan_scores)
    record = sweep.run_job(sweep_file.load(tiny).jobs[0])
    assert record["status"] == "failed" and record["objective"] is None
    assert "expected a finite number" in record["error"]


def test_resume_never_follows_a_symlink_at_out(tiny, workdir, run_cli):
    assert run_cli("sweep", tiny, "--out", "real", "--quiet")[0] == 0
    os.symlink("real", workdir / "link")
    status, out, err = run_cli("sweep", tiny, "--out", "link", "--resume", "--quiet")
    assert (status, out) == (2, "")
    assert err == ("link: is a symlink; --resume never follows one: give the sweep folder "
                   "itself\n")


def test_resume_of_a_folder_that_does_not_exist_is_refused(tiny, workdir, run_cli):
    status, out, err = run_cli("sweep", tiny, "--out", "typo", "--resume", "--quiet")
    assert (status, out) == (2, "")
    assert err == "typo: no such sweep folder to resume; drop --resume to start the sweep there\n"
    assert not (workdir / "typo").exists()


@pytest.mark.parametrize("what", ["sweep.json", "record"])
def test_resume_reads_no_device_or_fifo_in_the_folder(tiny, workdir, run_cli, what):
    assert run_cli("sweep", tiny, "--out", "out", "--quiet")[0] == 0
    if what == "sweep.json":
        (workdir / "out" / "sweep.json").unlink()
        os.symlink("/dev/zero", workdir / "out" / "sweep.json")
        status, _, err = run_cli("sweep", tiny, "--out", "out", "--resume", "--quiet")
        assert (status, err) == (2, "out: exists and is not a dubious-sim sweep folder; "
                                    "refusing to write into it\n")
        return
    records = sorted((workdir / "out" / "jobs").iterdir())
    records[0].unlink()
    os.symlink("/dev/zero", records[0])
    records[1].unlink()
    os.mkfifo(records[1])
    status, out, err = run_cli("sweep", tiny, "--out", "out", "--resume", "--quiet")
    assert (status, err) == (0, "")
    assert "(2 run, 2 already done)" in out  # not records: run again, replaced by files
    assert all(p.is_file() and not p.is_symlink() for p in records)


def test_out_inside_the_package_is_refused(tiny, run_cli):
    package = Path(sweep.__file__).resolve().parents[1]
    for command in (("sweep", tiny, "--out", package / "scenarios" / "x.toml"),
                    ("plan", "fig3a", "--out", package / "scenarios" / "fig3a-plan"),
                    ("generate", package / "scenarios" / "suite", "--count", "1")):
        status, out, err = run_cli(*command, "--quiet") if command[0] != "generate" else \
            run_cli(*command)
        assert (status, out) == (2, "")
        assert err == (f"{command[-1] if command[0] != 'generate' else command[1]}: inside the "
                       f"dubious-sim package ({package}); choose an output folder outside it\n")
    assert not list((package / "scenarios").glob("x.toml")) and \
        not (package / "scenarios" / "suite").exists()


def test_the_shipped_listing_skips_what_is_not_a_file(tmp_path, monkeypatch, run_cli):
    """A folder named <id>.toml among the shipped scenarios (made by an --out there before
    such an --out was refused) must not break `scenarios` or `plan <id>`."""
    from importlib import resources

    from dubious_sim.world import scenario_file

    copy = tmp_path / "package"
    shutil.copytree(Path(sweep.__file__).resolve().parents[1] / "scenarios", copy / "scenarios")
    (copy / "scenarios" / "zz-folder.toml").mkdir()
    real = resources.files
    monkeypatch.setattr(scenario_file.resources, "files",
                        lambda name: copy if name == "dubious_sim" else real(name))
    assert "zz-folder" not in scenario_file.shipped_ids()
    status, out, err = run_cli("scenarios")
    assert (status, err) == (0, "") and "fig3a" in out and "zz-folder" not in out
    status, _, err = run_cli("validate", "fig3a")
    assert (status, err) == (0, "")


def test_workers_past_the_machine_are_refused_with_the_maximum(tiny, run_cli):
    most = sweep.max_workers()
    assert 1 <= most <= sweep.cpus()
    status, out, err = run_cli("sweep", tiny, "--out", "out", "--backend", "process",
                               "--workers", most + 1, "--quiet")
    assert (status, out) == (2, "")
    assert err.startswith(f"--workers {most + 1}: at most {most} on this machine (one per CPU, "
                          f"{sweep.cpus()} here, and 512 MB of memory each, ")
    assert err.count("\n") == 1


def test_the_worker_rule_counts_memory(monkeypatch):
    monkeypatch.setattr(sweep, "cpus", lambda: 64)
    monkeypatch.setattr(sweep, "available_memory", lambda: 3 * sweep.WORKER_MEMORY_BYTES + 1)
    assert sweep.max_workers() == 3
    monkeypatch.setattr(sweep, "available_memory", lambda: 0)
    assert sweep.max_workers() == 1


@pytest.mark.parametrize("answer", [b"HTTP/1.1 400 Bad Request\r\n\r\n", b"", None])
def test_a_ray_address_where_something_else_answers_fails_in_seconds(tiny, run_cli, answer):
    """Garbage, a closed connection, or silence: one line, within the probe's few seconds,
    instead of Ray retrying for minutes (loopback only)."""
    pytest.importorskip("ray")
    import socket
    import threading

    server = socket.create_server(("127.0.0.1", 0))
    held = []

    def serve():
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            if answer is None:
                held.append(conn)  # accepts and says nothing
                continue
            conn.sendall(answer)
            conn.close()

    threading.Thread(target=serve, daemon=True).start()
    port = server.getsockname()[1]
    began = time.monotonic()
    try:
        status, out, err = run_cli("sweep", tiny, "--out", "out", "--backend", "ray",
                                   "--address", f"127.0.0.1:{port}", "--quiet")
    finally:
        server.close()
        for conn in held:
            conn.close()
    assert time.monotonic() - began < 4 * sweep.RAY_CONNECT_TIMEOUT_S
    assert (status, out) == (2, "")
    assert err.startswith(f"--address 127.0.0.1:{port}: ") and err.count("\n") == 1
    assert "Ray" in err


def _closed_port() -> int:
    import socket

    with socket.socket() as probe:  # bound and closed: nothing listens there
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.parametrize(("address", "expected"), [
    ("ray://127.0.0.1:{port}", "no Ray cluster answers there (Connection refused)"),
    ("ray://127.0.0.1", "expected ray://HOST:PORT"),  # gRPC took port 443, 30 s
    ("ray://127.0.0.1:{port}/", "expected ray://HOST:PORT"),
    ("ray://", "expected ray://HOST:PORT"),  # gRPC's C++ log lines, then 30 s
])
def test_a_ray_client_address_with_nothing_there_fails_in_seconds(tiny, run_cli, address,
                                                                  expected):
    pytest.importorskip("ray")
    address = address.format(port=_closed_port())
    began = time.monotonic()
    status, out, err = run_cli("sweep", tiny, "--out", "out", "--backend", "ray",
                               "--address", address, "--quiet")
    assert time.monotonic() - began < 2 * sweep.RAY_CONNECT_TIMEOUT_S
    assert (status, out) == (2, "")
    assert err.startswith(f"--address {address}: {expected}") and err.count("\n") == 1, err


def test_a_huge_grid_is_refused_before_its_values_are_checked(run_cli, workdir):
    """300 000 seeds: the duplicate check was quadratic (hours) before the job cap."""
    write_suite(workdir / "suite", count=1)
    seeds = ", ".join(str(k) for k in range(300_000))
    write_sweep(workdir, f'scenarios = ["suite/*.toml"]\n[grid]\nseed = [{seeds}]\n'
                'method = ["dubious"]\n', "s.toml")
    began = time.monotonic()
    status, out, err = run_cli("sweep", "s.toml", "--out", "out")
    assert (status, out) == (2, "")
    assert err == ("s.toml: grid: 300000 x 1 = 300000 grid points; at most 100000 jobs "
                   "(hard cap)\n")
    assert time.monotonic() - began < 60  # hours before


def test_a_glob_past_the_job_cap_stops_its_walk(run_cli, workdir):
    for k in range(3):
        write_suite(workdir / f"s{k}", count=1)
    seeds = ", ".join(str(k) for k in range(50_000))
    write_sweep(workdir, f'scenarios = ["**/*.toml"]\n[grid]\nseed = [{seeds}]\n', "s.toml")
    status, out, err = run_cli("sweep", "s.toml", "--out", "out")
    assert (status, out) == (2, "")
    assert err == ("s.toml: scenarios: more than 2 scenarios x 50000 grid points = more than "
                   "100000 jobs; at most 100000 (hard cap)\n")


def test_a_glob_whose_walk_lists_too_much_is_refused_however_few_it_matches(run_cli, workdir,
                                                                           monkeypatch):
    """`/**/*.toml` matched few files but listed the whole file system first (minutes): the
    walk itself is bounded, here at a cap made small."""
    write_suite(workdir / "suite", count=1)
    for k in range(60):
        (workdir / "suite" / "noise" / f"d{k % 6}").mkdir(parents=True, exist_ok=True)
        (workdir / "suite" / "noise" / f"d{k % 6}" / f"n{k}.txt").write_text("")
    write_sweep(workdir, 'scenarios = ["suite/**/*.toml"]\n[grid]\nseed = [0]\n', "s.toml")
    monkeypatch.setattr(bounded_glob, "MAX_VISITED", 50)
    status, out, err = run_cli("sweep", "s.toml", "--out", "out")
    assert (status, out) == (2, "")
    assert err == ("s.toml: scenarios[0] = 'suite/**/*.toml': its walk lists more than 50 "
                   "directory entries; a glob may list at most 50 (hard cap): name a narrower "
                   "folder\n")
    # the 68 entries there, each listed twice (by `**`, then by `*.toml`): it passes
    monkeypatch.setattr(bounded_glob, "MAX_VISITED", 136)
    assert [source for source, _ in sweep_file.load(workdir / "s.toml").scenarios] == [
        "suite/gen-7-0001.toml"]


def _tree(root: Path) -> None:
    """Nested folders, hidden files and folders, names with glob's own characters, links to a
    file, to nothing and to a folder."""
    for name in ("a.toml", "b.json", ".hidden.toml", "x/c.toml", "x/y/d.toml", "x/y/z/e.toml",
                 ".h/f.toml", "x/.g/g.toml", "x/y/.j.toml", "q[1]/h.toml", "w?/i.toml"):
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text("")
    (root / "empty").mkdir()
    (root / "x" / "link.toml").symlink_to(root / "a.toml")
    (root / "x" / "dangling.toml").symlink_to(root / "nowhere")
    (root / "ylink").symlink_to(root / "x" / "y", target_is_directory=True)


GLOBS = ["*.toml", "**/*.json", "x/**", "x/**/*.toml", "*/*/*.toml", "?.toml", "[ab].*",
         "[!a].*", ".*", ".*/*.toml", "x/*/", "x/y/d.toml", "nope/*.toml", "q[[]1]/*", "w[?]/*",
         "x/**/y/*", "**/y/*.toml", "x/y/", "*", "*/", "ylink/*", "*/*.toml"]


@pytest.mark.parametrize("pattern", GLOBS)
def test_the_bounded_glob_finds_what_glob_finds(workdir, pattern):
    import glob

    _tree(workdir / "t")
    for full in (pattern, str(workdir / "t" / pattern)):
        os.chdir(workdir / "t")
        assert list(bounded_glob.iglob(full)) == list(glob.iglob(full, recursive=True))


def test_the_bounded_glob_does_not_enter_a_link_to_a_folder_under_two_stars(workdir):
    """Python 3.11's glob enters it (and a link to an ancestor until the path is too long);
    the link itself is still matched."""
    import glob

    _tree(workdir / "t")
    (workdir / "t" / "x" / "loop").symlink_to(workdir / "t", target_is_directory=True)
    os.chdir(workdir / "t")
    ours = sorted(bounded_glob.iglob("**"))
    assert "ylink" in ours and "x/loop" in ours
    assert not [p for p in ours if p.startswith(("ylink/", "x/loop/"))]
    theirs = sorted(glob.iglob("**", recursive=True))
    assert "ylink/d.toml" in theirs  # what glob adds, and only that
    assert ours == [p for p in theirs if not p.startswith(("ylink/", "x/loop/"))]


def test_the_bounded_glob_counts_every_entry_it_lists(workdir):
    """`**` lists each folder it enters once: the folders not hidden and not links."""
    _tree(workdir / "t")
    os.chdir(workdir / "t")
    entries = sum(len(dirs) + len(files) for top, dirs, files in os.walk(".")
                  if not any(part.startswith(".") for part in Path(top).parts))
    assert entries == 20
    assert len(list(bounded_glob.iglob("**", limit=entries))) == 16  # 4 hidden names skipped
    with pytest.raises(bounded_glob.TooManyEntries, match=f"more than {entries - 1} "):
        list(bounded_glob.iglob("**", limit=entries - 1))


def test_a_grid_still_refuses_repeated_values(run_cli, workdir):
    write_suite(workdir / "suite", count=1)
    write_sweep(workdir, 'scenarios = ["suite/*.toml"]\n[grid]\ntemperature = [0.1, 1, 1.0]\n',
                "s.toml")
    status, _, err = run_cli("sweep", "s.toml", "--out", "out")
    assert (status, err) == (2, "s.toml: grid.temperature[2] = 1.0: repeated; expected "
                                "distinct values\n")


def test_the_summary_escapes_control_characters_and_counts_in_words(workdir, run_cli):
    write_suite(workdir / "suite", count=1)
    write_sweep(workdir, 'description = "red \\u001b[31mALERT\\u001b[0m\\nsecond line"\n'
                'scenarios = ["suite/*.toml"]\n[grid]\nseed = [0]\niterations = [5]\n'
                'rollouts = [10]\n', "s.toml")
    status, out, err = run_cli("sweep", "s.toml", "--out", "out", "--quiet")
    assert (status, err) == (0, "")
    summary = (workdir / "out" / "summary.md").read_text()
    assert "\x1b" not in summary
    assert summary.startswith("# red \\x1b[31mALERT\\x1b[0m\\nsecond line\n\n1 job over 1 "
                              "scenario, 0 failed.")
    assert "out/: 1 job (1 run)" in out


def test_streamed_results_equal_the_results_of_the_records_in_memory(tiny, workdir):
    result = pipeline.sweep(tiny, pipeline.SweepOptions(out="out"))
    records = result.records
    assert (workdir / "out" / "results.csv").read_text() == sweep_summary.results_csv(records)
    assert (workdir / "out" / "summary.md").read_text() == sweep_summary.summary_markdown(
        records, title=f"Sweep {tiny.name}")
    assert not [f for f in dataclasses.fields(result) if f.name == "records"]  # not kept


@pytest.mark.slow
def test_a_killed_ray_worker_is_reported_in_one_line_and_the_rest_run_on(workdir):
    """SIGKILL of the Ray worker running a job (as the OOM killer would): exit 3, one line on
    stderr naming --resume, nothing on stdout (Ray prints its raylet's message there), and the
    other jobs' records kept; --resume then runs only the lost one."""
    pytest.importorskip("ray")
    write_suite(workdir / "suite", count=1)
    # Jobs of a few seconds each, so that a worker is surely caught running one.
    path = write_sweep(workdir, 'scenarios = ["suite/*.toml"]\n[grid]\nseed = [0, 1, 2, 3]\n'
                       "iterations = [4000]\nrollouts = [100]\n")
    proc = subprocess.Popen([sys.executable, "-m", "dubious_sim.cli", "sweep", str(path),
                             "--out", "out", "--backend", "ray", "--workers", "2", "--quiet"],
                            cwd=workdir, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline, killed = time.monotonic() + 240, None
    while killed is None and time.monotonic() < deadline and proc.poll() is None:
        workers = [int(p) for p in subprocess.run(["pgrep", "-f", "^ray::run_job"],
                                                  capture_output=True, text=True).stdout.split()
                   if _descends_from(int(p), proc.pid)]  # ours, not another test's
        if workers:
            time.sleep(0.3)
            try:
                os.kill(workers[0], signal.SIGKILL)
                killed = workers[0]
            except ProcessLookupError:  # that worker ended meanwhile: look again
                pass
        time.sleep(0.05)
    out, err = proc.communicate(timeout=300)
    assert killed is not None, err
    assert (proc.returncode, out) == (3, "")
    assert err.count("\n") == 1 and "--backend ray: 1 job did not finish" in err
    assert "run the same command with --resume" in err
    kept = len(list((workdir / "out" / "jobs").iterdir()))
    assert kept == 3
    resumed = pipeline.sweep(path, pipeline.SweepOptions(out="out", resume=True))
    assert resumed.ran == 1


def _descends_from(pid: int, ancestor: int) -> bool:
    """Whether process `pid` is a descendant of `ancestor` (Ray's workers are the raylet's
    children, and the raylet the sweep's)."""
    while pid > 1:
        if pid == ancestor:
            return True
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            return False
        pid = int(stat[stat.rfind(")") + 2:].split()[1])
    return False
