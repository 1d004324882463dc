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
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from dubious_sim.planning import planner, stomp
from dubious_sim.planning.planner import Plan
from dubious_sim.world.scenario import Scenario


def _die_with_parent() -> None:
    """In the forked planner: end when the parent ends, even by SIGKILL; leave Ctrl-C to it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:  # Linux: PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)
    except (OSError, AttributeError):
        pass
    if os.getppid() == 1:  # the parent died before prctl took effect
        os._exit(1)


def _worker(scenario: Scenario, snapshots: Sequence[int],
            callback: Callable[[stomp.IterLog], None] | None, conn: Any) -> None:
    """The helper process: the DUBIOUS plan first, then the baselines, each sent when done."""
    _die_with_parent()
    try:
        conn.send(("ok", planner.plan(scenario, snapshots=snapshots, callback=callback)))
        conn.send(("ok", planner.planned_baselines(scenario)))
    except BaseException as exc:  # re-raised in the parent
        try:
            conn.send(("error", exc))
        except Exception:  # an exception that does not pickle: its text then
            conn.send(("error", RuntimeError(f"{type(exc).__name__}: {exc}")))
    finally:
        conn.close()


class Background:
    """Plans made in a helper process, in order: the DUBIOUS plan, then the baselines."""

    def __init__(self, receive: Callable[[], Any]) -> None:
        self._receive = receive
        self._results: list[Any] = []

    def _result(self, index: int) -> Any:
        while len(self._results) <= index:
            self._results.append(self._receive())
        return self._results[index]

    def plan(self) -> Plan:
        """Wait for the DUBIOUS plan (as `plan(scenario, snapshots=..., callback=...)`)."""
        return self._result(0)

    def baselines(self) -> dict[str, Plan]:
        """Wait for every defined baseline, {label: Plan}."""
        return self._result(1)


@contextlib.contextmanager
def plans_in_background(scenario: Scenario, *, snapshots: Sequence[int] = (),
                        callback: Callable[[stomp.IterLog], None] | None = None,
                        ) -> Iterator[Background]:
    """Plan DUBIOUS and the baselines in a forked process while the caller does other work.

    On two cores the caller's own start-up (importing the engines, say) overlaps the planning.
    Each plan seeds its own generator, so the paths are the same as planned in-process; the
    callback runs in the helper (it may draw a progress bar on the inherited stderr). The
    helper dies with this process (even on SIGKILL) and is killed when the block exits early.
    Falls back to planning on demand where fork is unavailable.
    """
    try:
        context = multiprocessing.get_context("fork")
    except ValueError:
        pending = iter((lambda: planner.plan(scenario, snapshots=snapshots, callback=callback),
                        lambda: planner.planned_baselines(scenario)))
        yield Background(lambda: next(pending)())
        return
    receiver, sender = context.Pipe(duplex=False)
    worker = context.Process(target=_worker, args=(scenario, snapshots, callback, sender),
                             daemon=True)
    worker.start()
    sender.close()

    def receive() -> Any:
        try:
            status, value = receiver.recv()
        except EOFError:
            raise RuntimeError(f"the planner process died (exit code {worker.exitcode})") \
                from None
        if status != "ok":
            raise value
        return value

    try:
        yield Background(receive)
    finally:
        receiver.close()
        if worker.is_alive():
            worker.kill()
        worker.join()
