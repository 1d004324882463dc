"""Planning on every core: which process plans what, and in which order numba compiles.

`planning` makes a plan and the existing paths it is compared with, for any `Planner`: OS
plumbing (fork, a pipe, PR_SET_PDEATHSIG) and the first run's compile order, kept out of the
planners, which stay pure functions of their problem, settings and generator.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the planner is imported where it is used: `cli` imports this module early
    import numpy as np

    from dubious_sim.planning.planner import Plan
    from dubious_sim.planning.problem import Problem
    from dubious_sim.planning.protocol import ExistingJob, PlanLog, Planner
    from dubious_sim.world.scenario import PlannerSettings, Scenario

Task = Callable[[Callable[[Any], None]], Any]
"""What a helper process runs: called with a function that sends a progress value to the
caller; its result is sent back when done."""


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


def _worker(tasks: Sequence[Task], conn: Any) -> None:
    """The helper process: each task in order, each result sent when done, its progress
    values before it."""
    die_with_parent()

    def report(value: Any) -> None:
        conn.send(("progress", value))

    try:
        for task in tasks:
            conn.send(("ok", task(report)))
    except BaseException as exc:  # re-raised in the parent
        try:
            conn.send(("error", exc))
        except Exception:  # an exception that does not pickle: its text then
            conn.send(("error", RuntimeError(f"{type(exc).__name__}: {exc}")))
    finally:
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


class Helper:
    """Results of tasks run in a helper process, one per task, in order."""

    def __init__(self, receive: Callable[[], tuple[str, Any]],
                 progress: Callable[[Any], None] | None) -> None:
        self._receive = receive
        self._progress = progress
        self._results: list[Any] = []

    def result(self, index: int) -> Any:
        """Wait for the result of task `index`; the progress values sent meanwhile go to
        `progress`, in this process, in order."""
        while len(self._results) <= index:
            kind, value = self._receive()
            if kind == "progress":
                if self._progress is not None:
                    self._progress(value)
            else:
                self._results.append(value)
        return self._results[index]


@contextlib.contextmanager
def in_background(tasks: Sequence[Task], *, progress: Callable[[Any], None] | None = None
                  ) -> Iterator[Helper]:
    """Run `tasks` in order in a forked process while the caller does other work.

    On two cores the caller's own work (importing the engines, a search) overlaps them. The
    helper dies with this process (even on SIGKILL) and is killed when the block exits early.
    Falls back to running each task on demand where fork is unavailable.
    """
    try:
        context = multiprocessing.get_context("fork")
    except ValueError:
        pending = iter(tasks)
        yield Helper(lambda: ("ok", next(pending)(progress or (lambda value: None))), None)
        return
    receiver, sender = context.Pipe(duplex=False)
    worker = context.Process(target=_worker, daemon=True, args=(tuple(tasks), sender))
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
        yield Helper(receive, progress)
    finally:
        receiver.close()
        if worker.is_alive():
            worker.kill()
        worker.join()


EXISTING_PROCESSES = 2
"""Helper processes that share the paths a plan must beat while this one searches: on two
cores the three keep both busy (one helper would leave the search's core idle once it is done,
and the direct planner's existing paths take about three times as long as its search)."""


class Existing:
    """The existing paths of a plan, planned by helper processes (`existing_in_background`)."""

    def __init__(self, jobs: list[ExistingJob], helpers: Sequence[Helper], index: int) -> None:
        self._jobs, self._helpers, self._index = jobs, helpers, index

    def existing(self) -> dict[str, Plan]:
        """Wait for every one, {label: Plan} in the jobs' order."""
        found: dict[str, Plan] = {}
        for helper in self._helpers:
            found.update(helper.result(self._index))
        return {label: found[label] for label, _ in self._jobs if label in found}


def stomp_compiled() -> bool:
    """Whether this process has STOMP's kernels compiled or loaded (a fresh process has not)."""
    from dubious_sim.planning import stomp_kernels

    return bool(stomp_kernels.rollouts.signatures)


def _existing_task(scenario: Scenario, jobs: list[ExistingJob], part: tuple[int, int],
                   first_run: tuple[Any, bool] | None) -> Task:
    """The task of planning the `part` of `jobs` (`protocol.existing_plans`), on a first run
    taking its turn at compiling (`_first_run_turn`)."""
    def task(report: Callable[[Any], None]) -> dict[str, Plan]:
        from dubious_sim.planning import protocol

        after_first = None
        try:
            if first_run is not None:
                after_first = _first_run_turn(scenario, first_run)
            return protocol.existing_plans(jobs, part=part, after_first=after_first)
        finally:
            if first_run is not None and first_run[1]:
                first_run[0][1].set()  # the leader never leaves another helper waiting

    return task


@contextlib.contextmanager
def existing_in_background(scenario: Scenario, jobs: list[ExistingJob], *,
                           processes: int = EXISTING_PROCESSES) -> Iterator[Existing]:
    """Plan the existing paths `jobs` in `processes` forked helpers, each a share of them,
    while the caller searches.

    On a first run (this process has not compiled STOMP's kernels: every helper would compile
    them, at once, on the same two cores) the first helper leads: the others compile the
    scoring kernels the caller's search needs (numba's cache on disk passes them on), the
    leader then its first plan's, and the others load those from the cache. So two
    compilers share the two cores, not four; the plans are the same.
    """
    first = None
    if processes > 1 and not stomp_compiled():
        try:
            context = multiprocessing.get_context("fork")
            first = (context.Event(), context.Event())  # scoring compiled, first plan made
        except ValueError:  # no fork: the helpers plan on demand, in this process
            first = None
    with contextlib.ExitStack() as stack:
        helpers = [stack.enter_context(in_background([_existing_task(
            scenario, jobs, (k, processes), None if first is None else (first, k == 0))]))
            for k in range(processes)]
        yield Existing(jobs, helpers, 0)


class Planning:
    """A plan and its existing paths, made by `planning`."""

    def __init__(self, plan: Callable[[], Plan], existing: Callable[[], dict[str, Plan]]
                 ) -> None:
        self._plan, self._existing = plan, existing
        self._made: list[Plan] = []

    def plan(self) -> Plan:
        """Make or wait for the plan."""
        if not self._made:
            self._made.append(self._plan())
        return self._made[0]

    def existing(self) -> dict[str, Plan]:
        """Wait for the existing plans, {label: Plan} in `Planner.existing_jobs` order."""
        return self._existing()


@contextlib.contextmanager
def planning(planner: Planner, problem: Problem, settings: PlannerSettings,
             rng: np.random.Generator, *, progress: Callable[[PlanLog], None] | None = None,
             every: int = 1, snapshots: tuple[int, ...] = (),
             meanwhile: Callable[[], object] | None = None,
             processes: int = EXISTING_PROCESSES) -> Iterator[Planning]:
    """A plan and its existing paths (`Planner.existing_jobs`), made on every core: which
    process makes what, and in which order numba compiles, is decided here.

    - When the disk cache of existing paths (`existing_cache`) holds every one: the plan
      here, alone, then `meanwhile`; no helper.
    - A planner that `needs_existing` searches here while `processes` helpers plan the
      existing paths; `meanwhile` runs when it asks for them, before waiting.
    - Another, with work to do `meanwhile` (`run` imports the engines): first the visibility
      masks and goal distances of the straight line here (what both processes need is then
      compiled once, on a first run, and inherited), then the plan and after it the existing
      paths in one helper, reporting every `every` steps; `meanwhile` here.
    - Another, with nothing to do meanwhile (`plan`): the plan here, alone, then its
      existing paths here, so the plan's `elapsed_s` is its own (not a share of two cores).

    Existing paths planned here or by helpers are added to the cache.

    The plan is the same in every arrangement (each existing path seeds its own generator; the
    plan's comes from `rng`).

    Args:
        planner: from `registry.planner_for`.
        problem: the prepared problem.
        settings: the plan's settings.
        rng: the plan's generator.
        progress: the planner's progress, in this process (from a helper: every `every`
            steps and at the last, without the path).
        every: see `progress`.
        snapshots: passed to `Planner.plan`.
        meanwhile: work for this process while the plan is made.
        processes: the helpers that share the existing paths of a planner that needs them.
    """
    jobs = planner.existing_jobs(problem)
    scenario = problem.scenario
    cached = _cached(scenario, jobs)
    if cached is not None or (meanwhile is None and not planner.needs_existing):
        # Every existing path in the disk cache, or nothing to do meanwhile: the plan alone
        # here, then its existing paths (from the cache, or planned here and stored), so the
        # plan's own time is what `bench` measures, not a share of two cores.
        def plan_alone() -> Plan:
            found = planner.plan(problem, settings, rng, existing=existing_here,
                                 progress=progress, snapshots=snapshots)
            if meanwhile is not None:
                meanwhile()
            return found

        def existing_here() -> dict[str, Plan]:
            nonlocal cached
            if cached is None:
                from dubious_sim.planning import protocol

                cached = protocol.existing_plans(jobs)
                _store(scenario, cached)
            return cached

        yield Planning(plan_alone, existing_here)
        return
    if planner.needs_existing:
        with existing_in_background(scenario, jobs, processes=processes) as helpers:
            waited: list[object] = []

            def existing() -> dict[str, Plan]:
                if meanwhile is not None and not waited:
                    waited.append(meanwhile())
                return _stored(scenario, helpers.existing())

            def plan_here() -> Plan:
                found = planner.plan(problem, settings, rng, existing=existing,
                                     progress=progress, snapshots=snapshots)
                if meanwhile is not None and not waited:
                    waited.append(meanwhile())
                return found

            yield Planning(plan_here, lambda: _stored(scenario, helpers.existing()))
        return
    _compile_shared(scenario)

    def plan_task(report: Callable[[Any], None]) -> Plan:
        def sent(log: PlanLog) -> None:
            if log.done % every == 0 or log.done == log.total:
                report(dataclasses.replace(log, path=None))

        return planner.plan(problem, settings, rng, existing=dict,
                            progress=sent if progress is not None else None,
                            snapshots=snapshots)

    with in_background([plan_task, _existing_task(scenario, jobs, (0, 1), None)],
                       progress=progress) as helper:
        def wait_for_plan() -> Plan:
            meanwhile()
            return helper.result(0)

        yield Planning(wait_for_plan, lambda: _stored(scenario, helper.result(1)))


def _cached(scenario: Scenario, jobs: list[ExistingJob]) -> dict[str, Plan] | None:
    """Every job's plan from the disk cache of existing paths (`existing_cache`), in the
    jobs' order; None unless it holds them all."""
    from dubious_sim import existing_cache

    held = existing_cache.load(scenario)
    if held is None or any(label not in held for label, _ in jobs):
        return None
    return {label: held[label] for label, _ in jobs}


def _store(scenario: Scenario, plans: dict[str, Plan]) -> None:
    """Add `plans` to the scenario's cache entry (a DUBIOUS plan's baselines and a direct
    plan's every existing path share one entry: the same label is the same path)."""
    from dubious_sim import existing_cache

    held = existing_cache.load(scenario) or {}
    if any(label not in held for label in plans):
        existing_cache.store(scenario, held | plans)


def _stored(scenario: Scenario, plans: dict[str, Plan]) -> dict[str, Plan]:
    """`plans`, once added to the cache (`_store`)."""
    _store(scenario, plans)
    return plans


def _compile_shared(scenario: Scenario) -> None:
    """What the observers see of the straight line and how far it is from the goals, before a
    helper forks: what the planner and the scoring both need is then made once, here, and the
    helper inherits it: on a first run (a fresh numba cache) the visibility and distance
    kernels, around obstacles the distance fields."""
    from dubious_sim.observers import visibility
    from dubious_sim.planning import planner
    from dubious_sim.world import distances

    line = planner.straight_line(scenario.start, scenario.goal_position,
                                 scenario.planner.waypoints)
    visibility.masks(scenario, line, times=visibility.waypoint_times(scenario, len(line)))
    distances.goal_sq_distances(scenario, line)


def planned(planner: Planner, problem: Problem, *, settings: PlannerSettings | None = None,
            progress: Callable[[PlanLog], None] | None = None,
            processes: int = EXISTING_PROCESSES) -> tuple[Plan, dict[str, Plan], float]:
    """`planning` at once, with the plan's own generator (`default_rng(settings.seed)`):
    the plan, its existing plans {label: Plan} and the wall time of the whole, [s]."""
    import numpy as np

    settings = problem.scenario.planner if settings is None else settings
    began = time.perf_counter()
    with planning(planner, problem, settings, np.random.default_rng(settings.seed),
                  progress=progress, processes=processes) as made:
        found = made.plan()
        existing = made.existing()
    return found, existing, time.perf_counter() - began
