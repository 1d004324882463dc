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
from dubious_sim.errors import DubiousError, InputError
from dubious_sim.execution import prepare
from dubious_sim.experiments.sweep_file import JOB_FORMAT, Job, scenario_of
from dubious_sim.observers import metrics, scores
from dubious_sim.planning import planner, protocol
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
    except DubiousError as exc:
        record.update(status="failed", error=" ".join(str(exc).split()))
    record["elapsed_s"] = time.perf_counter() - began
    return record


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
        workers: at most this many jobs at once (process: worker processes, default every
            CPU; ray: the local instance's CPUs, or the tasks in flight on a cluster).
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


def default_workers() -> int:
    """The CPUs this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _processes(jobs: Sequence[Job], workers: int | None) -> Records:
    """Local worker processes (concurrent.futures) that die with this process, even on
    SIGKILL."""
    context = _start_method()
    count = min(workers or default_workers(), len(jobs))
    pool = concurrent.futures.ProcessPoolExecutor(count, mp_context=context,
                                                  initializer=background.die_with_parent)
    try:
        with background.interrupts_deferred():  # the workers start here: a Ctrl-C lands after
            futures = [pool.submit(run_job, job) for job in jobs]
        for future in concurrent.futures.as_completed(futures):
            yield future.result()
    finally:
        # Python 3.11's pool has no public way to end running workers; shutdown alone would
        # wait for every running job.
        for process in list(getattr(pool, "_processes", {}).values()):
            with contextlib.suppress(OSError):
                process.kill()
        pool.shutdown(wait=True, cancel_futures=True)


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
    here. Ray's errors are translated into ours here."""
    ray = _ray_module()
    started = not ray.is_initialized()
    if started:
        _check_reachable(address)
        options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                   "logging_level": "ERROR"}
        if address is None and workers is not None:
            options["num_cpus"] = workers
        try:
            ray.init(address=address, **options)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = "a local Ray instance" if address is None else f"Ray at {address}"
            raise InputError(f"--backend ray: cannot start or reach {where}: "
                             f"{' '.join(str(exc).split())}") from None
    try:
        cpus = max(int(ray.cluster_resources().get("CPU", 1)), 1)
        # On a cluster --workers caps the tasks in flight; locally it sized the instance.
        yield ray, (max(1, workers or cpus) if address is not None else 2 * cpus)
    finally:
        if started:
            ray.shutdown()


def _check_reachable(address: str | None) -> None:
    """Refuse at once a HOST:PORT (or ray://HOST:PORT) that nothing answers on."""
    found = None if address is None else re.fullmatch(r"(?:ray://)?([^:/]+):(\d+)", address)
    if found is None:
        return  # None (a local instance) or "auto": Ray says at once if there is none
    try:
        socket.create_connection((found[1], int(found[2])), RAY_CONNECT_TIMEOUT_S).close()
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
        raise InputError(f"--address {address}: no Ray cluster answers there ({reason}); "
                         "start one with `ray start --head`") from None


def _ray_tasks(ray: Any, jobs: Sequence[Job], window: int) -> Records:
    """One Ray task per job, at most `window` in flight; records streamed back with
    `ray.wait` as tasks finish."""
    task = ray.remote(num_cpus=1, max_retries=0)(run_job)
    waiting = list(jobs)[::-1]
    pending: list[Any] = []
    try:
        while waiting or pending:
            while waiting and len(pending) < window:
                pending.append(task.remote(waiting.pop()))
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                try:
                    yield ray.get(ref)
                except ray.exceptions.RayTaskError as exc:
                    raise exc.as_instanceof_cause() from None  # the job's own exception
    finally:
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)
