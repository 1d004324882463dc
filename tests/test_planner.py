"""Strategies and baselines on STOMP + the DUBIOUS cost (SPEC 5, 6)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dubious_sim.observers import scores
from dubious_sim.observers.visibility import sees_everything
from dubious_sim.planning import planner
from dubious_sim.world import scenario, scenario_file


def short(scenario_id: str, iterations: int = 150, **changes) -> scenario.Scenario:
    s = scenario_file.load(scenario_id)
    return dataclasses.replace(s, planner=dataclasses.replace(s.planner, iterations=iterations),
                               **changes)


def test_plan_keeps_endpoints_stays_in_the_map_and_is_deterministic():
    s = short("fig4-decoy")
    a, b = planner.plan(s), planner.plan(s)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    np.testing.assert_array_equal(a.waypoints[0], s.start)
    np.testing.assert_array_equal(a.waypoints[-1], s.goal_position)
    xmin, ymin, xmax, ymax = s.bounds
    assert np.all((a.waypoints >= [xmin, ymin]) & (a.waypoints <= [xmax, ymax]))
    other = planner.plan(dataclasses.replace(
        s, planner=dataclasses.replace(s.planner, seed=1)))
    assert not np.array_equal(other.waypoints, a.waypoints)


def test_plan_improves_the_objective_over_the_straight_line():
    s = short("fig3a", iterations=400)
    found = planner.plan(s)
    line = planner.baseline(s, "straight")
    assert line is not None
    assert scores.evaluate(s, found.waypoints).objective > \
        scores.evaluate(s, line.waypoints).objective
    assert found.result is not None
    assert found.result.costs[-1] < found.result.costs[0]


def test_auto_tries_every_strategy_and_decoy_and_keeps_the_best():
    s = short("fig4-decoy", iterations=100, strategy="auto")
    found = planner.plan(s)
    assert [(c.strategy, c.decoy_goal) for c in found.candidates] == [
        ("decoy", "G1"), ("decoy", "G2"), ("ambiguous", "G1"), ("ambiguous", "G2")]
    best = max(found.candidates, key=lambda c: c.objective)
    assert (found.strategy, found.decoy_goal) == (best.strategy, best.decoy_goal)
    j = float(scores.evaluate(s, found.waypoints).objective)
    assert j == pytest.approx(best.objective)
    # Each candidate equals the plan made with that strategy directly.
    direct = planner.plan(dataclasses.replace(s, strategy=found.strategy,
                                              decoy_goal=found.decoy_goal))
    np.testing.assert_array_equal(direct.waypoints, found.waypoints)


def test_auto_with_only_positive_observers_plans_once():
    found = planner.plan(short("fig3a", iterations=50, strategy="auto"))
    assert len(found.candidates) == 1


def test_baselines_are_planned_with_one_full_observer():
    s = short("fig3a", iterations=200)
    legible = planner.baseline(s, "max-legible")
    decoy = planner.baseline(s, "max-decoy")
    assert legible is not None and decoy is not None
    full = planner.baseline_scenario(s, "max-legible")
    assert full is not None and sees_everything(full.observers[0], full.bounds)
    # Same as planning the +1 full-observer scenario directly.
    np.testing.assert_array_equal(planner.plan(full).waypoints, legible.waypoints)
    # The max-decoy path leans towards the decoy G1 (up), the max-legible one away (down).
    assert decoy.waypoints[:, 1].mean() > legible.waypoints[:, 1].mean() + 0.3
    assert planner.baseline(dataclasses.replace(
        s, decoy_goal=None), "max-decoy") is None


def test_snapshots_and_callback():
    s = short("fig1-legible", iterations=60)
    seen = []
    found = planner.plan(s, snapshots=(0, 30, 60), callback=lambda log: seen.append(log.iteration))
    assert found.result is not None
    assert sorted(found.result.snapshots) == [0, 30, 60]
    np.testing.assert_array_equal(found.result.snapshots[60], found.waypoints)
    assert seen == list(range(1, 61))
