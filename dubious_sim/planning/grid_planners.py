"""Masters and Sardina's strategies pi_d1..pi_d4 as `Planner`s (docs/method.md section 17), so
that `[planner] method = "pi_d1"` plans a grid scenario (formats.md section 11) with them.

A grid scenario is what `convert MAP.map --problem FILE.GR:K` writes; on any other scenario
these planners refuse, in one line. A plan is the strategy's cells as their centres (its length
is the grid cost), compared with the baselines as DUBIOUS is; in the closed loop the rest of the
path is kept (the strategies are offline plans of a static problem).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping

import numpy as np

from dubious_sim.errors import ScenarioError
from dubious_sim.observers import dpp_measures
from dubious_sim.planning import deceptive_grid
from dubious_sim.planning.planner import Plan
from dubious_sim.planning.problem import Problem
from dubious_sim.planning.protocol import ExistingJob, ProgressHook, baseline_jobs
from dubious_sim.world.scenario import PlannerSettings, Scenario

NAMES = tuple(deceptive_grid.STRATEGIES)
"""The planners' names: pi_d1, pi_d2, pi_d3, pi_d4."""


class GridStrategyPlanner:
    """One of pi_d1..pi_d4 on the scenario's grid (the subclasses below name which)."""

    name = ""
    needs_existing = False
    searching = "grid search"

    def existing_jobs(self, problem: Problem) -> list[ExistingJob]:
        """The baselines, which the reports compare the plan with."""
        return baseline_jobs(problem)

    def plan(self, problem: Problem, settings: PlannerSettings, rng: np.random.Generator, *,
             existing: Callable[[], Mapping[str, Plan]],
             progress: ProgressHook | None = None, snapshots: tuple[int, ...] = ()) -> Plan:
        """The strategy's path on the scenario's grid (deterministic: `rng` is not used).

        Raises:
            ScenarioError: the scenario is not a grid problem.
        """
        start = time.perf_counter()
        s = problem.scenario
        truth = dpp_measures.grid_of(s)
        if truth is None:
            raise ScenarioError(f"{problem.label}: planner.method = {self.name!r}: expected a "
                                "grid scenario (docs/formats.md section 11: as `dubious-sim "
                                "convert MAP.map --problem FILE.GR:K` writes it)")
        path = deceptive_grid.STRATEGIES[self.name](truth)
        waypoints = deceptive_grid.waypoints(path.cells, truth.passable.shape[0])
        return Plan(label=self.name, waypoints=waypoints, strategy="decoy",
                    decoy_goal=s.decoy_goal, result=None,
                    elapsed_s=time.perf_counter() - start, details=path)

    def shown_with(self, problem: Problem, existing: Mapping[str, Plan]) -> dict[str, Plan]:
        """Every baseline."""
        return dict(existing)

    def replan(self, problem: Problem, previous: Plan, warm: np.ndarray, *, fixed: int,
               iterations: int, rng: np.random.Generator, at: float) -> np.ndarray:
        """The rest of the plan as it is: the problem is static."""
        return np.array(warm, dtype=float)

    def work(self, scenario: Scenario, *, shown: bool) -> tuple[float, int]:
        """A few grid searches, one per goal and leg: cells x (goals + 3)."""
        xmin, ymin, xmax, ymax = scenario.bounds
        cells = max(xmax - xmin, 1.0) * max(ymax - ymin, 1.0)
        return float(cells * (len(scenario.goals) + 3)), 1


class PiD1(GridStrategyPlanner):
    """pi_d1: optimally to g_m, then to G_R."""

    name = "pi_d1"


class PiD2(GridStrategyPlanner):
    """pi_d2: optimally to the target t, then to G_R."""

    name = "pi_d2"


class PiD3(GridStrategyPlanner):
    """pi_d3: to t by A* with an inflated heuristic, then to G_R."""

    name = "pi_d3"


class PiD4(GridStrategyPlanner):
    """pi_d4: to t through deceptive cells only, then to G_R."""

    name = "pi_d4"


PLANNERS: dict[str, type[GridStrategyPlanner]] = {
    cls.name: cls for cls in (PiD1, PiD2, PiD3, PiD4)}
"""The grid strategies as planners, by name."""
assert tuple(PLANNERS) == NAMES
