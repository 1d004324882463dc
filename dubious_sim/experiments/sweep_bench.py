"""What running a sweep costs beyond its plans: the per-job overhead of the process and Ray
backends, on short jobs, and whether they give the serial rows (docs/method.md section 14).

Run `python -m dubious_sim.experiments.sweep_bench [--jobs N] [--repeats N]`; medians over
repeats, wall-clock, never a timed unit test. The jobs are a generated suite's scenarios, each
with a few seeds, planned by DUBIOUS at 20 iterations of 20 rollouts (a few milliseconds each),
so the plan is small against what the backend adds. A job's own time is the `elapsed_s` its
record reports; the overhead per job is (workers x wall time - the sum of those) / jobs: with
one worker, what the backend adds to each job; with two, also the time a worker waits (the
machine's other load, the last jobs). Each backend's records are written to a sweep folder as
`dubious-sim sweep` writes them.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from dubious_sim.experiments import generate, sweep, sweep_file, sweep_folder, sweep_summary

SEEDS = 4
"""Seeds per scenario: jobs / SEEDS scenarios are generated."""


def _sweep_file(folder: Path, jobs: int) -> sweep_file.Sweep:
    suite = generate.generate(generate.SuiteSettings(count=max(1, jobs // SEEDS), seed=0))
    (folder / "suite").mkdir()
    for g in suite:
        (folder / "suite" / f"{g.name}.toml").write_text(g.text, encoding="utf-8")
    seeds = ", ".join(str(k) for k in range(SEEDS))
    (folder / "sweep.toml").write_text(
        'scenarios = ["suite/*.toml"]\n[grid]\nmethod = ["dubious"]\n'
        f"seed = [{seeds}]\niterations = [20]\nrollouts = [20]\n", encoding="utf-8")
    return sweep_file.load(folder / "sweep.toml")


def _timed(spec: sweep_file.Sweep, out: Path, **backend: Any) -> dict[str, Any]:
    """One backend over every job: wall time, time to the first record, the records."""
    folder = sweep_folder.open_folder(out, spec, resume=False)
    began = time.perf_counter()
    first = None
    records = []
    for record in sweep.run(spec.jobs, **backend):
        records.append(sweep_folder.write_record(folder, record))
        first = first if first is not None else time.perf_counter() - began
    wall = time.perf_counter() - began
    assert first is not None, "no jobs"
    jobs = sum(r["elapsed_s"] for r in records)
    slots = backend.get("workers") or 1  # with W workers, W x wall of worker time was there
    # After the first record the start-up (a pool's fork, Ray's local instance) is behind.
    rest = (slots * (wall - first) - (jobs - records[0]["elapsed_s"])) / max(len(records) - 1, 1)
    return {"wall_s": wall, "first_s": first, "jobs_s": jobs,
            "overhead_per_job_s": (slots * wall - jobs) / len(records),
            "steady_overhead_per_job_s": rest, "records": records}


def _rows(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for r in sorted(records, key=lambda r: r["id"]):
        values = sweep_summary.row(r)
        values.pop("elapsed_s")
        out.append(values)
    return out


def run(*, jobs: int = 100, repeats: int = 3, ray: bool = True) -> dict[str, Any]:
    """Times the backends on `jobs` short jobs.

    Returns:
        {"jobs", "serial", "process_1", "process_2", "ray_2"}: per backend the medians of
        wall_s, first_s (to the first record: start-up plus one job), jobs_s (the jobs' own
        time), overhead_per_job_s and steady_overhead_per_job_s (the same after the first
        record), and `same_rows` (against serial).
    """
    report: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        spec = _sweep_file(Path(tmp), jobs)
        report["jobs"] = len(spec.jobs)
        list(sweep.run(spec.jobs[:2]))  # warm-up: compiled kernels loaded, forked workers too
        backends: dict[str, dict[str, Any]] = {"serial": {"backend": "serial"},
                    "process_1": {"backend": "process", "workers": 1},
                    "process_2": {"backend": "process", "workers": 2}}
        if ray:
            backends["ray_2"] = {"backend": "ray", "workers": 2}
        reference = None
        for name, options in backends.items():
            runs = [_timed(spec, Path(tmp) / f"{name}-{k}", **options) for k in range(repeats)]
            rows = [_rows(r["records"]) for r in runs]
            reference = rows[0] if reference is None else reference
            report[name] = {key: statistics.median(r[key] for r in runs)
                            for key in ("wall_s", "first_s", "jobs_s", "overhead_per_job_s",
                                        "steady_overhead_per_job_s")}
            report[name]["same_rows"] = all(r == reference for r in rows)
    return report


def format_report(report: dict[str, Any]) -> str:
    """The report as text, one backend per line."""
    lines = [f"sweep backends on {report['jobs']} short jobs (medians):"]
    for name in ("serial", "process_1", "process_2", "ray_2"):
        if name in report:
            r = report[name]
            lines.append(f"  {name:10s} wall {r['wall_s']:7.2f} s, first record after "
                         f"{r['first_s']:6.2f} s, jobs' own time {r['jobs_s']:6.2f} s, "
                         f"overhead {r['overhead_per_job_s'] * 1e3:6.1f} ms per job "
                         f"({r['steady_overhead_per_job_s'] * 1e3:5.1f} ms after the first), "
                         f"same rows as serial: {r['same_rows']}")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-ray", action="store_true", help="leave the Ray backend out")
    args = parser.parse_args()
    print(format_report(run(jobs=args.jobs, repeats=args.repeats, ray=not args.no_ray)))


if __name__ == "__main__":
    main()
