"""Planning for several observer models at once (docs/method.md section 15): the strategy's
objective under each model of `[planner] observer_models`, and their worst case or mean.

Every observer takes each listed model in turn; the masks and goal distances of a batch are
made once and shared by the models. Without `observer_models` the objective is the one each
observer's own model gives (`scores.evaluate`), unchanged.
"""

from __future__ import annotations

import functools

import numpy as np

from dubious_sim.observers import scores, uncertain_views
from dubious_sim.observers.belief import remaining_steps
from dubious_sim.observers.models import registry
from dubious_sim.observers.models.model import ObserverModel
from dubious_sim.observers.objectives import OBJECTIVE_OF_STRATEGY
from dubious_sim.observers.visibility import masks, waypoint_times
from dubious_sim.world.distances import goal_sq_distances
from dubious_sim.world.precomputed import WorldData
from dubious_sim.world.scenario import Scenario


@functools.lru_cache(maxsize=16)
def planning_models(specs: tuple[str, ...]) -> tuple[ObserverModel, ...]:
    """The models of `[planner] observer_models` ("NAME" or "NAME:k=v,...").

    Raises:
        ModelError: a bad name or parameter (the scenario's boundary check reports it first).
    """
    return tuple(registry.parse(text) for text in specs)


def objectives_under_models(scenario: Scenario, paths: np.ndarray,
                            models: tuple[ObserverModel, ...], *, strategy: str | None = None,
                            world: WorldData | None = None
                            ) -> tuple[np.ndarray, scores.Evaluation]:
    """The strategy's objective of paths (..., N, 2) with every observer under each model.

    Args:
        scenario: the problem.
        paths: shape (..., N, 2), [m].
        models: the models, M of them.
        strategy: whose objective (docs/method.md section 4); default the scenario's.
        world: the scenario's record (default: the store's).

    Returns:
        The objectives, shape (M, ...), and the evaluation under the first model.
    """
    paths = np.asarray(paths, dtype=float)
    strategy = scenario.strategy if strategy is None else strategy
    times = waypoint_times(scenario, paths.shape[-2])
    visible = masks(scenario, paths, times=times, world=world)
    remaining = remaining_steps(paths.shape[-2])
    sq = goal_sq_distances(scenario, paths, world=world)
    found, first = [], None
    uncertain = uncertain_views.uncertain(scenario)
    for model in models:
        # With uncertain views each model's expectation (docs/method.md section 20).
        e = (scores.evaluate(scenario, paths, times=times, remaining=remaining,
                             observer_model=model, world=world) if uncertain else
             scores.evaluate_masks(scenario, paths, visible, remaining=remaining,
                                   observer_model=model, sq_distances=sq, world=world))
        found.append(e.objectives.of_strategy(strategy))
        first = e if first is None else first
    assert first is not None
    return np.stack(found), first


def aggregate(values: np.ndarray, robust: str) -> np.ndarray:
    """Per-model objectives (M, ...) combined: their minimum ("worst") or mean ("mean")."""
    if robust == "worst":
        return values.min(axis=0)
    if robust == "mean":
        return values.mean(axis=0)
    raise ValueError(f"robust = {robust!r}: expected worst or mean")


def objective_label(scenario: Scenario) -> str:
    """The name of what the direct planner maximises: "J_decoy", or with `[planner]
    observer_models` e.g. "worst J_decoy over dragan, cost_difference, heading"."""
    name = OBJECTIVE_OF_STRATEGY[scenario.strategy]
    specs = scenario.planner.observer_models
    return f"{scenario.planner.robust} {name} over {', '.join(specs)}" if specs else name


def planning_objective(scenario: Scenario, paths: np.ndarray, *,
                       world: WorldData | None = None) -> tuple[np.ndarray, scores.Evaluation]:
    """What the direct planner maximises for paths (..., N, 2): the strategy's objective, or
    with `[planner] observer_models` its `robust` combination over those models; and an
    evaluation of the paths (for the length ratio). `world`: the scenario's record (default:
    the store's)."""
    specs = scenario.planner.observer_models
    if not specs:
        e = scores.evaluate(scenario, paths, world=world)
        return e.objectives.of_strategy(scenario.strategy), e
    values, e = objectives_under_models(scenario, paths, planning_models(specs), world=world)
    return aggregate(values, scenario.planner.robust), e
