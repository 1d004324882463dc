"""DUBIOUS as a `Planner` (docs/method.md sections 5-7): STOMP on the per-waypoint cost, for the
scenario's strategy, or every candidate for "auto"; shown with the baselines."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping

import numpy as np

from dubious_sim.planning import planner
from dubious_sim.planning.planner import Plan
from dubious_sim.planning.problem import Problem
from dubious_sim.planning.protocol import ExistingJob, PlanLog, ProgressHook, baseline_jobs
from dubious_sim.planning.stomp import IterLog
from dubious_sim.world.scenario import PlannerSettings, Scenario


class DubiousPlanner:
    """The paper's planner: `planner.planned` on the scenario as known at t = 0."""

    name = "dubious"
    needs_existing = False
    searching = "STOMP"

    def existing_jobs(self, problem: Problem) -> list[ExistingJob]:
        """The baselines (`planner.baseline_labels`), which the reports compare it with."""
        return baseline_jobs(problem)

    def plan(self, problem: Problem, settings: PlannerSettings, rng: np.random.Generator, *,
             existing: Callable[[], Mapping[str, Plan]],
             progress: ProgressHook | None = None, snapshots: tuple[int, ...] = ()) -> Plan:
        """`planner.planned`; `snapshots`: the STOMP iterations whose paths its result keeps."""
        callback = None
        if progress is not None:
            def callback(log: IterLog) -> None:
                progress(PlanLog(log.iteration, settings.iterations, log.path))

        return planner.planned(problem.known(0.0), settings, rng, snapshots=snapshots,
                               callback=callback, world=problem.world)

    def shown_with(self, problem: Problem, existing: Mapping[str, Plan]) -> dict[str, Plan]:
        """Every baseline."""
        return dict(existing)

    def replan(self, problem: Problem, previous: Plan, warm: np.ndarray, *, fixed: int,
               iterations: int, rng: np.random.Generator, at: float) -> np.ndarray:
        """`planner.replan` with the plan's strategy and decoy."""
        strategy = previous.strategy if previous.strategy in planner.ALPHA else "decoy"
        return planner.replan(problem.known(at), warm, fixed=fixed, strategy=strategy,
                              decoy_goal=previous.decoy_goal, iterations=iterations,
                              rng=rng, world=problem.world).waypoints

    def work(self, scenario: Scenario, *, shown: bool) -> tuple[float, int]:
        """STOMP's per candidate (each of auto's), and the planned baselines' when `shown`."""
        p = scenario.planner
        per_observer = p.iterations * (p.rollouts + 1) * p.waypoints
        plans = [len(scenario.observers)] * len(planner.candidates(scenario))
        if shown:  # max-legible, max-decoy: one observer each
            plans += [1] * sum(planner.baseline_scenario(scenario, label) is not None
                               for label in planner.BASELINES if label != "straight")
        return float(sum(per_observer * (o + len(scenario.goals)) for o in plans)), len(plans)


def dubious_work(scenario: Scenario, *, shown: bool) -> tuple[float, int]:
    """`DubiousPlanner.work` of the scenario with "auto" (every candidate): what a planner
    that compares with every DUBIOUS plan adds."""
    return DubiousPlanner().work(dataclasses.replace(scenario, strategy="auto"), shown=shown)
