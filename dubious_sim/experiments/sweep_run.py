"""A sweep from its file to its results (docs/formats.md section 8): the jobs not yet in the
folder run on a backend, each record written as it comes back, then results.csv, summary.md
and summary.png from the records on disk.

Nothing holds every record: `--resume` checks one record at a time, the run loop keeps none,
and the results are built in two streaming passes over jobs/ (the first keeps a few hundred
bytes per job for the summary's statistics, `sweep_summary.brief`; the second writes
results.csv row by row), so a sweep at the 100 000-job cap needs tens of megabytes, not the
gigabytes its records take on disk.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dubious_sim import background
from dubious_sim.errors import OutputError, WorkerLostError
from dubious_sim.experiments import sweep_folder, sweep_summary
from dubious_sim.experiments.sweep_file import Job, Sweep
from dubious_sim.outputs import write_atomic, write_atomic_chunks

FILES = ("results.csv", "summary.md", "summary.png")
"""What a sweep writes into its folder once every job is done (beside jobs/ and sweep.json)."""

Report = Callable[[int, int, "float | None"], None]
"""Called with (jobs done, jobs in all, estimated seconds left or None) as jobs finish."""


@dataclass(frozen=True)
class Outcome:
    """What a sweep made, without its records (they are in the folder)."""

    jobs: int
    """Jobs in the sweep."""
    ran: int
    """Jobs run by this call (the others' records were in the folder already)."""
    failed: int
    """Jobs whose record says "failed"."""
    first_failure: dict[str, Any] | None
    """The first failed job's record, in job order (its source as the sweep names it now);
    None when none failed."""


def run_jobs(spec: Sweep, folder: Path, runner: Callable[[list[Job]], Any], *,
             resume: bool, report: Report | None = None) -> int:
    """Run the jobs whose whole record is not in `folder` (all of them unless `resume`),
    writing each record as it comes back; returns how many ran.

    Raises:
        WorkerLostError: a worker died; every record that came back is on disk, and the
            message says to re-run with --resume (the jobs that did not finish run then).
    """
    done = sweep_folder.finished(folder, spec.jobs) if resume else set()
    pending = [job for job in spec.jobs if job.id not in done]
    total, finished = len(spec.jobs), len(done)
    if report is not None:
        report(finished, total, None)
    began, ran = time.perf_counter(), 0
    try:
        with contextlib.closing(runner(pending)) as records:
            for record in records:
                sweep_folder.write_record(folder, record)
                ran += 1
                finished += 1
                if report is not None:
                    rate = (time.perf_counter() - began) / ran
                    report(finished, total, rate * (total - finished))
    except WorkerLostError as exc:
        raise WorkerLostError(
            f"{folder}: the sweep stopped: {exc}; the records of the {finished} of {total} "
            f"jobs that finished are kept in {folder}/jobs: run the same command with --resume "
            "to run the rest") from None
    return ran


def write_results(spec: Sweep, folder: Path, ran: int) -> Outcome:
    """results.csv, summary.md and summary.png from the records in `folder`, each written
    atomically, in two streaming passes over jobs/.

    Raises:
        OutputError: a record vanished or changed meanwhile (someone else writes into the
            folder); one line.
    """
    briefs, observers, simulated = [], 0, False
    failed, first = 0, None
    for record in records(spec, folder):
        briefs.append(sweep_summary.brief(record))
        if record["metrics"]:
            observers = max(observers, len(record["metrics"]["observers"]))
        simulated = simulated or record["simulate"]
        if record["status"] != "ok":
            failed += 1
            if first is None:
                first = record
    head = sweep_summary.header(simulated, observers)
    write_atomic_chunks(folder / FILES[0], sweep_summary.csv_lines(
        head, records(spec, folder)))
    title = spec.description or f"Sweep {spec.path.name}"
    write_atomic(folder / FILES[1], sweep_summary.summary_markdown(briefs, title=title))
    with background.interrupts_deferred():  # matplotlib only where the figure is drawn
        from dubious_sim.review import figures
    found = sweep_summary.groups(briefs)
    write_atomic(folder / FILES[2], figures.sweep_figure(
        {g.label: g.objectives for g in found}, {g.label: g.gains for g in found},
        title=title))
    return Outcome(jobs=len(spec.jobs), ran=ran, failed=failed, first_failure=first)


def records(spec: Sweep, folder: Path) -> Iterator[dict[str, Any]]:
    """Every job's record from `folder`, in job order, one at a time (the job, not an older
    record, says where its scenario is now: the id is the same).

    Raises:
        OutputError: a record is missing or not whole (another command wrote into the
            folder meanwhile).
    """
    for job in spec.jobs:
        record = sweep_folder.read_record(folder, job)
        if record is None:
            raise OutputError(f"{folder}/jobs/{job.id}.json: missing or not whole after the "
                              "sweep wrote it (is another command writing into the folder?); "
                              "run the sweep again with --resume")
        yield {**record, "source": job.source}
