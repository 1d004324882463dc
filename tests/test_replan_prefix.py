"""A replan's fixed prefix computed once (docs/method.md section 10): the incremental cost, the
schedule cost and the noise drawn in the calling thread give the numbers of the full
recomputation, bit for bit, so a replan plans what it planned before."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dubious_sim.execution import schedule
from dubious_sim.planning import cost, planner, stomp
from dubious_sim.world import scenario_file


def scheduled(scenario_id: str):
    return schedule.scheduled(scenario_file.load(scenario_id))


def rollouts_sharing(path: np.ndarray, fixed: int, k: int, seed: int,
                     scale: float = 0.4) -> np.ndarray:
    """k noisy copies of `path` (N, 2) with waypoints 0..fixed and the last one kept."""
    rng = np.random.default_rng(seed)
    paths = np.repeat(path[None], k, axis=0)
    paths[:, fixed + 1:-1] += rng.normal(0.0, scale, paths[:, fixed + 1:-1].shape)
    return paths


def warm_path(s, seed: int = 3) -> np.ndarray:
    """The paced initial path, shaken a little inside the bounds (a prefix the robot drove)."""
    path = planner.initial_path(s)
    rng = np.random.default_rng(seed)
    path[1:-1] += rng.normal(0.0, 0.3, path[1:-1].shape)
    xmin, ymin, xmax, ymax = s.bounds
    return np.clip(path, [xmin, ymin], [xmax, ymax])


# Moving sensors (sweep, walker), a team, static sensors behind obstacles, a path-length term.
CASES = [("sweeping-guard", "ambiguous"), ("ally-alongside", "decoy"),
         ("team-disjoint", "decoy"), ("fig4-decoy", "decoy"), ("hide-behind-wall", "decoy")]


@pytest.mark.parametrize(("scenario_id", "strategy"), CASES)
@pytest.mark.parametrize("fixed", [1, 3, 17, 37])
def test_the_cost_after_a_fixed_prefix_is_the_full_cost_bit_for_bit(scenario_id, strategy, fixed):
    s = scenario_file.load(scenario_id)
    if s.moving_observers:
        s = schedule.scheduled(s)
    if scenario_id == "fig4-decoy":
        s = dataclasses.replace(s, planner=dataclasses.replace(s.planner,
                                                               path_length_weight=0.3))
    n = s.planner.waypoints
    fixed = min(fixed, n - 3)
    path = warm_path(s)
    paths = rollouts_sharing(path, fixed, 51, seed=fixed)
    whole = planner.dubious_cost_function(s, strategy=strategy, decoy_goal=s.decoy_goal)
    after = planner.dubious_cost_function(s, strategy=strategy, decoy_goal=s.decoy_goal,
                                          prefix=path[:fixed + 1])
    expected = whole(paths)
    assert np.any(expected != 0.0)
    np.testing.assert_array_equal(after(paths), expected)


def test_prefix_beliefs_change_the_cost_when_they_are_wrong():
    """The kernel uses the given beliefs: a wrong prefix changes F (the test above can fail)."""
    s = scheduled("ally-alongside")
    model = cost.cost_model(s, alpha=1.0, normalize="count")
    n, p = s.planner.waypoints, 10
    visible = np.ones((1, 4, n), dtype=bool)
    sq = np.random.default_rng(0).uniform(1.0, 30.0, (4, n, len(s.goals)))
    known = cost.known_prefix(model, visible[:, 0, :p], sq[0, :p], n)
    same = np.repeat(sq[:1], 4, axis=0)
    np.testing.assert_array_equal(cost.dubious_cost(model, visible, same[:, p:], prefix=known),
                                  cost.dubious_cost(model, visible, same))
    wrong = cost.KnownPrefix(known.beliefs * 0.5, known.first)
    assert not np.array_equal(cost.dubious_cost(model, visible, same[:, p:], prefix=wrong),
                              cost.dubious_cost(model, visible, same))


def test_a_prefix_of_the_wrong_shape_is_refused():
    s = scheduled("ally-alongside")
    n = s.planner.waypoints
    with pytest.raises(ValueError, match="prefix"):
        planner.dubious_cost_function(s, strategy="decoy", decoy_goal=s.decoy_goal,
                                      prefix=np.zeros((n - 1, 2)))
    model = cost.cost_model(s, alpha=1.0, normalize="count")
    known = cost.known_prefix(model, np.ones((1, 5), bool), np.ones((5, 3)), n)
    with pytest.raises(ValueError, match="sq_distances"):
        cost.dubious_cost(model, np.ones((1, 2, n), bool), np.ones((2, n, 3)), prefix=known)


@pytest.mark.parametrize("fixed", [0, 2, 3, 12, 37])
def test_the_schedule_cost_after_a_fixed_prefix_is_the_full_one_bit_for_bit(fixed):
    s = scheduled("sweeping-guard")
    path = warm_path(s)
    # Large noise: the hinges charge speed, acceleration and the junction's jerk.
    paths = rollouts_sharing(path, fixed, 40, seed=fixed, scale=1.5)

    def zero(p: np.ndarray) -> np.ndarray:
        return np.zeros(p.shape[:2])

    whole = planner._on_schedule(zero, s, fixed)
    after = planner._on_schedule(zero, s, fixed, prefix=path)
    expected = whole(paths)
    assert np.count_nonzero(expected[:, fixed + 1:]) > 0
    np.testing.assert_array_equal(after(paths), expected)


def test_a_replan_plans_what_the_full_recomputation_plans(monkeypatch):
    """`planner.replan` with the prefix computed once, against the same replan with every
    iteration recomputing it (and the noise drawn in a helper thread): the same path."""
    s = scheduled("sweeping-guard")
    known = planner.known_scenario(s, 12 * s.waypoint_step)
    warm = warm_path(s)

    def replanned() -> np.ndarray:
        return planner.replan(known, warm, fixed=12, strategy="ambiguous",
                              decoy_goal=s.decoy_goal, iterations=100,
                              rng=np.random.Generator(np.random.SFC64([0, 12]))).waypoints

    fast = replanned()
    full_cost = planner.dubious_cost_function
    full_schedule = planner._on_schedule
    monkeypatch.setattr(planner, "dubious_cost_function",
                        lambda *a, prefix=None, **k: full_cost(*a, **k))
    monkeypatch.setattr(planner, "_on_schedule",
                        lambda c, sc, f=0, prefix=None: full_schedule(c, sc, f))
    monkeypatch.setattr(stomp, "NOISE_THREAD_MIN_ITERATIONS", 1)
    slow = replanned()
    assert not np.array_equal(fast, warm)
    np.testing.assert_array_equal(fast, slow)


def test_noise_in_the_calling_thread_is_the_helper_threads_bit_for_bit(monkeypatch):
    s = scenario_file.load("fig4-decoy")
    settings = dataclasses.replace(s.planner, iterations=60)
    f = planner.dubious_cost_function(s, strategy="decoy", decoy_goal=s.decoy_goal)

    def run() -> np.ndarray:
        return stomp.optimise(planner.initial_path(s), f, settings,
                              np.random.default_rng(5), bounds=s.bounds).path

    monkeypatch.setattr(stomp, "NOISE_THREAD_MIN_ITERATIONS", 10**9)
    inline = run()
    monkeypatch.setattr(stomp, "NOISE_THREAD_MIN_ITERATIONS", 1)
    np.testing.assert_array_equal(run(), inline)
