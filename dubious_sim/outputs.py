"""File formats of SPEC 10: waypoint files in, metrics and plan JSON out, atomic writes.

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
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dubious_sim.errors import InputError, OutputError
from dubious_sim.observers.scores import Evaluation
from dubious_sim.world.scenario import MAX_WAYPOINTS, Scenario

if TYPE_CHECKING:  # the records only: importing tracking would load MuJoCo
    from dubious_sim.execution.tracking import TrackingLog, TrackingSummary

ENDPOINT_TOLERANCE = 1e-6
"""A path's first and last waypoints may differ from S and G_R by this much, relative, [m]."""


def read_waypoints(path: str | Path, scenario: Scenario) -> np.ndarray:
    """Read a path for `evaluate`: a JSON list of [x, y], or a plan.json with "waypoints".

    The path must run from the scenario's start to its true goal inside the bounds (SPEC 1).

    Returns:
        Waypoints, shape (N, 2), [m].

    Raises:
        InputError: one line naming the file, the entry and what was expected.
    """
    label = str(path) if str(path).isprintable() else repr(str(path))
    try:
        text = Path(path).read_text("utf-8")
    except FileNotFoundError:
        raise InputError(f"{label}: no such file; expected a JSON waypoints file") from None
    except OSError as exc:
        raise InputError(f"{label}: cannot read: {exc.strerror}") from None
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
    where = "waypoints"
    if isinstance(data, dict):
        if "waypoints" not in data:
            raise InputError(f"{label}: no 'waypoints' key; expected a JSON list of [x, y] "
                             "or a plan.json")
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
            raise InputError(f"{label}: waypoints[{i}] = {json.dumps(item)}: expected [x, y] "
                             "with finite numbers")
        points[i] = item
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


def metrics(scenario: Scenario, evaluation: Evaluation, index: tuple[int, ...] = ()) -> dict:
    """The metrics JSON of SPEC 10 (`objective`, `observers`, `beliefs`) for one path.

    Args:
        scenario: the scenario scored.
        evaluation: from `scores.evaluate`.
        index: which path, when `evaluation` holds a batch (e.g. (k,)).
    """
    s = evaluation.scores
    observers = []
    for o, obs in enumerate(scenario.observers):
        at = (o, *index)
        first = int(s.first_correct_step[at])
        observers.append({
            "name": obs.name,
            "motive": obs.motive,
            "visible_steps": int(s.visible_steps[at]),
            "legibility": float(s.legibility[at]),
            "illegibility": float(s.illegibility[at]),
            "illeg_decoy": None if s.illeg_decoy is None else float(s.illeg_decoy[at]),
            "illeg_ambiguous": float(s.illeg_ambiguous[at]),
            "first_correct_step": None if first < 0 else first,
        })
    beliefs = {obs.name: evaluation.beliefs[(o, *index)].tolist()
               for o, obs in enumerate(scenario.observers)}
    return {"objective": float(evaluation.objective[index]), "observers": observers,
            "beliefs": beliefs}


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


def trajectory_csv(log: TrackingLog) -> str:
    """trajectory.csv: one row per simulation step, reference (ruckig) then executed (MuJoCo),
    SI units, 10 significant digits, never "-0".

    Args:
        log: from `tracking.track`.
    """
    # + 0.0 turns -0.0 into 0.0 (IEEE 754) and changes nothing else: no "-0" fields.
    columns = np.column_stack([log.time, log.reference, log.reference_velocity,
                               log.reference_acceleration, log.executed,
                               log.executed_velocity]) + 0.0
    buffer = io.StringIO()
    np.savetxt(buffer, columns, fmt="%.10g", delimiter=",", header=CSV_HEADER, comments="")
    return buffer.getvalue()


def tracking_json(summary: TrackingSummary) -> str:
    """tracking.json: the summary's fields in their order (docs/formats.md section 4)."""
    return dumps(dataclasses.asdict(summary))


def write_atomic(path: str | Path, content: bytes | str) -> None:
    """The one writer of every output file: a temporary name in the same folder, then a rename.

    A reader (or a run killed meanwhile) sees the old file or the new one, never part of one.
    Text is written as UTF-8. Every engine (Rerun, matplotlib, the CSV and JSON formats) hands
    its finished content here instead of writing files itself.

    Raises:
        OutputError: the file cannot be written (no folder, no permission, disk full, ...);
            one line naming `path`. Nothing is left behind and an existing file is kept whole.
    """
    target = Path(path)
    data = content.encode("utf-8") if isinstance(content, str) else bytes(content)
    # The name is shortened so that prefix and suffix never push it past NAME_MAX.
    try:
        fd, temporary = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name[:100]}.",
                                         suffix=".tmp")
    except OSError as exc:
        raise OutputError(f"{target}: cannot write: {exc.strerror}") from None
    try:
        try:
            _write_all(fd, data)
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


def plan_record(scenario: Scenario, plan: Any, evaluation: Evaluation) -> dict:
    """plan.json (SPEC 10): the scenario, settings, seed, path, strategy, scores and beliefs.

    Args:
        scenario: the scenario as planned (with any command-line overrides applied).
        plan: a `planner.Plan`.
        evaluation: `scores.evaluate(scenario, plan.waypoints)`.
    """
    result = plan.result
    record: dict[str, Any] = {
        "scenario": scenario.name,
        "settings": dataclasses.asdict(scenario.planner),
        "seed": scenario.planner.seed,
        "elapsed_s": plan.elapsed_s,
        "strategy": plan.strategy,
        "requested_strategy": scenario.strategy,
        "decoy_goal": plan.decoy_goal,
        "true_goal": scenario.true_goal,
        "goals": {g.name: list(g.position) for g in scenario.goals},
        "stomp": None if result is None else {
            "status": result.status.name.lower(), "iterations": result.iterations,
            "initial_cost": float(result.costs[0]), "final_cost": float(result.costs[-1])},
        "candidates": [dataclasses.asdict(c) for c in plan.candidates],
        "waypoints": plan.waypoints.tolist(),
    }
    record.update(metrics(scenario, evaluation))
    return record
