"""Planning in a helper process while the caller does other work (`run`'s start-up).

OS plumbing only (fork, a pipe, PR_SET_PDEATHSIG), kept beside the wiring it serves and out
of the planner, which stays a set of pure functions.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the planner is imported where it is used: `cli` imports this module early
    from dubious_sim.planning import stomp
    from dubious_sim.planning.direct import DirectLog, DirectResult
    from dubious_sim.planning.planner import Plan
    from dubious_sim.world.scenario import Scenario

JOBS = ("plan", "baselines", "existing")
"""What a helper process can plan: the DUBIOUS plan (`planner.plan`), the baselines
(`planner.planned_baselines`), or every path the direct planner must beat (rule 1,
`direct.existing_plans`, the baselines among them)."""


def die_with_parent() -> None:
    """In a forked helper (the planner, a sweep's worker): end when the parent ends, even by
    SIGKILL; leave Ctrl-C to it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:  # Linux: PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)
    except (OSError, AttributeError):
        pass
    if os.getppid() == 1:  # the parent died before prctl took effect
        os._exit(1)


def _first_run_turn(scenario: Scenario, first_run: tuple[Any, bool]
                    ) -> Callable[[], None] | None:
    """A helper's turn on a first run (`existing_in_background`): the leader waits for the
    scoring kernels and returns what to call after its first plan; another helper compiles
    the scoring kernels, then waits for the leader's first plan (and returns None)."""
    from dubious_sim.planning import planner

    (scored, planned), leader = first_run
    if leader:
        # STOMP's kernels once the scoring ones are made: two compilers at a time on two
        # cores, the caller's search being the other.
        scored.wait(FIRST_PLAN_WAIT_S)
        return planned.set
    from dubious_sim.observers import scores

    # The caller's search scores from its first generation: compiled here, meanwhile, numba's
    # cache on disk hands the kernels to it. Then wait for the leader's first plan, whose
    # kernels this helper then loads instead of compiling them again.
    try:
        scores.evaluate(scenario, planner.straight_line(
            scenario.start, scenario.goal_position, scenario.planner.waypoints))
    finally:
        scored.set()
    planned.wait(FIRST_PLAN_WAIT_S)
    return None


def _worker(scenario: Scenario, snapshots: Sequence[int], every: int, conn: Any,
            jobs: Sequence[str] = ("plan", "baselines"), part: tuple[int, int] = (0, 1),
            first_run: tuple[Any, bool] | None = None) -> None:
    """The helper process: each job of `JOBS` in order, each sent when done (of the existing
    paths the `part` of `direct.existing_plans`); before the DUBIOUS plan, its progress every
    `every` iterations (0: none). `first_run` ((scored, planned) events, leader): see
    `existing_in_background`."""
    die_with_parent()
    from dubious_sim.planning import direct, planner

    def report(log: stomp.IterLog) -> None:
        if log.iteration % every == 0 or log.iteration == scenario.planner.iterations:
            conn.send(("progress", log.iteration))

    after_first: Callable[[], None] | None = None
    try:
        if first_run is not None:
            after_first = _first_run_turn(scenario, first_run)
        for job in jobs:
            if job == "plan":
                conn.send(("ok", planner.plan(scenario, snapshots=snapshots,
                                              callback=report if every > 0 else None)))
            elif job == "baselines":
                conn.send(("ok", planner.planned_baselines(scenario)))
            else:
                conn.send(("ok", direct.existing_plans(scenario, part=part,
                                                       after_first=after_first)))
    except BaseException as exc:  # re-raised in the parent
        try:
            conn.send(("error", exc))
        except Exception:  # an exception that does not pickle: its text then
            conn.send(("error", RuntimeError(f"{type(exc).__name__}: {exc}")))
    finally:
        if first_run is not None and first_run[1]:
            first_run[0][1].set()  # the leader never leaves another helper waiting
        conn.close()


FIRST_PLAN_WAIT_S = 120.0
"""The longest a helper waits for the leader's first plan on a first run (a safety bound: the
leader signals even when it fails)."""


@contextlib.contextmanager
def interrupts_deferred() -> Iterator[None]:
    """Hold Ctrl-C (SIGINT) back while the block runs and deliver it right after.

    For the moments when a KeyboardInterrupt does harm instead of stopping the command: while
    an engine's extension module initialises (it may turn the interrupt into an ImportError
    and print a traceback) and across a fork (Python's at-fork callbacks swallow it, and the
    command would carry on). The Python-level handler is swapped for one that only notes the
    signal, then the previous handler is called with it: blocking the signal instead would
    not do, as any other thread (a BLAS pool) would still take it. Only in the main thread,
    where Python handles signals.
    """
    previous = signal.getsignal(signal.SIGINT)
    if threading.current_thread() is not threading.main_thread() or not callable(previous):
        yield
        return
    caught: list[int] = []
    signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught:
            previous(signal.SIGINT, None)  # Python's (or cli's) handler: KeyboardInterrupt


class Background:
    """Plans made in a helper process, one result per job, in order (by default the DUBIOUS
    plan, then the baselines)."""

    def __init__(self, receive: Callable[[], tuple[str, Any]],
                 progress: Callable[[int], None] | None,
                 jobs: Sequence[str] = ("plan", "baselines")) -> None:
        self._receive = receive
        self._progress = progress
        self._jobs = tuple(jobs)
        self._results: list[Any] = []

    def _result(self, index: int) -> Any:
        while len(self._results) <= index:
            kind, value = self._receive()
            if kind == "progress":
                if self._progress is not None:
                    self._progress(value)  # in this process, in order, while waiting
            else:
                self._results.append(value)
        return self._results[index]

    def _job(self, job: str) -> Any:
        if job not in self._jobs:
            raise ValueError(f"the helper was not asked for {job!r} (jobs: {self._jobs})")
        return self._result(self._jobs.index(job))

    def plan(self) -> Plan:
        """Wait for the DUBIOUS plan (as `plan(scenario, snapshots=..., callback=...)`)."""
        return self._job("plan")

    def baselines(self) -> dict[str, Plan]:
        """Wait for every defined baseline, {label: Plan}."""
        return self._job("baselines")

    def existing(self) -> dict[str, Plan]:
        """Wait for every path the direct planner must beat, {label: Plan}
        (`direct.existing_plans`)."""
        return self._job("existing")


@contextlib.contextmanager
def plans_in_background(scenario: Scenario, *, snapshots: Sequence[int] = (),
                        progress: Callable[[int], None] | None = None, every: int = 1,
                        jobs: Sequence[str] = ("plan", "baselines"),
                        part: tuple[int, int] = (0, 1),
                        first_run: tuple[Any, bool] | None = None) -> Iterator[Background]:
    """Plan in a forked process while the caller does other work: the `jobs` of `JOBS`, in
    order (by default DUBIOUS, then the baselines).

    On two cores the caller's own work (importing the engines, the direct planner's search)
    overlaps the planning. Each plan seeds its own generator, so the paths are the same as
    planned in-process. The helper reports the DUBIOUS plan's progress every `every` STOMP
    iterations (and at the last); `progress(iteration)` is called with it in this process,
    while `plan()` waits. The helper dies with this process (even on SIGKILL) and is killed
    when the block exits early. Falls back to planning on demand where fork is unavailable.
    `part` (k, m) asks for the k-th of every m existing paths (`direct.existing_plans`).
    """
    from dubious_sim.planning import direct, planner

    unknown = [job for job in jobs if job not in JOBS]
    if unknown:
        raise ValueError(f"jobs: {unknown}: expected some of {', '.join(JOBS)}")
    try:
        context = multiprocessing.get_context("fork")
    except ValueError:
        def advance(log: stomp.IterLog) -> None:
            if progress is not None and (log.iteration % every == 0
                                         or log.iteration == scenario.planner.iterations):
                progress(log.iteration)

        make = {"plan": lambda: planner.plan(scenario, snapshots=snapshots, callback=advance),
                "baselines": lambda: planner.planned_baselines(scenario),
                "existing": lambda: direct.existing_plans(scenario, part=part)}
        pending = iter([make[job] for job in jobs])
        yield Background(lambda: ("ok", next(pending)()), None, jobs)
        return
    receiver, sender = context.Pipe(duplex=False)
    worker = context.Process(target=_worker, daemon=True,
                             args=(scenario, snapshots, every if progress else 0, sender,
                                   tuple(jobs), part, first_run))
    with interrupts_deferred():  # the helper ignores SIGINT from its first instruction on
        worker.start()
    sender.close()

    def receive() -> tuple[str, Any]:
        try:
            status, value = receiver.recv()
        except EOFError:
            worker.join()
            raise RuntimeError(f"the planner process died (exit code {worker.exitcode})") \
                from None
        if status == "error":
            raise value
        return status, value

    try:
        yield Background(receive, progress, jobs)
    finally:
        receiver.close()
        if worker.is_alive():
            worker.kill()
        worker.join()


EXISTING_PROCESSES = 2
"""Helper processes that share the paths a direct plan must beat (rule 1) while this one
searches: on two cores the three keep both busy (one helper would leave the search's core idle
once it is done, and the existing paths take about three times as long as the search)."""


class Existing:
    """The paths a direct plan must beat, planned by helper processes (`existing_in_background`)."""

    def __init__(self, scenario: Scenario, helpers: Sequence[Background],
                 cached: dict[str, Plan] | None = None) -> None:
        self._scenario, self._helpers = scenario, helpers
        self._found = cached

    def existing(self) -> dict[str, Plan]:
        """Wait for every one, {label: Plan} in `direct.existing_labels` order (from the
        cache of `existing_cache` when it has them; stored there once planned)."""
        from dubious_sim import existing_cache
        from dubious_sim.planning import direct

        if self._found is None:
            found: dict[str, Plan] = {}
            for helper in self._helpers:
                found.update(helper.existing())
            self._found = {k: found[k] for k in direct.existing_labels(self._scenario)
                           if k in found}
            existing_cache.store(self._scenario, self._found)
        return self._found


def stomp_compiled() -> bool:
    """Whether this process has STOMP's kernels compiled or loaded (a fresh process has not)."""
    from dubious_sim.planning import stomp_kernels

    return bool(stomp_kernels.rollouts.signatures)


@contextlib.contextmanager
def existing_in_background(scenario: Scenario, *, processes: int = EXISTING_PROCESSES
                           ) -> Iterator[Existing]:
    """Plan every path the direct planner must beat in `processes` forked helpers, each a
    share of them (`direct.existing_plans(part=...)`), while the caller searches.

    On a first run (this process has not compiled STOMP's kernels: every helper would compile
    them, at once, on the same two cores) the first helper leads: the others compile the
    scoring kernels the caller's search needs (numba's cache on disk passes them on), the
    leader then its first plan's, and the others load those from the cache. So two
    compilers share the two cores, not four; the plans are the same.

    When the disk cache (`existing_cache`) has them, no helper starts: they are read.
    """
    from dubious_sim import existing_cache

    cached = existing_cache.load(scenario)
    if cached is not None:
        yield Existing(scenario, (), cached)
        return
    first = None
    if processes > 1 and not stomp_compiled():
        try:
            context = multiprocessing.get_context("fork")
            first = (context.Event(), context.Event())  # scoring compiled, first plan made
        except ValueError:  # no fork: the helpers plan on demand, in this process
            first = None
    with contextlib.ExitStack() as stack:
        helpers = [stack.enter_context(plans_in_background(
            scenario, jobs=("existing",), part=(k, processes),
            first_run=None if first is None else (first, k == 0)))
                   for k in range(processes)]
        yield Existing(scenario, helpers)


def direct_plan(scenario: Scenario, *, callback: Callable[[DirectLog], None] | None = None,
                processes: int = EXISTING_PROCESSES
                ) -> tuple[DirectResult, dict[str, Plan], float]:
    """The direct plan (docs/method.md section 8) with the paths it must beat (rule 1)
    planned in helper processes while this one searches: the same result as
    `direct.optimise`, sooner on two cores.

    Returns:
        The result, every existing plan {label: Plan} (the baselines among them) and the
        wall time of the whole, [s].
    """
    from dubious_sim.planning import direct

    began = time.perf_counter()
    with existing_in_background(scenario, processes=processes) as helpers:
        found = direct.search(scenario, callback=callback)
        existing = helpers.existing()
    result = direct.decide(scenario, found, {k: p.waypoints for k, p in existing.items()})
    return result, existing, time.perf_counter() - began
