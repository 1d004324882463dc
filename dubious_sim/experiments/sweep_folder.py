"""A sweep's folder (docs/formats.md sections 7 and 8): built in place, one job record at a
time, so that a killed sweep keeps every finished job and `--resume` continues it.

The one result folder that is not all or nothing: `sweep.json` marks it as a sweep folder from
the moment it appears (it is made whole in a hidden sibling, then renamed into place), each job
record `jobs/<id>.json` is written atomically by the one writer, and results.csv, summary.md and
summary.png are written last, each atomically.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dubious_sim.errors import OutputError
from dubious_sim.experiments.sweep_file import JOB_FORMAT, Job, Sweep
from dubious_sim.outputs import dumps, write_atomic

MARKER = "sweep.json"
"""The file that makes a folder a sweep folder."""
FORMAT = "dubious-sim sweep folder 1"
"""The marker's `format` field."""
JOBS = "jobs"
"""The sub-folder of job records."""
MAX_RECORD_BYTES = 1 << 24
"""A larger file in jobs/ is not a record this tool wrote (one holds a few kilobytes)."""


def open_folder(out: str | Path, sweep: Sweep, *, resume: bool) -> Path:
    """The sweep folder at `out`: created (refused if it exists, unless `resume`), or, with
    `resume`, the existing sweep folder, its marker rewritten for this sweep.

    Raises:
        OutputError: `out` exists (without `resume`), or is not a sweep folder; one line.
    """
    out = Path(out)
    if os.path.lexists(out):
        if not resume:
            raise OutputError(f"{out}: already exists; choose another --out, or pass --resume "
                              "to finish the sweep in it")
        if _marker(out) is None:
            raise OutputError(f"{out}: exists and is not a dubious-sim sweep folder; refusing "
                              "to write into it")
        write_atomic(out / MARKER, _marker_text(sweep))
        return out
    return _create(out, sweep)


def _create(out: Path, sweep: Sweep) -> Path:
    """Make the folder whole (marker and jobs/) in a hidden sibling, then rename it into
    place, so that a folder at `out` is always a sweep folder."""
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name[:100]}.sweep-"))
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


def finished(folder: Path, jobs: Sequence[Job]) -> dict[str, dict[str, Any]]:
    """The records already in the folder for these jobs, {id: record}. A file that is not a
    whole record of that very job (another format, another id) is ignored: the job runs
    again and its record replaces the file."""
    found = {}
    for job in jobs:
        record = _read_record(folder / JOBS / f"{job.id}.json")
        if record is not None and record.get("id") == job.id:
            found[job.id] = record
    return found


def write_record(folder: Path, record: dict[str, Any]) -> dict[str, Any]:
    """Write a job's record atomically as jobs/<id>.json; returns the record as read back
    (the same values, in the JSON types every later reader sees)."""
    text = dumps(record)
    write_atomic(folder / JOBS / f"{record['id']}.json", text)
    return json.loads(text)


def _read_record(path: Path) -> dict[str, Any] | None:
    try:
        if os.lstat(path).st_size > MAX_RECORD_BYTES:
            return None
        data = json.loads(path.read_text("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    return data if isinstance(data, dict) and data.get("format") == JOB_FORMAT else None


def _marker(folder: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((folder / MARKER).read_text("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    ok = isinstance(data, dict) and data.get("format") == FORMAT and (folder / JOBS).is_dir()
    return data if ok else None


def _marker_text(sweep: Sweep) -> str:
    return dumps({"format": FORMAT, "sweep": str(sweep.path), "description": sweep.description,
                  "jobs": [job.id for job in sweep.jobs]})


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
