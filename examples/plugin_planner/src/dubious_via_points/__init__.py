"""A dubious-sim planner plug-in: the best path S -> p -> G_R through one via point p, by the
strategy's own objective (see this package's README)."""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable, Mapping

import numpy as np

from dubious_sim.observers import scores
from dubious_sim.planning import planner
from dubious_sim.planning.planner import Plan
from dubious_sim.planning.problem import Problem
from dubious_sim.planning.protocol import PlanLog
from dubious_sim.world import distances, free_space, precomputed, shortest_paths
from dubious_sim.world.scenario import PlannerSettings, Scenario

GRID = 12
"""Via points per side of the first look, a GRID x GRID grid over E."""
SHRINK = 0.8
"""The sampling spread is multiplied by this after every round."""


class ViaPointPlanner:
    """The `Planner` protocol (docs/architecture.md) by a search over one via point."""

    name = "via-points"
    needs_existing = False
    searching = "via-point search"

    def existing_jobs(self, problem: Problem) -> list:
        """The baselines, as DUBIOUS is compared with."""
        s = problem.scenario
        return [(label, functools.partial(planner.baseline, s, label))
                for label in planner.baseline_labels(s)]

    def plan(self, problem: Problem, settings: PlannerSettings, rng: np.random.Generator, *,
             existing: Callable[[], Mapping[str, Plan]],
             progress: Callable[[PlanLog], None] | None = None,
             snapshots: tuple[int, ...] = ()) -> Plan:
        began = time.perf_counter()
        s = problem.known(0.0)
        start = np.asarray(s.start, dtype=float)
        path = _search(s, settings, rng, start, s.planner.waypoints, progress)
        return Plan(label=self.name, waypoints=path, strategy=s.strategy,
                    decoy_goal=s.decoy_goal, result=None,
                    elapsed_s=time.perf_counter() - began)

    def shown_with(self, problem: Problem, existing: Mapping[str, Plan]) -> dict[str, Plan]:
        return dict(existing)

    def replan(self, problem: Problem, previous: Plan, warm: np.ndarray, *, fixed: int,
               iterations: int, rng: np.random.Generator, at: float) -> np.ndarray:
        s = problem.known(at)
        warm = np.asarray(warm, dtype=float)
        n = len(warm)
        settings = dataclasses.replace(s.planner, iterations=iterations)
        return _search(s, settings, rng, warm[fixed], n - fixed, None, prefix=warm[:fixed],
                       keep=warm)

    def work(self, scenario: Scenario, *, shown: bool) -> tuple[float, int]:
        p = scenario.planner
        per_plan = (GRID * GRID + p.iterations * p.rollouts) * p.waypoints * (
            len(scenario.observers) + len(scenario.goals))
        return float(per_plan), 1


def _search(s: Scenario, settings: PlannerSettings, rng: np.random.Generator,
            origin: np.ndarray, n: int, progress: Callable[[PlanLog], None] | None, *,
            prefix: np.ndarray | None = None, keep: np.ndarray | None = None) -> np.ndarray:
    """The best path (N, 2) through one via point from `origin` (after `prefix`, the fixed
    waypoints before it) to G_R: the straight line and a grid first, then random rounds."""
    goal = s.goal_position
    bounds = np.asarray(s.bounds, dtype=float)
    low, high = bounds[:2], bounds[2:]
    axes = [np.linspace(low[k], high[k], GRID + 2)[1:-1] for k in range(2)]
    grid = np.stack(np.meshgrid(*axes), axis=-1).reshape(-1, 2)
    candidates = np.vstack([(origin + goal) / 2, grid])
    best_path, best_value, best_via = keep, -np.inf, candidates[0]
    if keep is not None:  # a replan: never worse than the warm start
        best_value = float(_values(s, keep[None])[0])
    spread = (high - low) / GRID
    rounds = settings.iterations
    for done in range(rounds + 1):
        paths = np.array([_through(origin, p, goal, n, prefix) for p in candidates])
        values = _values(s, paths)
        k = int(np.argmax(values))
        if values[k] > best_value:
            best_path, best_value, best_via = paths[k], float(values[k]), candidates[k]
        if done == rounds:
            break
        if progress is not None:
            progress(PlanLog(done + 1, rounds, best_path))
        candidates = np.clip(best_via + spread * rng.standard_normal((settings.rollouts, 2)),
                             low, high)
        spread = spread * SHRINK
    if best_path is None:  # nothing feasible: the straight line (always within the budget)
        best_path = _through(origin, (origin + goal) / 2, goal, n, prefix)
    return best_path


def _through(origin: np.ndarray, via: np.ndarray, goal: np.ndarray, n: int,
             prefix: np.ndarray | None) -> np.ndarray:
    """The polyline origin -> via -> goal as n waypoints evenly spaced by arc length, after the
    fixed `prefix`."""
    rest = shortest_paths.resample(np.array([origin, via, goal]), n)
    return rest if prefix is None else np.vstack([prefix, rest])


def _values(s: Scenario, paths: np.ndarray) -> np.ndarray:
    """The strategy's objective of paths (K, N, 2); -inf where a path leaves the length
    budget or, around obstacles, comes too close to one."""
    e = scores.evaluate(s, paths)
    value = np.asarray(e.objectives.of_strategy(s.strategy), dtype=float)
    ratio = e.length / distances.reference_length(s)
    value = np.where(ratio <= s.planner.max_length_ratio, value, -np.inf)
    if s.obstacles:
        space = precomputed.of(s).space
        clear = np.array([free_space.collision_free(space, p, margin=free_space.EXECUTION_MARGIN)
                          for p in paths])
        value = np.where(clear, value, -np.inf)
    return value
