"""DUBIOUS strategies (decoy, ambiguous, auto) and the paper's baselines on STOMP (SPEC 6)."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from dubious_sim.observers import scores, visibility
from dubious_sim.planning import cost, stomp
from dubious_sim.world import distances
from dubious_sim.world.scenario import Observer, Scenario

ALPHA = {"decoy": 1.0, "ambiguous": -1.0}
"""alpha_neg of paper eq. 12 per strategy (SPEC 4)."""

BASELINES = ("straight", "max-legible", "max-decoy")


@dataclass(frozen=True)
class Candidate:
    """One (strategy, decoy goal) tried by `auto`, with its objective."""

    strategy: str
    """"decoy" or "ambiguous"."""
    decoy_goal: str | None
    """The decoy goal used."""
    objective: float
    """J of the resulting path (SPEC 3)."""


@dataclass(frozen=True)
class Plan:
    """A planned path and how it was made."""

    label: str
    """"dubious" or a baseline name."""
    waypoints: np.ndarray
    """Waypoints, shape (N, 2), [m]; q_0 = S, q_{N-1} = G_R."""
    strategy: str
    """Strategy used: "decoy", "ambiguous", or "straight" for the straight line."""
    decoy_goal: str | None
    """Decoy goal used."""
    result: stomp.StompResult | None
    """STOMP's result and trace; None for the straight line."""
    elapsed_s: float
    """Wall time of planning, [s] (all candidates for auto)."""
    candidates: tuple[Candidate, ...] = ()
    """For strategy "auto": every candidate tried, in order; the kept one has the highest J."""


def optimise(scenario: Scenario, *, strategy: str, decoy_goal: str | None,
             snapshots: Sequence[int] = (),
             callback: Callable[[stomp.IterLog], None] | None = None) -> stomp.StompResult:
    """One DUBIOUS optimisation for a fixed strategy and decoy (SPEC 4, 5).

    Starts from the straight line S -> G_R; the randomness comes only from
    `numpy.random.default_rng(scenario.planner.seed)`.
    """
    target = dataclasses.replace(scenario, decoy_goal=decoy_goal)
    model = cost.cost_model(target, alpha=ALPHA[strategy], normalize=scenario.planner.normalize)
    view = visibility.view_model(target)
    times = visibility.waypoint_times(scenario, scenario.planner.waypoints)
    initial = straight_line(scenario.start, scenario.goal_position,
                                   scenario.planner.waypoints)

    def dubious(paths: np.ndarray) -> np.ndarray:
        return cost.dubious_cost(model, visibility.model_masks(view, paths, times=times),
                                 distances.goal_sq_distances(target, paths))

    return stomp.optimise(initial, dubious,
                          scenario.planner, np.random.default_rng(scenario.planner.seed),
                          bounds=scenario.bounds, snapshots=snapshots, callback=callback)


def straight_line(start: ArrayLike, goal: ArrayLike, n_waypoints: int) -> np.ndarray:
    """Evenly spaced straight line from start to goal, shape (N, 2), [m]."""
    s = np.linspace(0.0, 1.0, n_waypoints)[:, None]
    return (1.0 - s) * np.asarray(start, dtype=float) + s * np.asarray(goal, dtype=float)


def candidates(scenario: Scenario) -> list[tuple[str, str | None]]:
    """The (strategy, decoy) pairs a plan tries: one, or all of them for "auto" (SPEC 6)."""
    if scenario.strategy != "auto":
        return [(scenario.strategy, scenario.decoy_goal)]
    if all(o.positive for o in scenario.observers):
        return [("decoy", scenario.decoy_goal)]  # neither alpha nor G_D enters the cost
    decoys = [g for g in scenario.goal_names if g != scenario.true_goal]
    if scenario.decoy_goal in decoys:  # the file's decoy first: it wins ties
        decoys.remove(scenario.decoy_goal)
        decoys.insert(0, scenario.decoy_goal)
    return [(s, d) for s in ("decoy", "ambiguous") for d in decoys]


def plan(scenario: Scenario, *, snapshots: Sequence[int] = (),
         callback: Callable[[stomp.IterLog], None] | None = None) -> Plan:
    """Plan with the scenario's strategy; "auto" keeps the candidate with the highest J.
    `[planner] method = "direct"` plans with the direct planner instead (docs/method.md
    section 8)."""
    if scenario.planner.method == "direct":
        from dubious_sim.planning import direct  # direct builds on this module's plans
        return direct.plan(scenario)
    start = time.perf_counter()
    best: tuple[float, str, str | None, stomp.StompResult] | None = None
    tried = []
    for strategy, decoy in candidates(scenario):
        result = optimise(scenario, strategy=strategy, decoy_goal=decoy, snapshots=snapshots,
                          callback=callback)
        j = float(scores.evaluate(scenario, result.path).objective)
        tried.append(Candidate(strategy, decoy, j))
        if best is None or j > best[0]:
            best = (j, strategy, decoy, result)
    assert best is not None
    _, strategy, decoy, result = best
    return Plan(label="dubious", waypoints=result.path, strategy=strategy, decoy_goal=decoy,
                result=result, elapsed_s=time.perf_counter() - start,
                candidates=tuple(tried) if scenario.strategy == "auto" else ())


def as_planned(scenario: Scenario, found: Plan) -> Scenario:
    """The scenario with the decoy goal the plan used ("auto" may pick another), so that
    illeg_decoy and the "(decoy)" labels refer to the goal the robot actually used."""
    if found.strategy not in ALPHA:  # the straight line: nothing was chosen
        return scenario
    return dataclasses.replace(scenario, decoy_goal=found.decoy_goal)


def full_observer(scenario: Scenario, name: str, motive: float) -> Observer:
    """An observer whose region is all of E."""
    xmin, ymin, xmax, ymax = scenario.bounds
    return Observer(name=name, motive=motive,
                    region=((xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)))


def baseline_scenario(scenario: Scenario, label: str) -> Scenario | None:
    """The single-observer scenario a baseline is planned in (SPEC 6); None if undefined."""
    if label == "max-legible":
        observer = full_observer(scenario, "all", 1.0)
    elif label == "max-decoy":
        if scenario.decoy_goal is None:
            return None  # no decoy to be legible to
        observer = full_observer(scenario, "all", -1.0)
    else:
        raise ValueError(f"no planned baseline {label!r}")
    return dataclasses.replace(scenario, observers=(observer,), strategy="decoy")


def baseline(scenario: Scenario, label: str) -> Plan | None:
    """A baseline path, scored later on the scenario's own observers; None if undefined.

    "straight" is the straight line; "max-legible" and "max-decoy" are DUBIOUS with one +1 or
    one -1 full-observability observer (decoy strategy), with the scenario's settings and seed.
    """
    start = time.perf_counter()
    if label == "straight":
        path = straight_line(scenario.start, scenario.goal_position,
                                    scenario.planner.waypoints)
        return Plan(label=label, waypoints=path, strategy="straight", decoy_goal=None,
                    result=None, elapsed_s=time.perf_counter() - start)
    target = baseline_scenario(scenario, label)
    if target is None:
        return None
    found = plan(target)
    return dataclasses.replace(found, label=label, elapsed_s=time.perf_counter() - start)


def planned_baselines(scenario: Scenario) -> dict[str, Plan]:
    """Every baseline defined for the scenario, {label: Plan}."""
    found = {label: baseline(scenario, label) for label in BASELINES}
    return {label: p for label, p in found.items() if p is not None}
