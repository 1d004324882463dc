"""File formats (docs/formats.md sections 2-4): waypoint files in (through the one bounded
reader, `world.files.read_bounded`), metrics, plan.json, trajectory.csv and tracking.json out,
and the one atomic writer of every output file.

Kept out of `cli.py` (argument parsing only) and `pipeline.py` (wiring only) so that every
command reads and writes the same formats the same way.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import os
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dubious_sim.errors import InputError, OutputError
from dubious_sim.observers import dpp_measures
from dubious_sim.observers import metrics as metrics_
from dubious_sim.observers import outcomes as outcomes_
from dubious_sim.observers.objectives import OBJECTIVE_OF_STRATEGY
from dubious_sim.observers.scores import Evaluation
from dubious_sim.planning.direct import DirectResult
from dubious_sim.planning.planner import Candidate, Plan
from dubious_sim.world.files import ReadRefused, name_head, read_bounded
from dubious_sim.world.scenario import MAX_WAYPOINTS, PlannerSettings, Scenario

if TYPE_CHECKING:  # the records only: importing tracking would load MuJoCo
    from dubious_sim.execution.tracking import TrackingLog, TrackingSummary

ENDPOINT_TOLERANCE = 1e-6
"""A path's first and last waypoints may differ from S and G_R by this much, relative, [m]."""


@dataclass(frozen=True)
class WaypointsFile:
    """A path read for `evaluate` (docs/formats.md section 2)."""

    waypoints: np.ndarray
    """Waypoints, shape (N, 2), [m]."""
    scenario: str | None
    """The `scenario` a plan.json names (its text, shortened for messages); None for a plain
    list of [x, y] or a plan.json without one."""


def max_waypoints_file_bytes(scenario: Scenario) -> int:
    """The largest waypoints file `evaluate` reads for `scenario`, [bytes].

    Generous for any plan.json this tool writes for it (every belief row at the waypoint cap,
    each number at its longest), and checked before the file is parsed, so a huge file costs
    neither the time nor the memory of parsing it.
    """
    numbers = MAX_WAYPOINTS * (2 + len(scenario.observers) * (len(scenario.goals) + 1))
    return 2**20 + _BYTES_PER_NUMBER * numbers


_BYTES_PER_NUMBER = 32  # "-1.2345678901234567e-300, " with room for indentation
_SHOWN = 60  # an offending value is shown in a message up to this many characters


def _shown(value: Any) -> str:
    """A JSON value for a one-line message, cut short (it may be megabytes long)."""
    try:
        text = json.dumps(value)
    except (ValueError, RecursionError):
        text = "..."
    return text if len(text) <= _SHOWN else text[:_SHOWN - 3] + "..."


def read_waypoints(path: str | Path, scenario: Scenario) -> np.ndarray:
    """The waypoints of `read_waypoints_file`, shape (N, 2), [m]."""
    return read_waypoints_file(path, scenario).waypoints


def read_waypoints_file(path: str | Path, scenario: Scenario) -> WaypointsFile:
    """Read a path for `evaluate`: a JSON list of [x, y], or a plan.json with "waypoints".

    The path must run from the scenario's start to its true goal inside the bounds
    (docs/method.md section 1). Only a regular file is read, its size checked before it is
    read (`max_waypoints_file_bytes`, `read_bounded`).

    Raises:
        InputError: one line naming the file, the entry and what was expected.
    """
    label = str(path) if str(path).isprintable() else repr(str(path))
    limit = max_waypoints_file_bytes(scenario)
    try:
        raw = read_bounded(path, limit)
    except FileNotFoundError:
        raise InputError(f"{label}: no such file; expected a JSON waypoints file") from None
    except OSError as exc:
        raise InputError(f"{label}: cannot read: {exc.strerror}") from None
    except ReadRefused as exc:
        if exc.size is None:
            raise InputError(f"{label}: {exc}; expected a JSON waypoints file") from None
        raise InputError(f"{label}: {exc.size}; a waypoints file for this scenario may hold "
                         f"at most {limit} (hard cap)") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{label}: not UTF-8 text; expected a JSON waypoints file") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{label}: not valid JSON: {exc}") from None
    except RecursionError:
        raise InputError(f"{label}: not valid JSON: nested too deeply") from None
    except ValueError:  # int() past sys.get_int_max_str_digits()
        raise InputError(f"{label}: not valid JSON: a number has too many digits") from None
    where, planned_for = "waypoints", None
    if isinstance(data, dict):
        if "waypoints" not in data:
            raise InputError(f"{label}: no 'waypoints' key; expected a JSON list of [x, y] "
                             "or a plan.json")
        if "scenario" in data:
            name = data["scenario"]
            planned_for = name if isinstance(name, str) else _shown(name)
            if not planned_for.isprintable() or len(planned_for) > 100:
                planned_for = _shown(planned_for)
        data = data["waypoints"]
    else:
        where = "<top level>"
    if not isinstance(data, list) or not 3 <= len(data) <= MAX_WAYPOINTS:
        count = len(data) if isinstance(data, list) else type(data).__name__
        raise InputError(f"{label}: {where}: got {count}; expected a list of 3 to "
                         f"{MAX_WAYPOINTS} [x, y] pairs")
    points = np.empty((len(data), 2))
    for i, item in enumerate(data):
        ok = isinstance(item, list) and len(item) == 2 and all(_finite(v) for v in item)
        if not ok:
            raise InputError(f"{label}: waypoints[{i}] = {_shown(item)}: expected [x, y] "
                             "with finite numbers")
        points[i] = item
    return WaypointsFile(waypoints=check_path(points, scenario, label=label),
                         scenario=planned_for)


def check_path(points: np.ndarray, scenario: Scenario, *, label: str = "path") -> np.ndarray:
    """A path `evaluate` accepts: (N, 2) finite, 3 <= N <= the cap, inside the bounds, from
    the scenario's start to its true goal (docs/method.md section 1).

    Returns:
        The path as a new float array, shape (N, 2), [m].

    Raises:
        InputError: one line naming `label`, the waypoint and what was expected.
    """
    points = np.array(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2 or not 3 <= len(points) <= MAX_WAYPOINTS:
        raise InputError(f"{label}: shape {points.shape}; expected (N, 2) with 3 <= N <= "
                         f"{MAX_WAYPOINTS}")
    bad = np.flatnonzero(~np.isfinite(points).all(axis=1))
    if len(bad):
        raise InputError(f"{label}: waypoints[{bad[0]}] = {points[bad[0]].tolist()}: expected "
                         "[x, y] with finite numbers")
    xmin, ymin, xmax, ymax = scenario.bounds
    for i, (x, y) in enumerate(points):
        if not (xmin <= x <= xmax and ymin <= y <= ymax):
            raise InputError(f"{label}: waypoints[{i}] = [{x:g}, {y:g}]: must lie inside the "
                             f"bounds {list(scenario.bounds)}")
    scale = ENDPOINT_TOLERANCE * (1.0 + max(abs(v) for v in scenario.bounds))
    for i, target, name in ((0, np.asarray(scenario.start), "the start"),
                            (len(points) - 1, scenario.goal_position, "the true goal")):
        if np.hypot(*(points[i] - target)) > scale:
            raise InputError(f"{label}: waypoints[{i}] = [{points[i][0]:g}, {points[i][1]:g}]: "
                             f"must equal {name} [{target[0]:g}, {target[1]:g}]")
    return points


def _finite(value: Any) -> bool:
    """A JSON number that is a finite float (an int past float range is not)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def metrics(scenario: Scenario, evaluation: Evaluation, index: tuple[int, ...] = (), *,
            waypoints: np.ndarray | None = None) -> dict:
    """The metrics JSON (docs/formats.md section 2) of one path: `objective` (J), `objectives`,
    `length_ratio`, `extra_length_m`, `observers` (with the deception metrics), on a grid
    scenario with a cost-difference observer the `dpp` block, and `beliefs`.

    Args:
        scenario: the scenario scored.
        evaluation: from `scores.evaluate`.
        index: which path, when `evaluation` holds a batch (e.g. (k,)).
        waypoints: the path, shape (N, 2), [m]; without it there is no `dpp` block.
    """
    # Observers, then teams (their pooled beliefs, docs/method.md section 18).
    names = [obs.name for obs in scenario.observers] + [t.name for t in scenario.teams]
    beliefs = {name: evaluation.beliefs[(o, *index)].tolist() for o, name in enumerate(names)}
    report = metrics_.path_metrics(scenario, evaluation, index).to_json()
    if waypoints is not None:
        grid = dpp_measures.grid_of(scenario)
        if grid is not None:
            report["dpp"] = dpp_measures.measures_json(grid, np.asarray(waypoints, dtype=float))
    report["beliefs"] = beliefs
    if scenario.teams:  # what each team made of the path, as an observer's entry
        report["teams"] = [t.to_json()
                           for t in metrics_.team_metrics(scenario, evaluation, index)]
    return report


def dumps(data: Any) -> str:
    """JSON text as every output file writes it: indented, keys in insertion order, and lists of
    numbers (waypoints, belief rows) kept on one line each so files stay readable."""
    return _format(data, 0) + "\n"


def _format(data: Any, depth: int) -> str:
    pad, inner = "  " * depth, "  " * (depth + 1)
    if isinstance(data, dict):
        if not data:
            return "{}"
        items = (f"{inner}{json.dumps(str(k))}: {_format(v, depth + 1)}" for k, v in data.items())
        return "{\n" + ",\n".join(items) + f"\n{pad}}}"
    if isinstance(data, list | tuple):
        if all(not isinstance(v, dict | list | tuple) for v in data):
            return json.dumps(list(data), allow_nan=False)
        return "[\n" + ",\n".join(f"{inner}{_format(v, depth + 1)}" for v in data) + f"\n{pad}]"
    return json.dumps(data, allow_nan=False)


CSV_HEADER = "t,x_ref,y_ref,vx_ref,vy_ref,ax_ref,ay_ref,x,y,vx,vy"
"""Columns of trajectory.csv (docs/formats.md section 4)."""
HEADING_COLUMNS = "heading_ref,heading"
"""The diff-drive robot's extra columns of trajectory.csv, [rad] (unwrapped)."""
DIFF_DRIVE_KEYS = ("max_heading_error_deg", "max_lateral_speed")
"""tracking.json's diff-drive keys, left out for the point robot."""


def trajectory_csv(log: TrackingLog) -> str:
    """trajectory.csv: one row per simulation step, reference (ruckig) then executed (MuJoCo),
    SI units, 10 significant digits, never "-0".

    Args:
        log: from `tracking.track`.
    """
    # + 0.0 turns -0.0 into 0.0 (IEEE 754) and changes nothing else: no "-0" fields.
    parts = [log.time, log.reference, log.reference_velocity, log.reference_acceleration,
             log.executed, log.executed_velocity]
    header = CSV_HEADER
    if log.heading is not None and log.reference_heading is not None:
        parts += [log.reference_heading, log.heading]
        header = f"{CSV_HEADER},{HEADING_COLUMNS}"
    columns = np.column_stack(parts) + 0.0
    buffer = io.StringIO()
    np.savetxt(buffer, columns, fmt="%.10g", delimiter=",", header=header, comments="")
    return buffer.getvalue()


def tracking_json(summary: TrackingSummary) -> str:
    """tracking.json: the summary's fields in their order (docs/formats.md section 4); the
    diff-drive keys only for the diff drive, `observer_poses` only when an observer moves."""
    record = dataclasses.asdict(summary)
    for key in (*DIFF_DRIVE_KEYS, "observer_poses"):
        if record[key] is None:
            del record[key]
    return dumps(record)


def write_atomic(path: str | Path, content: bytes | str) -> None:
    """The one writer of every output file: a temporary name in the same folder, then a rename.

    A reader (or a run killed meanwhile) sees the old file or the new one, never part of one.
    Text is written as UTF-8. Every engine (Rerun, matplotlib, the CSV and JSON formats) hands
    its finished content here instead of writing files itself.

    Raises:
        OutputError: the file cannot be written (no folder, no permission, disk full, ...);
            one line naming `path`. Nothing is left behind and an existing file is kept whole.
    """
    data = content.encode("utf-8") if isinstance(content, str) else bytes(content)
    write_atomic_chunks(path, (data,))


def write_atomic_chunks(path: str | Path, chunks: Iterable[bytes | str]) -> None:
    """`write_atomic` for content made piece by piece (results.csv of a large sweep): each
    chunk is written as it comes, never all of it held at once; the same guarantees."""
    target = Path(path)
    # The name is shortened so that prefix and suffix never push it past NAME_MAX.
    try:
        fd, temporary = tempfile.mkstemp(dir=target.parent,
                                         prefix=f".{name_head(target.name, 100)}.", suffix=".tmp")
    except OSError as exc:
        raise OutputError(f"{target}: cannot write: {exc.strerror}") from None
    try:
        try:
            for chunk in chunks:
                _write_all(fd, chunk.encode("utf-8") if isinstance(chunk, str) else chunk)
        finally:
            os.close(fd)
        os.chmod(temporary, 0o666 & ~_umask())  # mkstemp's 0600 would hide results from others
        os.replace(temporary, target)
    except OSError as exc:
        Path(temporary).unlink(missing_ok=True)
        raise OutputError(f"{target}: cannot write: {exc.strerror or exc}") from None
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def _write_all(fd: int, data: bytes) -> None:
    """Write every byte (os.write may write fewer than asked)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@dataclass(frozen=True)
class Comparison:
    """A plan's objective beside the straight (or shortest) path's and each baseline's, all
    by the objective its strategy names (docs/method.md section 8): what the stderr note of
    `plan` and `run` and the marks of `reproduce` say."""

    objective_name: str
    """"J_decoy", "J_ambiguous" or "J" (for "auto")."""
    objective: float
    """The plan's."""
    others: dict[str, float]
    """Label -> the same objective of that path, in the order given."""

    @property
    def below(self) -> tuple[str, ...]:
        """The labels whose objective is higher than the plan's, in order."""
        return tuple(k for k, v in self.others.items() if v > self.objective)

    def as_json(self) -> dict[str, Any]:
        """plan.json's `comparison`."""
        return {"objective_name": self.objective_name, "objective": self.objective,
                "others": dict(self.others), "below": list(self.below)}


def compare(scenario: Scenario, plan: Evaluation, others: dict[str, Evaluation]) -> Comparison:
    """The plan's objective by `scenario.strategy` against other paths' (`Comparison`).

    Args:
        scenario: the scenario as planned (its strategy names the objective).
        plan: `scores.evaluate` of the plan's waypoints.
        others: label -> `scores.evaluate` of that path, in the same scenario.
    """
    name = OBJECTIVE_OF_STRATEGY[scenario.strategy]
    return Comparison(objective_name=name,
                      objective=float(plan.objectives.of_strategy(scenario.strategy)),
                      others={k: float(e.objectives.of_strategy(scenario.strategy))
                              for k, e in others.items()})


@dataclass(frozen=True)
class StompSummary:
    """How STOMP's run went, as plan.json reports it."""

    status: str
    """Why it stopped: "completed" or "converged"."""
    iterations: int
    """Updates done."""
    initial_cost: float
    """Total DUBIOUS cost of the initial path."""
    final_cost: float
    """Total DUBIOUS cost before the last update."""


@dataclass(frozen=True)
class DirectSummary:
    """How the direct planner's search went, as plan.json reports it (docs/method.md
    section 8)."""

    status: str
    """"improved" (its own path) or "kept_existing" (rule 1 kept an existing path)."""
    source: str
    """"direct", or the label of the existing path kept."""
    start: str
    """The starting path its best search began from ("straight", "shortest", "wall:left")."""
    objective_name: str
    """The objective maximised: "J_decoy", "J_ambiguous" or "J"."""
    objective: float
    """Its value for the plan."""
    robustness: float
    """Largest change of that objective under the other time laws (rule 3)."""
    length_ratio: float
    """L / L_0 of the plan."""
    generations: int
    """Generations of the search, over every level and start."""
    search_s: float
    """Wall time of the search alone, [s] (differs between identical runs)."""
    existing: tuple[dict[str, Any], ...]
    """Every existing path compared (rule 1): {label, objective, length_ratio, feasible,
    outcomes_met}."""
    require_outcomes: bool = True
    """Whether the search required the outcomes (`[planner] require_outcomes`)."""
    outcomes_met: bool = True
    """False when no path found within the budget meets the outcomes (docs/method.md
    section 16): the plan then maximised their margin first."""


def direct_summary(found: DirectResult, *, require_outcomes: bool = True) -> DirectSummary:
    """plan.json's `direct` block of a direct result."""
    return DirectSummary(
        status=found.status.name.lower(), source=found.source, start=found.start,
        objective_name=found.objective_name, objective=found.objective,
        robustness=found.robustness, length_ratio=found.length_ratio,
        generations=len(found.trace), search_s=found.elapsed_s,
        existing=tuple({"label": p.label, "objective": p.objective,
                        "length_ratio": p.length_ratio, "feasible": p.feasible,
                        "outcomes_met": p.shortfall <= 0.0}
                       for p in found.existing),
        require_outcomes=require_outcomes, outcomes_met=found.shortfall <= 0.0)


@dataclass(frozen=True)
class PlanRecord:
    """plan.json (docs/formats.md section 3): the scenario, settings, path, strategy, scores."""

    scenario: str
    """The scenario's name."""
    settings: PlannerSettings
    """The planner settings used (command-line overrides applied)."""
    elapsed_s: float
    """Wall time of planning, [s] (differs between identical runs)."""
    strategy: str
    """The strategy used (for "auto", the one that won; a direct plan keeps "auto")."""
    requested_strategy: str
    """The strategy asked for."""
    decoy_goal: str | None
    """The decoy goal the plan used."""
    true_goal: str
    """The true goal's name."""
    goals: tuple[tuple[str, tuple[float, float]], ...]
    """(name, position [m]) of every goal, in file order."""
    stomp: StompSummary | None
    """STOMP's run; None for a path STOMP did not make."""
    candidates: tuple[Candidate, ...]
    """For "auto": every (strategy, decoy) tried, with its J."""
    waypoints: np.ndarray
    """The path, shape (N, 2), [m]."""
    metrics: dict[str, Any]
    """The metrics JSON of the path (`metrics`): objective, objectives, lengths, observers,
    beliefs."""
    method: str = "dubious"
    """The planner's registered name: "dubious", "direct" or a plug-in's."""
    direct: DirectSummary | None = None
    """The direct planner's search; None for a DUBIOUS plan."""
    comparison: Comparison | None = None
    """The plan's objective beside the straight (shortest) path's and the baselines'."""
    outcomes: tuple[outcomes_.Outcome, ...] = ()
    """Each observer's outcome (docs/method.md section 16), in the scenario's order."""

    @property
    def seed(self) -> int:
        """The seed of the plan's generator."""
        return self.settings.seed

    @property
    def objective(self) -> float:
        """J of the path (docs/method.md section 4)."""
        return float(self.metrics["objective"])

    def as_json(self) -> dict[str, Any]:
        """The plan.json mapping, keys in file order."""
        stomp = None if self.stomp is None else dataclasses.asdict(self.stomp)
        direct = None if self.direct is None else dataclasses.asdict(self.direct)
        return {
            "scenario": self.scenario,
            "settings": dataclasses.asdict(self.settings),
            "seed": self.seed,
            "elapsed_s": self.elapsed_s,
            "method": self.method,
            "strategy": self.strategy,
            "requested_strategy": self.requested_strategy,
            "decoy_goal": self.decoy_goal,
            "true_goal": self.true_goal,
            "goals": {name: list(position) for name, position in self.goals},
            "stomp": stomp,
            "direct": direct,
            "candidates": [dataclasses.asdict(c) for c in self.candidates],
            "comparison": None if self.comparison is None else self.comparison.as_json(),
            "waypoints": self.waypoints.tolist(),
            **self.metrics,
            "outcomes": outcomes_.outcomes_json(self.outcomes),
        }


def plan_record(scenario: Scenario, plan: Plan, evaluation: Evaluation, *,
                comparison: Comparison | None = None) -> PlanRecord:
    """The plan.json record of a plan.

    Args:
        scenario: the scenario as planned (overrides applied, the decoy the plan used).
        plan: from its planner (`Planner.plan`); a direct plan's `details` give the
            `direct` block.
        evaluation: `scores.evaluate(scenario, plan.waypoints)`.
        comparison: the plan against the straight path and the baselines (`compare`).
    """
    result = plan.result
    direct = plan.details if isinstance(plan.details, DirectResult) else None
    return PlanRecord(
        scenario=scenario.name, settings=scenario.planner, elapsed_s=plan.elapsed_s,
        strategy=plan.strategy, requested_strategy=scenario.strategy,
        decoy_goal=plan.decoy_goal, true_goal=scenario.true_goal,
        goals=tuple((g.name, g.position) for g in scenario.goals),
        stomp=None if result is None else StompSummary(
            status=result.status.name.lower(), iterations=result.iterations,
            initial_cost=float(result.costs[0]), final_cost=float(result.costs[-1])),
        candidates=plan.candidates, waypoints=np.array(plan.waypoints),
        metrics=metrics(scenario, evaluation, waypoints=np.asarray(plan.waypoints)),
        method=scenario.planner.method,
        direct=None if direct is None else direct_summary(
            direct, require_outcomes=scenario.planner.require_outcomes),
        comparison=comparison,
        outcomes=outcomes_.outcomes(scenario, metrics_.path_metrics(scenario, evaluation),
                                    teams=metrics_.team_metrics(scenario, evaluation)))


def plan_json(record: PlanRecord) -> str:
    """plan.json's text."""
    return dumps(record.as_json())
