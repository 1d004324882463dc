"""The direct planner as a `Planner` (docs/method.md section 8): its search, then rule 1 against
every path the tool already makes; shown with the baselines and the DUBIOUS plan."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping

import numpy as np

from dubious_sim.planning import direct, direct_replan, dubious_planner, planner
from dubious_sim.planning.planner import Plan
from dubious_sim.planning.problem import Problem
from dubious_sim.planning.protocol import ExistingJob, PlanLog, ProgressHook
from dubious_sim.world.precomputed import WorldData
from dubious_sim.world.scenario import PlannerSettings, Scenario


class DirectPlanner:
    """`direct.search` on the scenario as known at t = 0, then `direct.decide`."""

    name = "direct"
    needs_existing = True
    searching = "direct search"

    def existing_jobs(self, problem: Problem) -> list[ExistingJob]:
        """DUBIOUS for every strategy and decoy, then the baselines (`direct.existing_plans`)."""
        return direct.existing_jobs(problem.known(0.0), world=problem.world)

    def plan(self, problem: Problem, settings: PlannerSettings, rng: np.random.Generator, *,
             existing: Callable[[], Mapping[str, Plan]],
             progress: ProgressHook | None = None, snapshots: tuple[int, ...] = ()) -> Plan:
        """The search, then the existing paths (waited for only now), then rule 1; the plan's
        `details` is the `direct.DirectResult`."""
        began = time.perf_counter()
        known = dataclasses.replace(problem.known(0.0), planner=settings)
        total = search_steps(known, world=problem.world)
        callback = None
        if progress is not None:
            def callback(log: direct.DirectLog) -> None:
                progress(PlanLog(log.generation, total, log.path))

        found = direct.search(known, callback=callback, rng=rng, world=problem.world)
        paths = {label: p.waypoints for label, p in existing().items()}
        result = direct.decide(known, found, paths, world=problem.world)
        return dataclasses.replace(
            direct.as_plan(known, result, elapsed_s=time.perf_counter() - began),
            details=result)

    def shown_with(self, problem: Problem, existing: Mapping[str, Plan]) -> dict[str, Plan]:
        """The baselines among the existing plans, then the DUBIOUS plan of the scenario's
        strategy ("dubious", `direct.dubious_of`): planned once, shared with the comparison
        and the review."""
        s = problem.known(0.0)
        found = {k: existing[k] for k in planner.baseline_labels(s) if k in existing}
        return {**found, "dubious": direct.dubious_of(s, existing)}

    def replan(self, problem: Problem, previous: Plan, warm: np.ndarray, *, fixed: int,
               iterations: int, rng: np.random.Generator, at: float) -> np.ndarray:
        """`direct_replan.replan` (its own number of generations)."""
        return direct_replan.replan(problem.known(at), warm, fixed=fixed, rng=rng,
                                    world=problem.world).path

    def work(self, scenario: Scenario, *, shown: bool) -> tuple[float, int]:
        """Every path it must beat (DUBIOUS for every strategy and decoy and the baselines)
        and its search: each generation scores its population under every time law (an upper
        bound), once per starting path (at most one per side of each obstacle)."""
        work, plans = dubious_planner.dubious_work(scenario, shown=True)
        p = scenario.planner
        starts = 1 + 2 * len(scenario.obstacles)
        generations = min(p.iterations, starts * sum(g for _, g, _ in direct.LEVELS))
        laws = len(direct.TIME_LAWS) + 4  # the other time laws, constant speed, stops, sides
        work += (generations * (p.rollouts + 1) * direct.SAMPLES_PER_WAYPOINT * p.waypoints
                 * laws * (len(scenario.observers) + len(scenario.goals)))
        return work, plans + 1


def search_steps(scenario: Scenario, *, world: WorldData | None = None) -> int:
    """The generations the search takes at most: its levels from every starting path, within
    the `iterations` budget."""
    return min(scenario.planner.iterations, len(direct.starting_paths(scenario, world=world))
               * sum(g for _, g, _ in direct.LEVELS))
