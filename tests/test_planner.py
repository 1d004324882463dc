"""Strategies and baselines on STOMP + the DUBIOUS cost (docs/method.md sections 6, 7)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dubious_sim.errors import InputError
from dubious_sim.observers import scores
from dubious_sim.observers.visibility import sees_everything
from dubious_sim.planning import planner
from dubious_sim.world import free_space, precomputed, scenario, scenario_file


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


# --- around obstacles (docs/method.md section 9) ----------------------------------------------

def wall_scenario(iterations: int = 150, **changes) -> scenario.Scenario:
    """fig4-decoy with a wall across the straight line and a triangle near G3."""
    s = short("fig4-decoy", iterations=iterations)
    obstacles = (scenario.Obstacle("wall", ((-1.0, -3.0), (-0.5, -3.0), (-0.5, 2.0),
                                            (-1.0, 2.0))),
                 scenario.Obstacle("tri", ((1.5, -3.5), (3.0, -1.0), (2.0, -0.5))))
    return dataclasses.replace(s, obstacles=obstacles, **changes)


def test_plan_around_obstacles_is_collision_free_deterministic_and_starts_shortest():
    s = wall_scenario()
    seen = []
    a = planner.plan(s, snapshots=(0,), callback=lambda log: seen.append(log.iteration))
    b = planner.plan(s)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    space = precomputed.of(s).space
    assert free_space.collision_free(space, a.waypoints, margin=free_space.EXECUTION_MARGIN)
    np.testing.assert_array_equal(a.waypoints[[0, -1]], [s.start, s.goal_position])
    assert a.result is not None
    np.testing.assert_array_equal(a.result.snapshots[0], precomputed.initial_path(s))
    assert seen == list(range(1, 151))  # the user's callback still sees every iteration
    assert (a.status, a.iteration) == (planner.FINAL, 150)


def test_a_colliding_final_path_gives_way_to_the_best_collision_free_iterate(monkeypatch):
    # Without its collision cost STOMP drifts through the wall towards the +1 region's side.
    s = wall_scenario(iterations=300)
    monkeypatch.setattr(planner.collision, "collision_cost",
                        lambda space, paths: np.zeros(paths.shape[:2]))
    found = planner.plan(s, snapshots=range(301))
    space = precomputed.of(s).space
    assert found.result is not None
    assert not free_space.collision_free(space, found.result.path,
                                         margin=free_space.EXECUTION_MARGIN)
    assert found.status == planner.BEST_ITERATE
    assert found.iteration is not None and found.iteration < 300
    np.testing.assert_array_equal(found.waypoints, found.result.snapshots[found.iteration])
    assert free_space.collision_free(space, found.waypoints, margin=free_space.EXECUTION_MARGIN)
    # It is the cheapest collision-free iterate by the cost STOMP minimised (costs[i] is the
    # cost of the path after i updates).
    free = [i for i in range(300) if free_space.collision_free(
        space, found.result.snapshots[i], margin=free_space.EXECUTION_MARGIN)]
    assert found.iteration == min(free, key=lambda i: found.result.costs[i])


def test_world_baselines_are_shortest_max_legible_and_max_decoy():
    s = wall_scenario(iterations=60)
    found = planner.planned_baselines(s)
    assert list(found) == ["shortest", "max-legible", "max-decoy"]
    np.testing.assert_array_equal(found["shortest"].waypoints, precomputed.initial_path(s))
    space = precomputed.of(s).space
    for p in found.values():
        assert free_space.collision_free(space, p.waypoints, margin=free_space.EXECUTION_MARGIN)
    with pytest.raises(InputError, match='efficient baseline is "shortest"'):
        planner.baseline(s, "straight")
    # Without obstacles the paper's baselines, and "shortest" is the straight line itself.
    paper = short("fig4-decoy", iterations=60)
    assert planner.baseline_labels(paper) == planner.BASELINES
    line, shortest = planner.baseline(paper, "straight"), planner.baseline(paper, "shortest")
    assert line is not None and shortest is not None
    np.testing.assert_array_equal(line.waypoints, shortest.waypoints)


def test_goal_inference_around_obstacles_uses_path_length():
    s = wall_scenario()
    path = precomputed.initial_path(s)
    flat = dataclasses.replace(s, obstacles=())
    around, straight = scores.evaluate(s, path), scores.evaluate(flat, path)
    # Same visibility (region observers), different beliefs: the wall lengthens the way to G1.
    np.testing.assert_array_equal(around.visible, straight.visible)
    assert not np.allclose(around.beliefs, straight.beliefs)
