"""Reading a sweep file (docs/formats.md section 8): the scenarios it names, its grid of
overrides, and the jobs they make, each checked before any work. A job carries its scenario's
text, so a worker (on any machine) rebuilds the scenario from the job alone.

A job's id is a hash of its inputs (the scenario's text, the overrides, whether to simulate,
this version), so a record found under that id in a sweep folder is the record of that very job.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dubious_sim import __version__
from dubious_sim.errors import InputError, ScenarioError
from dubious_sim.experiments import bounded_glob
from dubious_sim.observers.models import registry
from dubious_sim.world import files, foreign, scenario_file
from dubious_sim.world.scenario import (
    MAX_ROLLOUT_CELLS,
    STRATEGIES,
    PlannerSettings,
    Scenario,
    planner_problem,
)

SWEEP_KEYS = ("description", "scenarios", "simulate", "grid")
"""The keys of a sweep file (docs/formats.md section 8)."""
GRID_KEYS = ("method", "strategy", "seed", "iterations", "rollouts", "waypoints",
             "temperature", "noise_divisor", "weighting", "normalize", "tolerance",
             "max_length_ratio")
"""What a grid may override: task.strategy and every [planner] setting."""
MAX_JOBS = 100_000
"""Most jobs one sweep holds (hard cap): every job is a file in the sweep folder."""
JOB_FORMAT = "dubious-sim sweep job 1"
"""The `format` of a job record; part of every job's id."""


@dataclass(frozen=True)
class Job:
    """One scenario with one combination of the grid's overrides."""

    id: str
    """Hash of the job's inputs, 16 hex digits: the name of its record file."""
    index: int
    """Position in the sweep (scenario-major, then the grid in file order): the row order."""
    scenario: str
    """The scenario's name."""
    source: str
    """The scenario as the sweep names it: a shipped id or a path relative to the sweep file."""
    text: str
    """The scenario file's TOML text (shipped to workers, which need no files)."""
    overrides: tuple[tuple[str, Any], ...]
    """(key, value) of the grid, in the grid's order."""
    simulate: bool
    """Whether the plan is also timed, tracked and scored as executed."""


@dataclass(frozen=True)
class Sweep:
    """A sweep file, checked, and its jobs."""

    path: Path
    """The sweep file."""
    description: str
    """Free text (the summary's title)."""
    simulate: bool
    """Whether every job simulates its plan."""
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    """(key, values) in file order; the jobs are the Cartesian product."""
    scenarios: tuple[tuple[str, Scenario], ...]
    """(source, scenario) of every scenario named, in order, without overrides."""
    jobs: tuple[Job, ...]
    """Every job, in order."""


def load(path: str | Path) -> Sweep:
    """Read and check a sweep file and every scenario it names, before any work.

    Raises:
        InputError: one line naming the file, the key and what was expected (an unknown key, an
            empty grid, a glob that matches nothing, a bad override, ...).
        ScenarioError: a scenario the sweep names is invalid.
    """
    path = Path(path)
    label = scenario_file.printable_label(str(path))
    parser = scenario_file.ScenarioParser(label)
    data = _read_toml(path, label)
    try:
        top = parser.table(data, "", SWEEP_KEYS)
    except ScenarioError as exc:
        raise InputError(str(exc)) from None
    description = top.get("description", "")
    if not isinstance(description, str):
        raise _fail(parser, "description", description, "expected a string")
    simulate = top.get("simulate", False)
    if not isinstance(simulate, bool):
        raise _fail(parser, "simulate", simulate, "expected true or false")
    grid = _grid(parser, top)  # checks its own size first: a grid past the cap costs nothing
    points = math.prod(len(values) for _, values in grid)
    sources = _scenarios(parser, top, path.parent, points)
    combos = list(itertools.product(*(values for _, values in grid)))
    jobs: list[Job] = []
    for source, s, text in sources:
        for values in combos:
            overrides = tuple(zip((k for k, _ in grid), values, strict=True))
            _check_overrides(label, source, s, overrides)
            jobs.append(Job(id=job_id(text, overrides, simulate), index=len(jobs),
                            scenario=s.name, source=source, text=text, overrides=overrides,
                            simulate=simulate))
    return Sweep(path=path, description=description, simulate=simulate, grid=grid,
                 scenarios=tuple((source, s) for source, s, _ in sources), jobs=tuple(jobs))


def job_id(text: str, overrides: Sequence[tuple[str, Any]], simulate: bool) -> str:
    """The id of a job: SHA-256 of its inputs, the first 16 hex digits."""
    inputs = {"format": JOB_FORMAT, "version": __version__, "scenario": text,
              "overrides": dict(sorted(overrides)), "simulate": simulate}
    digest = hashlib.sha256(json.dumps(inputs, sort_keys=True).encode("utf-8"))
    return digest.hexdigest()[:16]


def scenario_of(job: Job) -> Scenario:
    """The job's scenario with its overrides applied."""
    s = scenario_file.loads(job.text, label=job.source)
    return apply(s, job.overrides)


def apply(s: Scenario, overrides: Sequence[tuple[str, Any]]) -> Scenario:
    """`s` with a grid point's overrides: `strategy` replaces task.strategy, every other key
    the [planner] setting of that name."""
    values = dict(overrides)
    strategy = values.pop("strategy", s.strategy)
    settings = dataclasses.replace(s.planner, **values) if values else s.planner
    return dataclasses.replace(s, planner=settings, strategy=strategy)


def _read_toml(path: Path, label: str) -> dict[str, Any]:
    import tomllib

    try:
        raw = files.read_bounded(path, scenario_file.MAX_FILE_BYTES)
    except FileNotFoundError:
        raise InputError(f"{label}: no such file; expected a sweep file (TOML)") from None
    except OSError as exc:
        raise InputError(f"{label}: cannot read: {exc.strerror}") from None
    except files.ReadRefused as exc:
        if exc.size is None:
            raise InputError(f"{label}: {exc}; expected a sweep file (TOML)") from None
        raise InputError(f"{label}: {exc.size}; a sweep file may hold at most "
                         f"{scenario_file.MAX_FILE_BYTES} (hard cap)") from None
    try:
        return tomllib.loads(raw.decode("utf-8-sig"))
    except UnicodeDecodeError:
        raise InputError(f"{label}: not UTF-8 text; expected a sweep file (TOML)") from None
    except (tomllib.TOMLDecodeError, RecursionError, ValueError) as exc:
        raise InputError(f"{label}: not valid TOML: {exc}") from None


def _fail(parser: scenario_file.ScenarioParser, where: str, value: Any,
          expected: str) -> InputError:
    return InputError(str(parser.fail(where, value, expected)))


def _scenarios(parser: scenario_file.ScenarioParser, top: dict[str, Any], base: Path,
               points: int) -> list[tuple[str, Scenario, str]]:
    """(source, scenario, text) of every scenario named, in order, each file once; a glob's
    matches sorted. Names must be unique: rows are compared by scenario. More scenarios than
    the job cap allows with the grid's `points` are refused as soon as they are found, before
    any is read, and a glob's walk stops there."""
    if "scenarios" not in top:
        raise InputError(f"{parser.label}: scenarios: missing; expected a list of shipped ids, "
                         "paths and globs (relative to the sweep file)")
    entries = top["scenarios"]
    if not isinstance(entries, list) or not entries:
        raise _fail(parser, "scenarios", entries, "expected a non-empty list of shipped ids, "
                    "paths and globs")
    most = MAX_JOBS // points
    seen_files: set[Path] = set()
    named: list[tuple[str, str, str, Path | None]] = []  # where, entry, source, file
    for k, entry in enumerate(entries):
        where = f"scenarios[{k}]"
        if not isinstance(entry, str) or not entry:
            raise _fail(parser, where, entry, "expected a shipped id, a path or a glob")
        for source, file in _resolve(parser, where, entry, base, most - len(named) + 1):
            if file is not None:
                if file.resolve() in seen_files:
                    continue
                seen_files.add(file.resolve())
            named.append((where, entry, source, file))
            if len(named) > most:
                raise InputError(f"{parser.label}: scenarios: more than {most} scenarios x "
                                 f"{points} grid points = more than {MAX_JOBS} jobs; at most "
                                 f"{MAX_JOBS} (hard cap)")
    found: list[tuple[str, Scenario, str]] = []
    names: dict[str, str] = {}
    for where, entry, source, file in named:
        # Read once: the text parsed is the text shipped to the workers.
        text = (scenario_file.shipped_text(source) if file is None
                else foreign.convert(file).text if file.suffix.lower() == ".json"
                else scenario_file.read_text(file))  # workers read TOML text
        label = (scenario_file.printable_label(str(file)) if file is not None
                 else f"{source}.toml")
        s = scenario_file.loads(text, label=label)
        registry.check_scenario(s, label)
        if s.name in names:
            raise _fail(parser, where, entry, f"{source} has the name {s.name!r}, as "
                        f"{names[s.name]} has; scenario names must be unique in a sweep")
        names[s.name] = source
        found.append((source, s, text))
    return found


def _resolve(parser: scenario_file.ScenarioParser, where: str, entry: str,
             base: Path, most: int) -> list[tuple[str, Path | None]]:
    """(source, file) for one entry: a glob's matches (at most `most`: the walk stops
    there, and a walk past `bounded_glob.MAX_VISITED` directory entries is refused), a file
    (relative to `base`), or a shipped id (file None)."""
    if bounded_glob.has_magic(entry):
        pattern = entry if os.path.isabs(entry) else str(base / entry)
        found = (Path(m) for m in bounded_glob.iglob(pattern))
        try:
            matches = sorted(itertools.islice((m for m in found if m.is_file()), most))
        except bounded_glob.TooManyEntries as exc:  # the walk bounded, not only its matches
            raise _fail(parser, where, entry, f"its walk lists more than {exc.limit} "
                        f"directory entries; a glob may list at most {exc.limit} (hard cap): "
                        "name a narrower folder") from None
        if not matches:
            raise _fail(parser, where, entry, f"matches no file (relative to {base}/)")
        return [(_shown(m, base), m) for m in matches]
    file = Path(entry) if os.path.isabs(entry) else base / entry
    if file.exists() or entry not in scenario_file.shipped_ids():
        if not file.is_file():
            raise _fail(parser, where, entry, f"no such file (relative to {base}/) or shipped "
                        f"scenario (shipped: {', '.join(scenario_file.shipped_ids())})")
        return [(_shown(file, base), file)]
    return [(entry, None)]


def _shown(file: Path, base: Path) -> str:
    """A file as the sweep names it: relative to the sweep file's folder when inside it."""
    try:
        return str(file.relative_to(base)) if base != Path() else str(file)
    except ValueError:
        return str(file)


def _grid(parser: scenario_file.ScenarioParser,
          top: dict[str, Any]) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    if "grid" not in top:
        raise InputError(f"{parser.label}: grid: missing; expected a [grid] table of overrides "
                         f"({', '.join(GRID_KEYS)}), each a list of values")
    try:
        table = parser.table(top["grid"], "grid", GRID_KEYS)
    except ScenarioError as exc:
        raise InputError(str(exc)) from None
    if not table:
        raise InputError(f"{parser.label}: grid: empty; expected at least one override "
                         f"({', '.join(GRID_KEYS)}) with a list of values")
    lists = {key: raw if isinstance(raw, list) else [raw] for key, raw in table.items()}
    points = math.prod(len(values) for values in lists.values())
    if points > MAX_JOBS:  # before any value is looked at: a million seeds cost nothing
        raise InputError(f"{parser.label}: grid: " + " x ".join(
            str(len(v)) for v in lists.values()) + f" = {points} grid points; at most "
            f"{MAX_JOBS} jobs (hard cap)")
    grid = []
    for key, values in lists.items():
        if not values:
            raise _fail(parser, f"grid.{key}", table[key], "expected a non-empty list of values")
        checked: list[Any] = []
        seen: set[Any] = set()
        for i, value in enumerate(values):
            problem = (None if value in STRATEGIES else f"expected one of {', '.join(STRATEGIES)}"
                       ) if key == "strategy" else planner_problem(key, value)
            if problem is not None:
                raise _fail(parser, f"grid.{key}[{i}]", value, problem)
            if isinstance(getattr(PlannerSettings(), key, None), float):
                value = float(value)  # 1 and 1.0 are one setting, and one job id
            if value in seen:  # a set: 1 and 1.0 are one, as == says
                raise _fail(parser, f"grid.{key}[{i}]", value, "repeated; expected distinct "
                            "values")
            seen.add(value)
            checked.append(value)
        grid.append((key, tuple(checked)))
    return tuple(grid)


def _check_overrides(label: str, source: str, s: Scenario,
                     overrides: tuple[tuple[str, Any], ...]) -> None:
    """The rules a scenario file's [planner] table is held to that involve the scenario."""
    settings = apply(s, overrides).planner
    cells = settings.rollouts * settings.waypoints * (len(s.observers) + 2)
    if cells > MAX_ROLLOUT_CELLS:
        raise InputError(f"{label}: grid gives {source} rollouts x waypoints x (observers + 2) "
                         f"= {cells}; at most {MAX_ROLLOUT_CELLS} (hard cap)")
