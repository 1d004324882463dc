"""File formats of SPEC 10: waypoint files in, metrics and plan JSON out, atomic writes.

Kept out of `cli.py` (argument parsing only) and `pipeline.py` (wiring only) so that every
command reads and writes the same formats the same way.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from dubious_sim.errors import DubiousError, InputError, OutputError
from dubious_sim.observers.scores import Evaluation
from dubious_sim.world.scenario import MAX_WAYPOINTS, Scenario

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


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(path: Path, text: str) -> None:
    """Write a file through a temporary name in the same folder, then rename it into place."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 would hide results from others
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


MANIFEST = ".dubious-sim"
"""Written last into every result folder: the names of the files this tool put there."""


def _is_result_folder(path: Path) -> bool:
    """A folder exactly as this tool left it: its manifest lists every other entry, all plain
    files. --force replaces nothing else, so it can never delete a user's own files."""
    if path.is_symlink() or not path.is_dir():
        return False
    try:
        listed = set((path / MANIFEST).read_text("utf-8").splitlines())
    except (OSError, UnicodeDecodeError):
        return False
    entries = list(path.iterdir())
    return {e.name for e in entries} == listed | {MANIFEST} and all(
        e.is_file() and not e.is_symlink() for e in entries)


def _remove_stale_partials(parent: Path, name: str) -> None:
    """Delete `.<name>.partial-<pid>-*` and `.<name>.old-<pid>-*` folders left by killed runs."""
    for stale in [*parent.glob(f".{name}.partial-*-*"), *parent.glob(f".{name}.old-*-*")]:
        pid = stale.name.removeprefix(f".{name}.").split("-", 2)[1]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            shutil.rmtree(stale, ignore_errors=True)
        except PermissionError:
            pass  # alive, someone else's


def _check_target(out: Path, force: bool, shown: Path) -> None:
    if not os.path.lexists(out):
        return
    if not force:
        raise OutputError(f"{shown}: already exists; choose another --out or pass --force to "
                          "replace it")
    if not _is_result_folder(out):
        raise OutputError(f"{shown}: exists and is not a dubious-sim result folder; refusing "
                          "to replace it, even with --force")


def _make_parents(parent: Path, shown: Path) -> list[Path]:
    """Create the missing folders above `out`; returns them, deepest first."""
    missing = []
    for folder in (parent, *parent.parents):
        if os.path.lexists(folder):
            if not folder.is_dir():
                raise OutputError(f"{shown}: {folder} is not a folder")
            break
        missing.append(folder)
    try:
        for folder in reversed(missing):
            folder.mkdir()
    except OSError as exc:
        _remove_empty(missing)
        raise OutputError(f"{shown}: cannot create the output folder: {exc.strerror}") from None
    return missing


@contextmanager
def output_folder(out: Path, *, force: bool = False) -> Iterator[Path]:
    """Build a result folder completely in a hidden sibling, then move it into place.

    A run killed at any point leaves either the complete folder or nothing at `out`; the hidden
    `.<name>.partial-<pid>-*` sibling it was building is removed on any error, and by the next
    run into the same `out` if the process was killed. An existing `out` is refused unless
    `force`, and even then only a folder this tool wrote and nobody changed is replaced, once
    the new one is whole. The check is made again at the end, so a folder that appeared at
    `out` meanwhile is not replaced either. Folders created above `out` are removed on failure.

    Yields:
        The temporary folder to write into.
    """
    shown, out = Path(out), Path(os.path.abspath(out))
    if str(shown) in (".", "..") or shown.name in ("", ".", "..") or out == out.parent:
        raise OutputError(f"{shown}: expected the name of a folder to create, not '.', '..' or "
                          "a root")
    _check_target(out, force, shown)
    parent = out.parent
    created = _make_parents(parent, shown)
    try:
        _remove_stale_partials(parent, out.name)
        work = Path(tempfile.mkdtemp(dir=parent, prefix=f".{out.name}.partial-{os.getpid()}-"))
        os.chmod(work, 0o777 & ~_umask())
    except OSError as exc:
        _remove_empty(created)
        raise OutputError(f"{shown}: cannot create the output folder: {exc.strerror}") from None
    try:
        try:
            yield work
        except DubiousError as exc:  # name the user's folder, not the hidden one
            raise type(exc)(str(exc).replace(str(work), str(shown))) from None
        write_text_atomic(work / MANIFEST, "".join(f"{p.name}\n" for p in sorted(
            work.iterdir())))
        _check_target(out, force, shown)  # again: something may have appeared meanwhile
        if os.path.lexists(out):
            trash = Path(tempfile.mkdtemp(dir=parent, prefix=f".{out.name}.old-{os.getpid()}-"))
            os.replace(out, trash / out.name)
            os.rename(work, out)
            shutil.rmtree(trash, ignore_errors=True)
        else:
            try:
                os.rename(work, out)  # fails rather than replace a non-empty folder or a file
            except OSError:
                raise OutputError(f"{shown}: appeared while this command was running; left "
                                  "it alone") from None
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        _remove_empty(created)
        raise


def _remove_empty(folders: list[Path]) -> None:
    """Remove the folders this command created, deepest first, if they are still empty."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            break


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
