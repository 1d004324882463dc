"""`dpp`: the deceptive path-planning benchmark on a .GR problem file (docs/method.md section
17, docs/formats.md section 11)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from dubious_sim import folders
from dubious_sim.commands.common import ProgressCallback, report
from dubious_sim.experiments import dpp as benchmark

DPP_FILES = ("results.csv", "paths", "summary.md")
"""What a dpp folder holds (paths/ one K-METHOD.json per problem and method)."""


@dataclass(frozen=True)
class DppOptions:
    """How to run the benchmark."""

    methods: str | None = None
    """Comma-separated methods (`experiments.dpp.METHODS`); None: every one."""
    problems: str | None = None
    """Which problems, e.g. "1-24,33-40"; None: every one."""
    force: bool = False
    """Replace an existing output folder (one this tool wrote)."""


@dataclass(frozen=True)
class DppResult:
    """What `dpp` made."""

    bench: benchmark.Benchmark
    """Every row."""
    tally: benchmark.Tally
    """The direct planner against the best pi_d."""
    methods: tuple[str, ...]
    """The methods run."""
    out: Path
    """The output folder, as given."""


def dpp(problems: str | Path, maps: str | Path, out: str | Path,
        options: DppOptions | None = None, *,
        progress: ProgressCallback | None = None) -> DppResult:
    """Every method on every chosen problem; writes `out`/results.csv, paths/, summary.md.

    Everything is read and checked before the folder is made and any planning starts.

    Raises:
        ScenarioError: a bad problem file or map, a problem off its map or on a blocked cell.
        InputError: a bad --methods or --problems value.
        OutputError: `out` cannot be used.
    """
    options = DppOptions() if options is None else options
    methods = benchmark.methods_of(options.methods)
    jobs = benchmark.prepare(problems, maps, methods, options.problems)

    def tell(text: str, done: int, total: int) -> None:
        report(progress, text, done, total)

    with folders.output_folder(out, force=options.force) as work:
        result = benchmark.run(jobs, methods, progress=tell)
        benchmark.write(result, work, problems=str(problems), maps=str(maps))
    return DppResult(bench=result, tally=benchmark.tally(result), methods=methods,
                     out=Path(out))
