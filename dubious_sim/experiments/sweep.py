"""Running a sweep's jobs: one job (`run_job`), and the backends that run many, one by one,
in local processes or as Ray tasks (docs/method.md section 14); the only Ray import.

`run_job` plans a job (and simulates it when the sweep asks), scores it and returns its
record; it depends on nothing but the job, so a job gives the same record on every backend,
worker count and order.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import io
import math
import multiprocessing
import os
import re
import socket
import sys
import threading
import time
from collections.abc import Callable, Generator, Iterator, Sequence
from typing import Any

from dubious_sim import background
from dubious_sim.errors import DubiousError, InputError, WorkerLostError
from dubious_sim.execution import prepare
from dubious_sim.experiments.sweep_file import JOB_FORMAT, Job, scenario_of
from dubious_sim.observers import metrics, scores
from dubious_sim.planning import planner, protocol
from dubious_sim.world import files
from dubious_sim.world.scenario import Scenario

BACKENDS = ("serial", "process", "ray")
"""Where jobs run: one after the other here, in local worker processes, or as Ray tasks."""
INSTALL_RAY = "pip install 'dubious-sim[ray]'"
"""How to get Ray, for the message when it is missing."""


# --- one job ----------------------------------------------------------------------------------


def run_job(job: Job) -> dict[str, Any]:
    """Plan the job (and simulate it if asked), score it: its record (docs/formats.md
    section 8). A `DubiousError` (a scenario the planner cannot serve, a trajectory past the
    simulation cap, ruckig or MuJoCo failing) gives a record with status "failed" and the
    message; anything else propagates.
    """
    began = time.perf_counter()
    s = scenario_of(job)
    record: dict[str, Any] = {
        "format": JOB_FORMAT, "id": job.id, "scenario": job.scenario, "source": job.source,
        "overrides": dict(job.overrides), "simulate": job.simulate,
        "method": s.planner.method, "strategy": s.strategy, "seed": s.planner.seed,
        "true_goal": s.true_goal,
        "settings": dataclasses.asdict(s.planner), "status": "ok", "error": None,
        "strategy_used": None, "decoy_goal": None, "objective": None,
        "straight_objective": None, "metrics": None, "executed": None, "waypoints": None}
    try:
        ready = prepare.prepare(s, label=job.source)  # a moving world on its schedule
        s = ready.scenario
        found = protocol.plan_here(ready.planner, ready.problem)
        used = planner.as_planned(s, found)
        evaluation = scores.evaluate(used, found.waypoints)
        label = "shortest" if s.obstacles else "straight"
        straight = planner.baseline(s, label)
        assert straight is not None
        objective = _objective(evaluation.objectives, s.strategy)
        record.update(
            strategy_used=found.strategy, decoy_goal=found.decoy_goal, objective=objective,
            straight_objective=_objective(
                scores.evaluate(used, straight.waypoints).objectives, s.strategy),
            metrics=metrics.path_metrics(used, evaluation).to_json(),
            waypoints=found.waypoints.tolist())
        if job.simulate:
            record["executed"] = _executed(used, found.waypoints, s.strategy)
        _check_finite(record)
    except DubiousError as exc:
        record.update(status="failed", error=" ".join(str(exc).split()))
    record["elapsed_s"] = time.perf_counter() - began
    return record


def _check_finite(record: dict[str, Any]) -> None:
    """A record's objectives must be numbers: a NaN or infinite one (a degenerate plan) fails
    the job instead of reaching results.csv.

    Raises:
        DubiousError: naming the value.
    """
    executed = record["executed"] or {}
    for name, value in (("objective", record["objective"]),
                        ("straight_objective", record["straight_objective"]),
                        ("executed objective", executed.get("objective")),
                        *record["metrics"]["objectives"].items()):
        if value is not None and not math.isfinite(value):
            record.update(objective=None, straight_objective=None, metrics=None,
                          executed=None)  # a failed record holds no non-numbers
            raise DubiousError(f"the plan's {name} is {value!r}; expected a finite number")


def _objective(objectives: Any, strategy: str) -> float | None:
    """The objective a plan of `strategy` is judged by (docs/method.md section 4); None when
    undefined (J_decoy without a decoy goal)."""
    try:
        return float(objectives.of_strategy(strategy))
    except ValueError:
        return None


def _executed(s: Scenario, waypoints: Any, strategy: str) -> dict[str, Any]:
    """The executed objectives and the tracking figures of a simulated plan."""
    from dubious_sim.execution import execute  # ruckig and MuJoCo: only when simulating

    done = execute.execute(s, waypoints)
    summary = done.summary
    return {"objective": _objective(done.executed.objectives, strategy),
            "objectives": done.executed.objectives.to_json(),
            "duration_s": summary.duration_s, "max_error_m": summary.max_error_m,
            "contacts": summary.contacts, "min_clearance_m": summary.min_clearance_m}


# --- backends ---------------------------------------------------------------------------------


def check_backend(backend: str, *, workers: int | None = None,
                  address: str | None = None) -> None:
    """Refuse, before any work, a backend that cannot run: an unknown name, options that do
    not apply to it, or Ray not installed.

    Raises:
        InputError: one line saying what to change (for Ray: how to install it).
    """
    if backend not in BACKENDS:
        raise InputError(f"backend = {backend!r}: expected one of {', '.join(BACKENDS)}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise InputError(f"workers = {workers!r}: expected an integer >= 1")
    if backend == "serial" and workers not in (None, 1):
        raise InputError("--workers applies to the process and ray backends; the serial "
                         "backend runs one job at a time")
    if address is not None and backend != "ray":
        raise InputError("--address applies only to --backend ray (the Ray cluster to join)")
    if workers is not None and address is None and workers > max_workers():
        raise InputError(f"--workers {workers}: at most {max_workers()} on this machine "
                         f"({worker_rule()})")
    if backend == "ray":
        _ray_module()


def ray_available() -> bool:
    """Whether Ray (the optional extra `ray`) is installed."""
    try:
        _ray_module()
    except InputError:
        return False
    return True


def _ray_module() -> Any:
    try:
        import ray
    except ImportError:
        raise InputError(f"--backend ray: Ray is not installed; install it with "
                         f"{INSTALL_RAY}") from None
    return ray


Records = Generator[dict[str, Any], None, None]
"""Job records, each as its job finishes."""
Runner = Callable[[Sequence[Job]], Records]
"""Runs jobs, yielding each job's record as it finishes (in any order)."""


@contextlib.contextmanager
def session(name: str = "serial", *, workers: int | None = None,
            address: str | None = None) -> Iterator[Runner]:
    """A backend, ready: for Ray connected (or a local instance started) on entry, so that a
    cluster that cannot be reached is refused before any work; shut down on exit.

    The runner it yields is a generator per call: close it (`contextlib.closing`) to stop
    early, and the running jobs are cancelled and their workers ended.

    Args:
        name: "serial", "process" or "ray".
        workers: at most this many jobs at once (process: worker processes; ray: the local
            instance's CPUs, or the tasks in flight on a cluster); default and maximum
            `max_workers` (on a cluster: its CPUs).
        address: the Ray cluster to join ("auto", "HOST:PORT", "ray://HOST:PORT"); None
            starts a local instance.

    Raises:
        InputError: as `check_backend`, or a Ray cluster that cannot be reached.
    """
    check_backend(name, workers=workers, address=address)
    if name == "serial":
        yield _serial
    elif name == "process":
        yield lambda jobs: _processes(jobs, workers)
    else:
        with _ray_session(workers, address) as (ray, window):
            yield lambda jobs: _ray_tasks(ray, jobs, window)


def run(jobs: Sequence[Job], *, backend: str = "serial", workers: int | None = None,
        address: str | None = None) -> Records:
    """Run jobs on a backend (a `session` for one batch); yields each job's record as it
    finishes. Nothing runs before the first record is asked for."""
    with session(backend, workers=workers, address=address) as runner:
        yield from runner(jobs)


def _serial(jobs: Sequence[Job]) -> Records:
    for job in jobs:
        yield run_job(job)


def cpus() -> int:
    """The CPUs this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


WORKER_MEMORY_BYTES = 512 * 2**20
"""Memory set aside per worker: a job at the caps holds about 160 MB of rollouts per iteration
(docs/formats.md section 6) beside the interpreter, numpy, numba's kernels and shapely."""


def available_memory() -> int:
    """Bytes of memory this process may still take: the kernel's MemAvailable, or less under
    a cgroup (container) limit."""
    found = []
    with contextlib.suppress(OSError, ValueError):
        for line in _small_text("/proc/meminfo").splitlines():
            if line.startswith("MemAvailable:"):
                found.append(int(line.split()[1]) * 1024)
    with contextlib.suppress(OSError, ValueError):
        limit = _small_text("/sys/fs/cgroup/memory.max").strip()
        used = _small_text("/sys/fs/cgroup/memory.current").strip()
        if limit != "max":
            found.append(int(limit) - int(used))
    if not found:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            found.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    return max(min(found), 0) if found else 1 << 62


def _small_text(path: str) -> str:
    try:
        return files.read_bounded(path, 1 << 16).decode("ascii")
    except files.ReadRefused as exc:
        raise ValueError(str(exc)) from None


def max_workers() -> int:
    """The most jobs this machine runs at once: one per CPU (more only wait for a CPU and
    take memory), and no more than the memory available holds at `WORKER_MEMORY_BYTES` each;
    at least 1."""
    return max(1, min(cpus(), available_memory() // WORKER_MEMORY_BYTES))


def worker_rule() -> str:
    """`max_workers`' rule with this machine's numbers, for messages."""
    return (f"one per CPU, {cpus()} here, and {WORKER_MEMORY_BYTES // 2**20} MB of memory "
            f"each, {available_memory() / 2**30:.1f} GB available")


def default_workers() -> int:
    """The jobs at once when --workers is not given: `max_workers`."""
    return max_workers()


def _processes(jobs: Sequence[Job], workers: int | None) -> Records:
    """Local worker processes (concurrent.futures) that die with this process, even on
    SIGKILL."""
    if not jobs:  # every job done already (a resumed sweep): no pool, no workers
        return
    context = _start_method()
    count = min(workers or default_workers(), len(jobs))
    pool = concurrent.futures.ProcessPoolExecutor(count, mp_context=context,
                                                  initializer=background.die_with_parent)
    lost = 0
    try:
        with background.interrupts_deferred():  # the workers start here: a Ctrl-C lands after
            futures = [pool.submit(run_job, job) for job in jobs]
        for future in concurrent.futures.as_completed(futures):
            try:
                record = future.result()
            except concurrent.futures.process.BrokenProcessPool:
                lost += 1  # a worker died: every job not yet finished fails so
                continue
            yield record  # finished before the pool broke: kept
        if lost:
            raise WorkerLostError(f"--backend process: a worker process died (killed, or out "
                                  f"of memory) and {_jobs(lost)} did not finish")
    finally:
        # Python 3.11's pool has no public way to end running workers; shutdown alone would
        # wait for every running job.
        for process in list(getattr(pool, "_processes", {}).values()):
            with contextlib.suppress(OSError):
                process.kill()
        pool.shutdown(wait=True, cancel_futures=True)


def _jobs(n: int) -> str:
    return f"{n} job{'' if n == 1 else 's'}"


def _start_method() -> multiprocessing.context.BaseContext:
    """Fork while this process runs no other thread: the workers then start with every module
    loaded. Otherwise (Ray has been started here, say) spawn: a fork of a threaded process may
    inherit a lock another thread held, and deadlock. Not a fork server: its workers would be
    its children, not ours, and outlive a SIGKILL of this process. (With spawn a script that
    calls the sweep needs the usual `if __name__ == "__main__":` guard.)"""
    if "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1 \
            and "ray" not in sys.modules:
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("spawn")


RAY_CONNECT_TIMEOUT_S = 5.0
"""How long the check that a Ray cluster's address answers may take, [s] (Ray itself retries
for minutes before it gives up)."""


@contextlib.contextmanager
def _ray_session(workers: int | None, address: str | None) -> Iterator[tuple[Any, int]]:
    """Ray, initialised, and how many tasks to keep in flight; shut down on exit if started
    here. Ray's errors are translated into ours here. While a Ray started here runs,
    `sys.stdout` drops what is written to it (Ray's driver prints the raylet's messages
    there); the sweep itself prints nothing meanwhile."""
    ray = _ray_module()
    started = not ray.is_initialized()
    with contextlib.redirect_stdout(_Discard()) if started else contextlib.nullcontext():
        # Ray's driver prints the raylet's messages ("(raylet) A worker died ...") on
        # sys.stdout, where a command's results go: a dead worker is reported in our one line.
        with _ray_started(ray, started, workers, address) as found:
            yield found


class _Discard(io.TextIOBase):
    """A text stream that drops what is written to it."""

    def write(self, text: str) -> int:
        return len(text)


@contextlib.contextmanager
def _ray_started(ray: Any, started: bool, workers: int | None,
                 address: str | None) -> Iterator[tuple[Any, int]]:
    """`_ray_session`'s body: Ray started here (or already running) and the window."""
    if started:
        _check_reachable(address)
        options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                   "logging_level": "ERROR"}
        if address is None:  # a local instance: as many CPUs as jobs may run at once here
            options["num_cpus"] = workers if workers is not None else max_workers()
        try:
            ray.init(address=address, **options)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = "a local Ray instance" if address is None else f"Ray at {address}"
            raise InputError(f"--backend ray: cannot start or reach {where}: "
                             f"{' '.join(str(exc).split())}") from None
    try:
        cluster = max(int(ray.cluster_resources().get("CPU", 1)), 1)
        if address is not None and workers is not None and workers > cluster:
            raise InputError(f"--workers {workers}: at most {cluster} on the Ray cluster at "
                             f"{address} (one per CPU it has)")
        # On a cluster --workers caps the tasks in flight; locally it sized the instance.
        yield ray, (max(1, workers or cluster) if address is not None else 2 * cluster)
    finally:
        if started:
            ray.shutdown()


def _check_reachable(address: str | None) -> None:
    """Refuse at once a HOST:PORT (or ray://HOST:PORT) where no Ray cluster answers: nothing
    listens, or something that does not speak gRPC (every Ray endpoint, the GCS and the Ray
    Client server, is a gRPC server: HTTP/2, which answers a client's preface with its
    SETTINGS frame). Otherwise Ray would retry for minutes, printing its C++ log lines."""
    # HOST:PORT, the host a name, an IPv4 address or an IPv6 one in brackets ("[::1]:6379",
    # which Ray took as a name and tried for minutes)
    found = None if address is None else re.fullmatch(
        r"(?:ray://)?(\[[0-9A-Fa-f:.]*\]|[^:/\[\]]+):([0-9]{1,9})", address)
    if found is None and address is not None and address.startswith("ray://"):
        # Ray's client hands the rest to gRPC as its target: without a port, with a path or
        # empty, it retried for 30 s (printing gRPC's log lines) before failing
        raise InputError(f"--address {address}: expected ray://HOST:PORT (the Ray Client "
                         "server's host and port, 10001 unless `ray start --head` was given "
                         "--ray-client-server-port)")
    if found is None:
        return  # None (a local instance), "auto" or a malformed HOST:PORT: Ray says at once
    host, port = found[1].strip("[]"), int(found[2])
    if not 0 < port < 65536:
        raise InputError(f"--address {address}: port {port}: expected a port in 1..65535")
    try:
        with socket.create_connection((host, port), RAY_CONNECT_TIMEOUT_S) as link:
            link.settimeout(RAY_CONNECT_TIMEOUT_S)
            link.sendall(_HTTP2_PREFACE + _HTTP2_SETTINGS)
            head = _receive(link, 9, time.monotonic() + RAY_CONNECT_TIMEOUT_S)
    except (OSError, ValueError, OverflowError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
        raise InputError(f"--address {address}: no Ray cluster answers there ({reason}); "
                         "start one with `ray start --head`") from None
    if len(head) < 9 or head[3] != _HTTP2_SETTINGS_TYPE:
        what = "closed the connection" if not head else "answered something else"
        raise InputError(f"--address {address}: not a Ray cluster (it {what}; Ray speaks "
                         "gRPC); check the host and port (`ray status` on the head node "
                         "shows them)")


_HTTP2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n"
_HTTP2_SETTINGS = b"\x00\x00\x00\x04\x00\x00\x00\x00\x00"  # an empty SETTINGS frame
_HTTP2_SETTINGS_TYPE = 0x04


def _receive(link: socket.socket, size: int, deadline: float) -> bytes:
    """Up to `size` bytes, fewer if the peer closes the connection; a timeout past
    `deadline` raises OSError."""
    data = b""
    while len(data) < size:
        link.settimeout(max(deadline - time.monotonic(), 0.001))
        chunk = link.recv(size - len(data))
        if not chunk:
            break
        data += chunk
    return data


_RAY_DEATHS = ("WorkerCrashedError", "NodeDiedError", "OutOfMemoryError", "ObjectLostError",
               "LocalRayletDiedError", "TaskUnschedulableError")
"""Ray's errors for a task whose worker or node went away (not the job's own failure)."""


def _ray_tasks(ray: Any, jobs: Sequence[Job], window: int) -> Records:
    """One Ray task per job, at most `window` in flight; records streamed back with
    `ray.wait` as tasks finish."""
    task = ray.remote(num_cpus=1, max_retries=0)(run_job)
    died = tuple(getattr(ray.exceptions, name) for name in _RAY_DEATHS
                 if hasattr(ray.exceptions, name))
    waiting = list(jobs)[::-1]
    pending: list[Any] = []
    lost = 0
    try:
        while waiting or pending:
            while waiting and len(pending) < window:
                pending.append(task.remote(waiting.pop()))
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                try:
                    record = ray.get(ref)
                except ray.exceptions.RayTaskError as exc:
                    raise exc.as_instanceof_cause() from None  # the job's own exception
                except died:
                    lost += 1  # its worker died; the others run on
                    continue
                yield record
        if lost:
            raise WorkerLostError(f"--backend ray: {_jobs(lost)} did not finish: the worker "
                                  "running it died (killed, or out of memory)")
    finally:
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)
