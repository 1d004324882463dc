"""`sweep`: every job of a grid over scenarios, resumable, on one machine or a Ray cluster."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from dubious_sim.experiments import sweep_file, sweep_folder, sweep_run
from dubious_sim.world import scenario_file

if TYPE_CHECKING:  # the records only: the engines are imported when a job needs them
    pass

from dubious_sim.commands.common import Progress, ProgressCallback, check_work, report
from dubious_sim.commands.options import SweepOptions


@dataclass(frozen=True)
class SweepResult:
    """What `sweep` made. The records stay in the folder (a large sweep's would fill memory):
    `records` reads them back, one at a time."""

    sweep: sweep_file.Sweep
    """The sweep file, checked, and its jobs."""
    ran: int
    """Jobs run by this call (the others' records were in the folder already)."""
    failed: int
    """Jobs whose record says "failed"."""
    first_failure: dict | None
    """The first failed job's record in job order, or None."""
    out: Path
    """The sweep folder, as given."""
    files: tuple[Path, ...]
    """results.csv, summary.md and summary.png, inside `out`."""

    @property
    def jobs(self) -> int:
        """Jobs in the sweep."""
        return len(self.sweep.jobs)

    @property
    def records(self) -> tuple[dict, ...]:
        """Every job's record, in job order (docs/formats.md section 8), read from the
        folder: all of them in memory at once, so for a small sweep; `iter_records` streams."""
        return tuple(self.iter_records())

    def iter_records(self) -> Iterator[dict]:
        """Every job's record, in job order, read from the folder one at a time."""
        return sweep_run.records(self.sweep, Path(self.out))


SWEEP_FILES = sweep_run.FILES
"""What `sweep` writes into its folder once every job is done (beside jobs/ and sweep.json)."""


def sweep(source: str | Path, options: SweepOptions, *,
          progress: ProgressCallback | None = None) -> SweepResult:
    """Run a sweep file's jobs and write their results (docs/formats.md section 8).

    Everything is checked before any work: the sweep file, every scenario and override, the
    planning cap of every job, the backend (Ray installed, --workers within the machine's
    `sweep.max_workers`), the folder (with `resume` it must exist). Each finished job's record
    is written at once, so a sweep that is killed keeps its finished jobs, and `resume` runs
    only the others; no more than one record is held at a time.

    Raises:
        WorkerLostError: a worker died (exit status 3); the finished records are kept.
    """
    from dubious_sim.experiments import sweep as backends

    spec = sweep_file.load(source)
    label = scenario_file.printable_label(str(source))
    scenarios = dict(spec.scenarios)
    for job in spec.jobs:
        check_work(sweep_file.apply(scenarios[job.source], job.overrides),
                   f"{label}: {job.source}", baselines=False)
    stage = f"sweep {spec.path.name}"

    def jobs_done(done: int, total: int, eta_s: float | None) -> None:
        if progress is not None:
            progress(Progress(stage, done, total, eta_s=eta_s))

    with backends.session(options.backend, workers=options.workers,
                          address=options.address) as run_jobs:  # Ray reached: then files
        folder = sweep_folder.open_folder(options.out, spec, resume=options.resume)
        ran = sweep_run.run_jobs(spec, folder, run_jobs, resume=options.resume,
                                 report=jobs_done)
    report(progress, "writing results.csv, summary.md and summary.png")
    outcome = sweep_run.write_results(spec, folder, ran)
    return SweepResult(sweep=spec, ran=ran, failed=outcome.failed,
                       first_failure=outcome.first_failure, out=Path(options.out),
                       files=tuple(Path(options.out) / name for name in SWEEP_FILES))
