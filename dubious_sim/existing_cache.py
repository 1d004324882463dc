"""A content-addressed disk cache of the paths a plan is compared with (docs/method.md
section 8): DUBIOUS for every strategy and decoy and the baselines, which are deterministic
given the scenario, its settings and the package version, and cost most of a direct plan.

An entry is one file named by the SHA-256 of its key (the scenario record, its name and
description left out: they change no path; the planner settings that shape DUBIOUS and the
baselines; the package version): an .npz payload (no pickle) and the SHA-256 of its bytes.
Reading verifies that digest, a digest of the arrays and the meta data, the key stored
inside, the shapes and the endpoints of every path; anything that does not verify is a miss
(and the file is removed), never used. Writes go to a temporary file in the same folder, then
a rename. The folder is kept under `MAX_BYTES` by removing the entries
read least recently.

Where: `$DUBIOUS_SIM_CACHE_DIR` if set ("off" disables the cache), else
`$XDG_CACHE_HOME/dubious-sim/existing`, else `~/.cache/dubious-sim/existing`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from dubious_sim import __version__
from dubious_sim.planning import planner, stomp
from dubious_sim.world import files
from dubious_sim.world.scenario import Scenario

ENV = "DUBIOUS_SIM_CACHE_DIR"
"""The environment variable that moves (or, set to "off", disables) the cache."""
MAX_BYTES = 64 * 2**20
"""The cache folder's size bound, [bytes]."""
FORMAT = 2
"""The entry format's version, part of the key."""


def folder() -> Path | None:
    """The cache folder, or None when the cache is off."""
    chosen = os.environ.get(ENV)
    if chosen is not None:
        return None if chosen.strip().lower() in ("off", "") else Path(chosen)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "dubious-sim" / "existing"


def key(scenario: Scenario) -> str:
    """The entry's key: the scenario as the existing paths see it, and the package version.

    The method and the direct planner's own settings are normalised away: the existing paths
    are planned by DUBIOUS and the baselines whatever the method.
    """
    settings = dataclasses.replace(scenario.planner, method="dubious", require_outcomes=True)
    record = dataclasses.replace(scenario, name="", description="", planner=settings)
    return f"dubious-sim {__version__} existing-paths {FORMAT}\n{record!r}"


def _name(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest() + ".npz"


def load(scenario: Scenario) -> dict[str, planner.Plan] | None:
    """The cached existing plans of the scenario, {label: Plan} in their order; None on a
    miss, when the cache is off, or when the entry does not verify (then it is removed)."""
    where = folder()
    if where is None:
        return None
    text = key(scenario)
    path = where / _name(text)
    try:
        data = files.read_bounded(path, MAX_BYTES, follow=False)
    except (OSError, files.ReadRefused):  # absent, or not a regular file of the cache's own
        return None
    try:
        plans = _decode(data, text, scenario)
    except Exception:
        plans = None
    if plans is None:
        path.unlink(missing_ok=True)
        return None
    try:
        os.utime(path)  # read recently: evicted last
    except OSError:
        pass
    return plans


def store(scenario: Scenario, plans: dict[str, planner.Plan]) -> None:
    """Write the existing plans of the scenario (best effort: a cache that cannot be written
    is skipped, never an error)."""
    where = folder()
    if where is None:
        return
    text = key(scenario)
    try:
        where.mkdir(parents=True, exist_ok=True)
        fd, temporary = tempfile.mkstemp(dir=where, prefix=".entry.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as out:
                out.write(_encode(text, plans))
            os.replace(temporary, where / _name(text))
        finally:
            Path(temporary).unlink(missing_ok=True)
        _bound(where)
    except OSError:
        return


def _bound(where: Path) -> None:
    """Remove the entries read least recently until the folder is under `MAX_BYTES`."""
    entries = sorted(where.glob("*.npz"), key=lambda p: p.stat().st_mtime)
    total = sum(p.stat().st_size for p in entries)
    for p in entries:
        if total <= MAX_BYTES:
            break
        total -= p.stat().st_size
        p.unlink(missing_ok=True)


def _digest(meta: str, arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256(meta.encode("utf-8"))
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _encode(text: str, plans: dict[str, planner.Plan]) -> bytes:
    arrays: dict[str, np.ndarray] = {}
    records = []
    for k, (label, p) in enumerate(plans.items()):
        arrays[f"{k}.waypoints"] = np.asarray(p.waypoints, dtype=float)
        result = None
        if p.result is not None:
            r = p.result
            arrays[f"{k}.path"] = np.asarray(r.path, dtype=float)
            arrays[f"{k}.costs"] = np.asarray(r.costs, dtype=float)
            arrays[f"{k}.steps"] = np.asarray(r.steps, dtype=float)
            for i, snapshot in r.snapshots.items():
                arrays[f"{k}.snapshot.{int(i)}"] = np.asarray(snapshot, dtype=float)
            result = {"status": r.status.name, "iterations": r.iterations,
                      "snapshots": sorted(int(i) for i in r.snapshots)}
        records.append({"label": label, "plan_label": p.label, "strategy": p.strategy,
                        "decoy_goal": p.decoy_goal, "elapsed_s": p.elapsed_s,
                        "candidates": [[c.strategy, c.decoy_goal, c.objective]
                                       for c in p.candidates],
                        "status": p.status, "iteration": p.iteration, "result": result})
    meta = json.dumps({"key": text, "plans": records})
    buffer = io.BytesIO()
    np.savez(buffer, meta=np.array(meta), digest=np.array(_digest(meta, arrays)), **arrays)
    payload = buffer.getvalue()
    # The whole file's digest after it: a changed byte anywhere (a zip header's too, which
    # the arrays' digest does not cover) makes the entry a miss.
    return payload + hashlib.sha256(payload).digest()


def _decode(data: bytes, text: str, scenario: Scenario) -> dict[str, planner.Plan] | None:
    payload, trailer = data[:-32], data[-32:]
    if len(data) <= 32 or hashlib.sha256(payload).digest() != trailer:
        return None
    with np.load(io.BytesIO(payload), allow_pickle=False) as npz:
        meta = str(npz["meta"][()])
        digest = str(npz["digest"][()])
        arrays = {name: npz[name] for name in npz.files if name not in ("meta", "digest")}
    if digest != _digest(meta, arrays):
        return None
    content = json.loads(meta)
    if content["key"] != text:
        return None
    n = scenario.planner.waypoints
    ends = (np.asarray(scenario.start, dtype=float), scenario.goal_position)
    out: dict[str, planner.Plan] = {}
    for k, r in enumerate(content["plans"]):
        waypoints = arrays[f"{k}.waypoints"]
        if waypoints.shape != (n, 2) or not np.isfinite(waypoints).all() or \
                not (np.array_equal(waypoints[0], ends[0])
                     and np.array_equal(waypoints[-1], ends[1])):
            return None
        result = None
        if r["result"] is not None:
            found: dict[str, Any] = r["result"]
            result = stomp.StompResult(
                path=arrays[f"{k}.path"], status=stomp.Status[found["status"]],
                iterations=int(found["iterations"]), costs=arrays[f"{k}.costs"],
                steps=arrays[f"{k}.steps"],
                snapshots={int(i): arrays[f"{k}.snapshot.{int(i)}"]
                           for i in found["snapshots"]})
        out[str(r["label"])] = planner.Plan(
            label=str(r["plan_label"]), waypoints=waypoints, strategy=str(r["strategy"]),
            decoy_goal=r["decoy_goal"], result=result, elapsed_s=float(r["elapsed_s"]),
            candidates=tuple(planner.Candidate(c[0], c[1], float(c[2]))
                             for c in r["candidates"]),
            status=str(r["status"]), iteration=r["iteration"])
    return out
