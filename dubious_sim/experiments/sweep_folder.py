"""A sweep's folder (docs/formats.md sections 7 and 8): built in place, one job record at a
time, so that a killed sweep keeps every finished job and `--resume` continues it.

The one result folder that is not all or nothing: `sweep.json` marks it as a sweep folder from
the moment it appears (it is made whole in a hidden sibling, then renamed into place), each job
record `jobs/<id>.json` is written atomically by the one writer, and results.csv, summary.md and
summary.png are written last, each atomically.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dubious_sim import folders
from dubious_sim.errors import OutputError
from dubious_sim.experiments.sweep_file import JOB_FORMAT, Job, Sweep
from dubious_sim.outputs import dumps, name_head, write_atomic
from dubious_sim.world import files

MARKER = "sweep.json"
"""The file that makes a folder a sweep folder."""
FORMAT = "dubious-sim sweep folder 1"
"""The marker's `format` field."""
JOBS = "jobs"
"""The sub-folder of job records."""
MAX_RECORD_BYTES = 1 << 24
"""A larger file in jobs/ is not a record this tool wrote (one holds a few kilobytes)."""
MAX_MARKER_BYTES = 1 << 22
"""A larger sweep.json is not one this tool wrote (100 000 job ids take about 2 MB)."""


def open_folder(out: str | Path, sweep: Sweep, *, resume: bool) -> Path:
    """The sweep folder at `out`: created (refused if it exists, unless `resume`), or, with
    `resume`, the existing sweep folder, its marker rewritten for this sweep.

    Raises:
        OutputError: `out` exists (without `resume`), or is not a sweep folder, or (with
            `resume`) does not exist or is a symlink, or lies inside the package; one line.
    """
    out = Path(out)
    folders.refuse_package_folder(out)
    if os.path.lexists(out):
        if not resume:
            raise OutputError(f"{out}: already exists; choose another --out, or pass --resume "
                              "to finish the sweep in it")
        if os.path.islink(out):
            raise OutputError(f"{out}: is a symlink; --resume never follows one: give the "
                              "sweep folder itself")
        if _marker(out) is None:
            raise OutputError(f"{out}: exists and is not a dubious-sim sweep folder; refusing "
                              "to write into it")
        write_atomic(out / MARKER, _marker_text(sweep))
        return out
    if resume:
        raise OutputError(f"{out}: no such sweep folder to resume; drop --resume to start the "
                          "sweep there")
    return _create(out, sweep)


def _create(out: Path, sweep: Sweep) -> Path:
    """Make the folder whole (marker and jobs/) in a hidden sibling, then rename it into
    place, so that a folder at `out` is always a sweep folder."""
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{name_head(out.name, 100)}.sweep-"))
    except OSError as exc:
        raise OutputError(f"{out}: cannot create the sweep folder: {exc.strerror}") from None
    try:
        os.chmod(work, 0o777 & ~_umask())  # mkdtemp's 0700 would hide results from others
        (work / JOBS).mkdir()
        write_atomic(work / MARKER, _marker_text(sweep))
        if os.path.lexists(out):
            raise OutputError(f"{out}: appeared while this command was starting; left it alone")
        os.rename(work, out)
    except OSError as exc:
        shutil.rmtree(work, ignore_errors=True)
        raise OutputError(f"{out}: cannot create the sweep folder: {exc.strerror}") from None
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    return out


def finished(folder: Path, jobs: Sequence[Job]) -> set[str]:
    """The ids of the jobs whose whole record is already in the folder (`read_record`). A
    file that is not a whole record of that very job is ignored: the job runs again and its
    record replaces the file. One record is read at a time; none is kept."""
    return {job.id for job in jobs if read_record(folder, job) is not None}


def read_record(folder: Path, job: Job) -> dict[str, Any] | None:
    """The job's record in the folder if it is whole (`whole`), else None."""
    record = _read_record(folder / JOBS / f"{job.id}.json")
    return record if record is not None and whole(record, job) else None


def whole(record: dict[str, Any], job: Job) -> bool:
    """Whether `record` is a whole record of `job` (docs/formats.md section 8): this format
    and id, the job's own overrides and `simulate`, and every key that results.csv and the
    summary read present with its type; numbers finite (a NaN never reaches a row)."""
    try:
        return _whole(record, job)
    except (KeyError, TypeError, AttributeError):
        return False


def _whole(r: dict[str, Any], job: Job) -> bool:
    if not (r["format"] == JOB_FORMAT and r["id"] == job.id and _is(r["simulate"], bool)
            and r["simulate"] == job.simulate and isinstance(r["overrides"], dict)
            and list(r["overrides"].items()) == [(k, v) for k, v in job.overrides]
            and all(_is(v, type(dict(job.overrides)[k])) for k, v in r["overrides"].items())):
        return False
    texts = ("scenario", "source", "method", "strategy", "true_goal")
    if not all(isinstance(r[k], str) for k in texts) or not _is(r["seed"], int):
        return False
    if not (isinstance(r["settings"], dict) and _is(r["settings"]["iterations"], int)):
        return False
    if r["status"] not in ("ok", "failed") or not _text_or_none(r["error"]):
        return False
    if not (_text_or_none(r["strategy_used"]) and _text_or_none(r["decoy_goal"])):
        return False
    if not (_number_or_none(r["objective"]) and _number_or_none(r["straight_objective"])
            and _number(r["elapsed_s"]) and _metrics(r["metrics"])):
        return False
    if r["status"] == "ok" and r["metrics"] is None:
        return False
    executed = r["executed"]
    if executed is None:
        return not (job.simulate and r["status"] == "ok")
    return (isinstance(executed, dict) and _number_or_none(executed["objective"])
            and isinstance(executed["objectives"], dict)
            and all(_number(v) for v in executed["objectives"].values())
            and all(_number(executed[k]) for k in ("duration_s", "max_error_m", "contacts"))
            and _number_or_none(executed["min_clearance_m"]))


def _metrics(m: Any) -> bool:
    if m is None:
        return True
    if not (isinstance(m, dict) and isinstance(m["objectives"], dict)
            and all(_number(m["objectives"][k]) for k in ("J", "J_decoy", "J_ambiguous"))
            and _number(m["length_ratio"]) and _number(m["extra_length_m"])
            and isinstance(m["observers"], list)):
        return False
    for o in m["observers"]:
        if not (isinstance(o, dict) and isinstance(o["name"], str)
                and (o["final_belief"] is None or isinstance(o["final_belief"], dict))):
            return False
        values = [o[k] for k in OBSERVER_VALUES] + list((o["final_belief"] or {}).values())
        if not all(_number_or_none(v) for v in values):
            return False
    return True


OBSERVER_VALUES = ("motive", "visible_steps", "legibility", "illeg_decoy", "illeg_ambiguous",
                   "first_correct_step", "final_entropy", "truthful_fraction",
                   "last_deceptive_step")
"""An observer's numbers in a record (each a number or null)."""


def _is(value: Any, kind: type) -> bool:
    """isinstance, but a bool is no number (JSON's true is not 1)."""
    if kind in (int, float):
        return _number(value) and (kind is float or isinstance(value, int))
    return isinstance(value, kind)


def _number(value: Any) -> bool:
    return (isinstance(value, int | float) and not isinstance(value, bool)
            and math.isfinite(value))


def _number_or_none(value: Any) -> bool:
    return value is None or _number(value)


def _text_or_none(value: Any) -> bool:
    return value is None or isinstance(value, str)


def write_record(folder: Path, record: dict[str, Any]) -> dict[str, Any]:
    """Write a job's record atomically as jobs/<id>.json; returns the record as read back
    (the same values, in the JSON types every later reader sees)."""
    text = dumps(record)
    write_atomic(folder / JOBS / f"{record['id']}.json", text)
    return json.loads(text)


def _read_json(path: Path, limit: int) -> Any:
    """A JSON file this tool wrote, or None: only a regular file (no symlink, FIFO or device)
    of at most `limit` bytes is read (`files.read_bounded`)."""
    try:
        return json.loads(files.read_bounded(path, limit, follow=False).decode("utf-8"),
                          parse_constant=_refuse_constant)
    except (OSError, files.ReadRefused, UnicodeDecodeError, ValueError, RecursionError):
        return None


def _refuse_constant(name: str) -> None:
    raise ValueError(f"{name}: not JSON this tool writes")


def _read_record(path: Path) -> dict[str, Any] | None:
    data = _read_json(path, MAX_RECORD_BYTES)
    return data if isinstance(data, dict) and data.get("format") == JOB_FORMAT else None


def _marker(folder: Path) -> dict[str, Any] | None:
    data = _read_json(folder / MARKER, MAX_MARKER_BYTES)
    ok = isinstance(data, dict) and data.get("format") == FORMAT and (folder / JOBS).is_dir()
    return data if ok else None


def _marker_text(sweep: Sweep) -> str:
    return dumps({"format": FORMAT, "sweep": str(sweep.path), "description": sweep.description,
                  "jobs": [job.id for job in sweep.jobs]})


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
