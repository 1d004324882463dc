"""The deceptive path-planning benchmark: every method on every problem of a `.GR` file.

docs/method.md section 17 and docs/formats.md section 11: `results.csv` (one row per problem
and method), `paths/K-METHOD.json` (the waypoints) and `summary.md`, written as a result folder
(docs/formats.md section 7). Everything is read and checked before any planning.
"""

from __future__ import annotations

import csv
import io
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dubious_sim.errors import DubiousError, InputError, ScenarioError
from dubious_sim.observers import dpp_measures
from dubious_sim.observers.dpp_measures import GridTruth, Measures
from dubious_sim.outputs import write_atomic
from dubious_sim.planning import deceptive_grid, dpp_direct
from dubious_sim.world import movingai, scenario_file
from dubious_sim.world.scenario import Scenario

METHODS = ("pi_d1", "pi_d2", "pi_d3", "pi_d4", "direct", "dubious")
"""The methods, in the order rows are written."""
COLUMNS = ("problem", "map", "method", "cost_ratio", "ldp", "density",
           *(f"truthful_{p}" for p in dpp_measures.PERCENTS))
"""results.csv's columns."""
MAX_RUNS = 2000
"""Hard cap on problems x methods (docs/formats.md section 6): 2000 direct runs on the public
100 x 100 maze took 493 s and 180 MB at a load of 1.0 on the 2-core machine."""
MAX_WORK = 1.2e8
"""Hard cap on the benchmark's work (docs/formats.md section 6), summed over the problems:
the map's cells (the four pi_d strategies, always searched), three times the cells with
`direct`, plus `DUBIOUS_WORK` with `dubious`. 2.6 to 3.6 us a unit on the 2-core machine, so
5 to 7 minutes at the cap: 7 problems on a 4096 x 4096 map, pi_d strategies only, 426 s and
1.7 GB at a load of 1.0 to 2.4; 47 on 49_low with every method 368 s at 2.4 to 3.1."""
DUBIOUS_WORK = 2.5e6
"""One `dubious` plan in `MAX_WORK` units: 1.4 to 5.7 s a problem measured on the public maps
(49_low's 38 boxes the slowest), counted as 6.5 s whether or not it plans."""


@dataclass(frozen=True)
class Row:
    """One method on one problem."""

    problem: int
    """K, the problem's number in the file (1-based after the header)."""
    map: str
    """The map's name."""
    method: str
    """One of `METHODS`."""
    measures: Measures | None
    """The path's measures; None when the method could not plan the problem (`note` says
    why)."""
    waypoints: np.ndarray | None
    """The path, shape (N, 2), [m]; None with `measures`."""
    note: str = ""
    """Why there is no path, or what the direct planner kept."""
    versus: Measures | None = None
    """For `direct`: the measures of the pi_d strategy its budget came from."""
    cost: float = 0.0
    """For `direct`: its path's cost, and `versus_cost` the reference's, [m]."""
    versus_cost: float = 0.0
    """The reference's cost, [m]."""


@dataclass(frozen=True)
class Benchmark:
    """Every row, and the direct planner's tally."""

    rows: tuple[Row, ...]
    """In problem order, then `METHODS` order."""
    elapsed_s: float
    """Wall time, [s]."""
    skipped: tuple[str, ...] = field(default=())
    """Problems not planned, one line each (only those a `--problems` choice left out)."""


def select(spec: str | None, count: int) -> list[int]:
    """The problems a `--problems` value names ("1-24,33-40"), all when None.

    Raises:
        InputError: a malformed range or a number outside 1..count.
    """
    if spec is None:
        return list(range(1, count + 1))
    chosen: list[int] = []
    for part in spec.split(","):
        low, dash, high = part.strip().partition("-")
        if not movingai.plain_integer(low) or (dash and not movingai.plain_integer(high)):
            raise InputError(f"dubious-sim dpp: argument --problems: {spec[:60]!r}: expected "
                             "numbers and ranges such as 1-24,33-40 (numbers of at most "
                             f"{movingai.MAX_DIGITS} digits)")
        a, b = int(low), int(high or low)
        if not 1 <= a <= b <= count:
            raise InputError(f"dubious-sim dpp: argument --problems: {part.strip()[:60]!r}: "
                             f"expected problems in 1..{count}")
        chosen.extend(k for k in range(a, b + 1) if k not in chosen)
    return chosen


def methods_of(spec: str | None) -> tuple[str, ...]:
    """The methods a `--methods` value names, in `METHODS` order; all when None."""
    if spec is None:
        return METHODS
    names = [m.strip() for m in spec.split(",") if m.strip()]
    for name in names:
        if name not in METHODS:
            raise InputError(f"dubious-sim dpp: argument --methods: {name[:60]!r}: expected "
                             f"one of {', '.join(METHODS)}")
    if not names:
        raise InputError("dubious-sim dpp: argument --methods: expected one or more of "
                         f"{', '.join(METHODS)}")
    return tuple(m for m in METHODS if m in names)


@dataclass(frozen=True)
class Job:
    """A checked problem, ready to plan."""

    problem: movingai.Problem
    grid: movingai.GridMap
    scenario: Scenario | None
    """The problem as a scenario (for `dubious`), None when it cannot be one."""
    why_not: str
    """Why there is no scenario."""


def prepare(problems: str | Path, maps: str | Path, methods: Sequence[str],
            chosen: str | None = None) -> list[Job]:
    """Read and check every chosen problem and its map, before any planning.

    Raises:
        ScenarioError: a bad problem file, a map missing or malformed, a problem off its map.
    """
    listed = movingai.read_problems(problems)
    folder = Path(maps)
    try:
        is_folder = folder.is_dir()
    except OSError as exc:
        raise InputError(f"{folder}: cannot read: {exc.strerror}; expected --maps DIR holding "
                         "the .map files") from None
    if not is_folder:
        raise InputError(f"{folder}: not a folder; expected --maps DIR holding the .map files")
    grids: dict[str, movingai.GridMap] = {}
    jobs = []
    picked = select(chosen, len(listed))
    check_runs(problems, len(picked), methods)
    work = 0.0
    for k in picked:
        problem = listed[k - 1]
        name = problem.map_name
        if name not in grids:
            path = folder / f"{name}.map"
            try:  # a folder it may not search, a name too long: one line, not a traceback
                there = path.is_file()
            except OSError as exc:
                raise ScenarioError(f"{problems}: line {problem.line}: map {name[:60]!r}: "
                                    f"cannot read {path}: {exc.strerror}") from None
            if not there:
                raise ScenarioError(f"{problems}: line {problem.line}: map {name!r}: no file "
                                    f"{path}; expected it in --maps {folder}")
            grids[name] = movingai.read_map(path)
        work += problem_work(grids[name], methods)
        check_work(problems, problem, work)
        movingai.check_problem(grids[name], problem, str(problems))
        scenario, why = None, ""
        if "dubious" in methods:
            doc = movingai.scenario_document(grids[name], problem, source=Path(problems).name)
            try:
                scenario = scenario_file.ScenarioParser(f"{problems}:{k}").scenario(doc)
            except ScenarioError as exc:
                why = str(exc).split(": ", 1)[-1]
        jobs.append(Job(problem, grids[name], scenario, why))
    return jobs


def check_runs(problems: str | Path, count: int, methods: Sequence[str]) -> None:
    """Refuse, before any map is read, more than `MAX_RUNS` problems x methods.

    Raises:
        InputError: one line naming the file, the count and the cap.
    """
    runs = count * len(methods)
    if runs > MAX_RUNS:
        raise InputError(f"{problems}: problems x methods: {count} x {len(methods)} = {runs} "
                         f"given; at most {MAX_RUNS} (hard cap); choose fewer with --problems "
                         "or --methods")


def problem_work(grid: movingai.GridMap, methods: Sequence[str]) -> float:
    """One problem's work on `grid` with `methods`, in `MAX_WORK` units."""
    cells = float(grid.width * grid.height)
    return (cells * (3 if "direct" in methods else 1)
            + (DUBIOUS_WORK if "dubious" in methods else 0.0))


def check_work(problems: str | Path, problem: movingai.Problem, work: float) -> None:
    """Refuse, as soon as the sum passes it and before any planning, work past `MAX_WORK`.

    Raises:
        InputError: one line naming the file, the line reached, the work and the cap.
    """
    if work > MAX_WORK:
        raise InputError(f"{problems}: line {problem.line}: dpp work {work:.6g} given (map "
                         f"cells, x 3 with direct, + {DUBIOUS_WORK:.2g} per dubious plan, over "
                         f"the problems so far); at most {MAX_WORK:.2g} (hard cap, 5 to 7 "
                         "minutes); choose fewer problems with --problems, smaller maps or "
                         "fewer --methods")


def run(jobs: Sequence[Job], methods: Sequence[str], *,
        progress: Callable[[str, int, int], None] | None = None) -> Benchmark:
    """Plan every job with every method and measure the paths."""
    start = time.perf_counter()
    rows: list[Row] = []
    for n, job in enumerate(jobs, start=1):
        p, grid = job.problem, job.grid
        if progress is not None:
            progress(f"problem {p.index} on {grid.name}", n - 1, len(jobs))
        truth = dpp_measures.grid_truth(~grid.blocked, p.start, p.real, p.fakes)
        paths = {name: deceptive_grid.STRATEGIES[name](truth) for name in deceptive_grid.STRATEGIES}
        found: dict[str, Row] = {}
        for name, path in paths.items():
            q = deceptive_grid.waypoints(path.cells, grid.height)
            found[name] = Row(p.index, grid.name, name, dpp_measures.measures(truth, q), q)
        if "direct" in methods:
            found["direct"] = _direct(truth, paths, found, p, grid)
        if "dubious" in methods:
            found["dubious"] = _dubious(job, truth)
        rows.extend(found[m] for m in methods)
    return Benchmark(rows=tuple(rows), elapsed_s=time.perf_counter() - start)


def reference(paths: dict[str, deceptive_grid.GridPath], found: dict[str, Row]) -> str:
    """The pi_d strategy with the latest LDP (ties: the cheaper, then the first)."""
    names = list(deceptive_grid.STRATEGIES)
    best = names[0]
    for name in names[1:]:
        a, b = found[name].measures, found[best].measures
        assert a is not None and b is not None
        if a.ldp > b.ldp + dpp_direct.SLACK or (abs(a.ldp - b.ldp) <= dpp_direct.SLACK
                                                 and paths[name].cost < paths[best].cost
                                                 - dpp_direct.SLACK):
            best = name
    return best


def _direct(truth: GridTruth, paths: dict[str, deceptive_grid.GridPath],
            found: dict[str, Row], p: movingai.Problem, grid: movingai.GridMap) -> Row:
    ref = reference(paths, found)
    result = dpp_direct.plan(truth, paths[ref])
    q = deceptive_grid.waypoints(result.path.cells, grid.height)
    note = f"budget {ref}; kept {'its own path' if result.source == 'direct' else ref}"
    return Row(p.index, grid.name, "direct", result.measures, q, note,
               versus=found[ref].measures, cost=result.path.cost, versus_cost=paths[ref].cost)


def _dubious(job: Job, truth: GridTruth) -> Row:
    p, grid = job.problem, job.grid
    if job.scenario is None:
        return Row(p.index, grid.name, "dubious", None, None, f"not planned: {job.why_not}")
    from dubious_sim.planning import planner  # STOMP's engines load only when asked for

    try:
        plan = planner.plan(job.scenario)
    except DubiousError as exc:
        return Row(p.index, grid.name, "dubious", None, None, f"not planned: {exc}")
    q = np.asarray(plan.waypoints, dtype=float)
    return Row(p.index, grid.name, "dubious", dpp_measures.measures(truth, q), q)


def results_csv(bench: Benchmark) -> str:
    """results.csv: `COLUMNS`, numbers with full precision, truthful as true/false, empty
    fields for a method that did not plan."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(COLUMNS)
    for row in bench.rows:
        m = row.measures
        if m is None:
            writer.writerow([row.problem, row.map, row.method] + [""] * (len(COLUMNS) - 3))
            continue
        writer.writerow([row.problem, row.map, row.method, repr(m.cost_ratio), repr(m.ldp),
                         repr(m.density)] + ["true" if t else "false" for t in m.truthful])
    return out.getvalue()


def path_json(row: Row) -> str:
    """paths/K-METHOD.json: the waypoints, one [x, y] per line."""
    assert row.waypoints is not None
    body = ",\n".join(f"  [{x!r}, {y!r}]" for x, y in row.waypoints.tolist())
    return "[\n" + body + "\n]\n"


@dataclass(frozen=True)
class Tally:
    """How the direct planner did against the pi_d strategy its budget came from."""

    problems: int
    """Problems with a direct row."""
    reached: int
    """Direct's LDP and density at least the reference's, within its cost."""
    improved: int
    """Of those, a path of its own (strictly later LDP or higher density)."""


def tally(bench: Benchmark) -> Tally:
    """Count, per problem, whether direct reached the reference pi_d's LDP and density within
    its cost."""
    reached = improved = problems = 0
    for d in bench.rows:
        if d.method != "direct" or d.measures is None or d.versus is None:
            continue
        problems += 1
        a, b = d.measures, d.versus
        if (a.ldp >= b.ldp - dpp_direct.SLACK and a.density >= b.density - dpp_direct.SLACK
                and d.cost <= d.versus_cost + dpp_direct.SLACK):
            reached += 1
            improved += "its own" in d.note
    return Tally(problems, reached, improved)


def summary_md(bench: Benchmark, *, problems: str, maps: str) -> str:
    """summary.md: the mean measures per method, the direct planner's tally, the notes."""
    methods = [m for m in METHODS if any(r.method == m for r in bench.rows)]
    count = len({r.problem for r in bench.rows})
    lines = [f"# Deceptive path planning: {problems}", "",
             f"{count} problems, maps from {maps}, {bench.elapsed_s:.1f} s. Means over the "
             "problems each method planned; truthful_P is the share of paths truthful at P % "
             "of their length (docs/method.md section 17).", "",
             "| method | planned | cost_ratio | ldp | density | "
             + " | ".join(f"truthful_{p}" for p in dpp_measures.PERCENTS) + " |",
             "|---|---|---|---|---|" + "---|" * len(dpp_measures.PERCENTS)]
    for m in methods:
        done = [r.measures for r in bench.rows if r.method == m and r.measures is not None]
        if not done:
            lines.append(f"| {m} | 0 of {count} |" + " |" * (3 + len(dpp_measures.PERCENTS)))
            continue
        mean = [np.mean([getattr(x, k) for x in done]) for k in ("cost_ratio", "ldp", "density")]
        shares = np.mean([x.truthful for x in done], axis=0)
        lines.append(f"| {m} | {len(done)} of {count} | " + " | ".join(f"{v:.3f}" for v in mean)
                     + " | " + " | ".join(f"{v:.2f}" for v in shares) + " |")
    t = tally(bench)
    if t.problems:
        lines += ["", f"Direct planner: LDP and density at least those of the pi_d strategy "
                  f"with the latest LDP, within its cost, on {t.reached} of {t.problems} "
                  f"problems ({100.0 * t.reached / t.problems:.0f} %); a path of its own on "
                  f"{t.improved}, the reference kept on the others."]
    notes = [f"- problem {r.problem} ({r.map}), {r.method}: {r.note}" for r in bench.rows
             if r.measures is None]
    if notes:
        lines += ["", "Not planned:", "", *notes]
    return "\n".join(lines) + "\n"


def write(bench: Benchmark, work: Path, *, problems: str, maps: str) -> None:
    """Write results.csv, paths/K-METHOD.json (no paths/ when no method planned a path) and
    summary.md into `work` (the hidden folder of `folders.output_folder`)."""
    write_atomic(work / "results.csv", results_csv(bench))
    planned = [row for row in bench.rows if row.waypoints is not None]
    if planned:  # a result folder holds no empty folder (folders.py); none when nothing planned
        (work / "paths").mkdir()
    for row in planned:
        write_atomic(work / "paths" / f"{row.problem}-{row.method}.json", path_json(row))
    write_atomic(work / "summary.md", summary_md(bench, problems=problems, maps=maps))
