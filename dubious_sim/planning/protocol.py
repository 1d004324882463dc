"""The one protocol every planner implements (docs/architecture.md, "Planners").

A planner makes a plan from a prepared problem, its settings and a seeded generator; names the
existing paths it is compared with (planned meanwhile, in helper processes, by `background`),
and which of them its reports show; re-optimises a plan's remainder in the closed loop with a
fixed prefix and a warm start; and says how much work a plan is, for the work cap. DUBIOUS
(`dubious_planner`) and the direct planner (`direct_planner`) are its built-in implementations;
`registry` finds them and the plug-ins' by name, once.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from dubious_sim.planning import planner as planner_
from dubious_sim.planning.planner import Plan
from dubious_sim.planning.problem import Problem
from dubious_sim.world.scenario import PlannerSettings, Scenario

ExistingJob = tuple[str, Callable[[], Plan | None]]
"""(label, how to plan it) of one existing path; the plan is None where it is undefined for
the scenario (max-decoy without a decoy goal)."""


@dataclass(frozen=True)
class PlanLog:
    """What a planner's progress callback receives, after each step of its search."""

    done: int
    """Steps done so far (STOMP iterations, generations), 1-based."""
    total: int
    """Steps the plan takes at most (the settings' budget)."""
    path: np.ndarray | None = None
    """The best path so far, shape (N, 2), [m]; None where the planner does not say."""


ProgressHook = Callable[[PlanLog], None]
"""A planner's progress callback."""


@runtime_checkable
class Planner(Protocol):
    """A way of making a plan, registered by `name` (`[planner] method`)."""

    name: str
    """Its registered name; its plans carry it as `Plan.label`."""
    needs_existing: bool
    """Whether `plan` compares with the existing paths (it calls `existing`); if not, they
    are only shown beside the plan, and may be planned after it."""
    searching: str
    """What progress reports call its search, e.g. "STOMP"."""

    def existing_jobs(self, problem: Problem) -> list[ExistingJob]:
        """The paths the plan is compared with (and, with `needs_existing`, must beat), in
        order, each planned with its own generator from the scenario's seed (so any process
        may plan any of them and the paths are the same)."""
        ...

    def plan(self, problem: Problem, settings: PlannerSettings, rng: np.random.Generator, *,
             existing: Callable[[], Mapping[str, Plan]],
             progress: ProgressHook | None = None, snapshots: tuple[int, ...] = ()) -> Plan:
        """The plan for `problem` with `settings`, its randomness from `rng` alone.

        Args:
            problem: the prepared problem (its scenario as the planner knows it at t = 0).
            settings: the planner settings (the scenario's, or a caller's).
            rng: the plan's generator, seeded by the caller (`numpy.random.default_rng(seed)`).
            existing: waits for and returns the existing plans, {label: Plan}, in
                `existing_jobs` order; called at most once, only by a planner that
                `needs_existing`, after its own search.
            progress: called after each step of the search.
            snapshots: the steps whose paths the plan's result keeps, for the recording's
                timeline (STOMP's iterations; a planner may ignore them).

        Raises:
            DubiousError: the problem has no plan (one line saying why).
        """
        ...

    def shown_with(self, problem: Problem, existing: Mapping[str, Plan]) -> dict[str, Plan]:
        """Which of the existing plans the reports compare the plan with and draw beside it,
        {label: Plan}."""
        ...

    def replan(self, problem: Problem, previous: Plan, warm: np.ndarray, *, fixed: int,
               iterations: int, rng: np.random.Generator, at: float) -> np.ndarray:
        """The plan's remainder re-optimised at time `at` [s] (docs/method.md section 10), on
        the scenario as known then (`Problem.known`): waypoints 0..`fixed` of the warm start
        `warm` (N, 2) [m] kept, the last one too; `previous` is the plan being carried out
        (its strategy and decoy are kept); `iterations` the budget (a share of the plan's);
        shape (N, 2), [m]."""
        ...

    def work(self, scenario: Scenario, *, shown: bool) -> tuple[float, int]:
        """The planning a plan takes, in the work cap's units (iterations x (rollouts + 1) x
        waypoints x (observers + goals), summed), and how many plans, counting the existing
        paths when `shown` or when the plan needs them."""
        ...


def baseline_jobs(problem: Problem) -> list[ExistingJob]:
    """The scenario's baselines (`planner.baseline_labels`) as existing jobs: what a planner
    that only needs to be compared with them gives as its `existing_jobs`."""
    s = problem.scenario
    return [(label, functools.partial(planner_.baseline, s, label, world=problem.world))
            for label in planner_.baseline_labels(s)]


def existing_plans(jobs: list[ExistingJob], *, part: tuple[int, int] = (0, 1),
                   after_first: Callable[[], None] | None = None) -> dict[str, Plan]:
    """The plans of `jobs`, {label: Plan} in order, the undefined ones left out.

    Args:
        jobs: from `Planner.existing_jobs`.
        part: (k, m): only the k-th of every m of them, so that m processes can share the
            work (each plan seeds its own generator: the paths are the same).
        after_first: called once the first of them is planned.
    """
    k, m = part
    plans: dict[str, Plan] = {}
    for index, (label, make) in enumerate(jobs[k::m]):
        found = make()
        if found is not None:
            plans[label] = found
        if index == 0 and after_first is not None:
            after_first()
    return plans


def plan_here(planner: Planner, problem: Problem, *, settings: PlannerSettings | None = None,
              rng: np.random.Generator | None = None, progress: ProgressHook | None = None
              ) -> Plan:
    """A plan made in this process, the existing paths planned here too if the planner asks
    for them (`background.planning` makes the same plan sooner on several cores).

    Args:
        planner: from `registry.planner_for`.
        problem: the prepared problem.
        settings: default the scenario's.
        rng: default `numpy.random.default_rng(settings.seed)`.
        progress: the planner's progress callback.
    """
    settings = problem.scenario.planner if settings is None else settings
    rng = np.random.default_rng(settings.seed) if rng is None else rng
    return planner.plan(problem, settings, rng,
                        existing=lambda: existing_plans(planner.existing_jobs(problem)),
                        progress=progress)
