"""`sweep`: every job of a grid over scenarios, resumable, on one machine or a Ray cluster."""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from dubious_sim import background, outputs
from dubious_sim.experiments import sweep_file, sweep_folder, sweep_summary
from dubious_sim.world import scenario_file

if TYPE_CHECKING:  # the records only: the engines are imported when a job needs them
    pass

from dubious_sim.commands.common import Progress, ProgressCallback, check_work, report
from dubious_sim.commands.options import SweepOptions


@dataclass(frozen=True)
class SweepResult:
    """What `sweep` made."""

    sweep: sweep_file.Sweep
    """The sweep file, checked, and its jobs."""
    records: tuple[dict, ...]
    """Every job's record, in job order (docs/formats.md section 8)."""
    ran: int
    """Jobs run by this call (the others' records were in the folder already)."""
    failed: int
    """Jobs whose record says "failed"."""
    out: Path
    """The sweep folder, as given."""
    files: tuple[Path, ...]
    """results.csv, summary.md and summary.png, inside `out`."""


SWEEP_FILES = ("results.csv", "summary.md", "summary.png")
"""What `sweep` writes into its folder once every job is done (beside jobs/ and sweep.json)."""


def sweep(source: str | Path, options: SweepOptions, *,
          progress: ProgressCallback | None = None) -> SweepResult:
    """Run a sweep file's jobs and write their results (docs/formats.md section 8).

    Everything is checked before any work: the sweep file, every scenario and override, the
    planning cap of every job, the backend (Ray installed). Each finished job's record is
    written at once, so a sweep that is killed keeps its finished jobs, and `resume` runs only
    the others.
    """
    from dubious_sim.experiments import sweep as backends

    spec = sweep_file.load(source)
    label = scenario_file.printable_label(str(source))
    scenarios = dict(spec.scenarios)
    for job in spec.jobs:
        check_work(sweep_file.apply(scenarios[job.source], job.overrides),
                   f"{label}: {job.source}", baselines=False)
    with backends.session(options.backend, workers=options.workers,
                          address=options.address) as run_jobs:  # Ray reached: then files
        folder = sweep_folder.open_folder(options.out, spec, resume=options.resume)
        done = sweep_folder.finished(folder, spec.jobs) if options.resume else {}
        pending = [job for job in spec.jobs if job.id not in done]
        total, stage = len(spec.jobs), f"sweep {spec.path.name}"
        report(progress, stage, len(done), total)
        began = time.perf_counter()
        ran = 0
        with contextlib.closing(run_jobs(pending)) as finished:
            for record in finished:
                done[record["id"]] = sweep_folder.write_record(folder, record)
                ran += 1
                rate = (time.perf_counter() - began) / ran
                if progress is not None:
                    progress(Progress(stage, len(done), total,
                                      eta_s=rate * (total - len(done))))
    # The job, not an older record, says where its scenario is now (the id is the same).
    records = tuple({**done[job.id], "source": job.source} for job in spec.jobs)
    report(progress, "writing results.csv, summary.md and summary.png")
    title = spec.description or f"Sweep {spec.path.name}"
    outputs.write_atomic(folder / "results.csv", sweep_summary.results_csv(records))
    outputs.write_atomic(folder / "summary.md",
                         sweep_summary.summary_markdown(records, title=title))
    with background.interrupts_deferred():  # matplotlib only where the figure is drawn
        from dubious_sim.review import figures
    found = sweep_summary.groups(records)
    outputs.write_atomic(folder / "summary.png", figures.sweep_figure(
        {g.label: g.objectives for g in found}, {g.label: g.gains for g in found},
        title=title))
    return SweepResult(sweep=spec, records=records, ran=ran,
                       failed=sum(r["status"] != "ok" for r in records), out=Path(options.out),
                       files=tuple(Path(options.out) / name for name in SWEEP_FILES))
