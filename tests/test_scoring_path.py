"""The one compiled scoring path against the numpy implementation it replaced
(tests/scoring_oracle.py): bit for bit on the paper's setups, 1e-12 on anything else; and the
same kernel on planned waypoints, executed samples and rollout batches."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scoring_oracle as oracle
from hypothesis import given, settings
from hypothesis import strategies as st

from dubious_sim.experiments import reproduction
from dubious_sim.observers import belief, scores, visibility
from dubious_sim.planning import planner
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Scenario

SCALARS = ("legibility", "illeg_decoy", "illeg_ambiguous", "first_correct_step",
           "visible_steps")


def noisy_paths(s: Scenario, seed: int, k: int = 30, n: int = 40) -> np.ndarray:
    """The straight line and k random bulging paths, clipped into E, shape (k + 1, n, 2)."""
    rng = np.random.default_rng(seed)
    line = planner.straight_line(s.start, s.goal_position, n)
    bump = np.sin(np.linspace(0, np.pi, n))[:, None]
    paths = np.clip(line + rng.normal(0, 1.5, (k, n, 2)) * bump, s.bounds[:2], s.bounds[2:])
    return np.concatenate([line[None], paths])


def oracle_evaluation(s: Scenario, paths: np.ndarray) -> tuple[np.ndarray, dict, np.ndarray]:
    seen = visibility.masks(s, paths)
    b = oracle.beliefs(paths, seen, s.goal_positions, s.log_prior)
    found = oracle.score(b, seen, s.true_index, s.decoy_index)
    return b, found, oracle.objective(s.motives, found["legibility"])


@pytest.mark.parametrize("scenario_id", reproduction.SCENARIOS)
def test_bit_for_bit_equal_to_the_numpy_oracle_on_the_paper_scenarios(scenario_id):
    s = scenario_file.load(scenario_id)
    paths = noisy_paths(s, 7)
    b, found, j = oracle_evaluation(s, paths)
    for batch in (paths, paths[0]):  # a batch, and one path alone
        e = scores.evaluate(s, batch)
        index = slice(None) if batch.ndim == 3 else 0
        np.testing.assert_array_equal(e.beliefs, b[:, index])
        for field in SCALARS:
            if found[field] is not None:
                np.testing.assert_array_equal(getattr(e.scores, field), found[field][:, index],
                                              err_msg=field)
        np.testing.assert_array_equal(e.objective, j[index])


@settings(max_examples=80, deadline=None)
@given(st.integers(2, 6), st.integers(3, 300), st.integers(0, 2**32 - 1), st.booleans())
def test_within_1e_12_of_the_oracle_for_any_goals_prior_and_length(n_goals, n, seed, prior):
    rng = np.random.default_rng(seed)
    goals = rng.uniform(-10, 10, (n_goals, 2))
    log_prior = np.log(rng.uniform(0.1, 1, n_goals) if prior else np.full(n_goals, 1 / n_goals))
    log_prior -= np.logaddexp.reduce(log_prior)
    points = rng.uniform(-10, 10, (4, n, 2))
    seen = rng.random((3, 4, n)) < rng.uniform(0.05, 1)
    ours = belief.beliefs(points, seen, goals, log_prior)
    theirs = oracle.beliefs(points, seen, goals, log_prior)
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-12)
    true, decoy = int(rng.integers(n_goals)), None
    if rng.random() < 0.7:
        decoy = int((true + 1 + rng.integers(n_goals - 1)) % n_goals)
    found = scores.score(ours, seen, true, decoy)
    expected = oracle.score(theirs, seen, true, decoy)
    for field in SCALARS:
        if expected[field] is None:
            assert getattr(found, field) is None
        else:
            np.testing.assert_allclose(getattr(found, field), expected[field], rtol=0,
                                       atol=1e-12, err_msg=field)


def test_remaining_steps_per_path_serve_rollouts_and_executed_samples():
    """r given per path and step (a batch of timed samples) equals one path at a time."""
    s = scenario_file.load("fig4-decoy")
    paths = noisy_paths(s, 3, k=4)
    seen = visibility.masks(s, paths)
    sq = belief.euclidean_sq_distances(paths, s.goal_positions)
    remaining = np.random.default_rng(0).uniform(1, 40, paths.shape[:2])
    batch = belief.goal_beliefs(seen, sq, s.log_prior, remaining=remaining)
    for k in range(len(paths)):
        one = belief.goal_beliefs(seen[:, k], sq[k], s.log_prior, remaining=remaining[k])
        np.testing.assert_array_equal(batch[:, k], one)


def test_executed_evaluation_of_a_uniformly_timed_path_is_the_plans():
    """Sampled at its own uniform waypoint times, a trajectory scores as its waypoints."""
    s = scenario_file.load("fig4-decoy")
    path = noisy_paths(s, 5, k=1)[1]
    times = np.linspace(0.0, 13.0, 40)
    dense_t = np.linspace(0.0, 13.0, 40 * 25 - 24)  # every waypoint time is a sample time
    dense = np.column_stack([np.interp(dense_t, times, path[:, 0]),
                             np.interp(dense_t, times, path[:, 1])])
    executed = scores.executed_evaluation(s, dense_t, dense, n_waypoints=40)
    planned = scores.evaluate(s, path)
    np.testing.assert_allclose(executed.objective, planned.objective, atol=1e-12)
    np.testing.assert_allclose(executed.objectives.J_decoy, planned.objectives.J_decoy,
                               atol=1e-12)


def test_live_evaluation_at_the_waypoint_times_is_the_plans():
    s = scenario_file.load("fig6a")
    path = noisy_paths(s, 9, k=1)[1]
    times = np.linspace(0.0, 12.0, 40)
    live = scores.live_evaluation(s, path, times, duration=12.0, n_waypoints=40)
    planned = scores.evaluate(s, path)
    np.testing.assert_allclose(live.beliefs, planned.beliefs, rtol=1e-12)
    legacy = belief.live_beliefs(path, times, visibility.masks(s, path), s.goal_positions,
                                 s.log_prior, duration=12.0, n_waypoints=40)
    np.testing.assert_array_equal(legacy, live.beliefs)


def test_a_prior_enters_through_the_scenario():
    s = scenario_file.load("fig1-legible")
    goals = tuple(dataclasses.replace(g, prior=p) for g, p in zip(s.goals, (3.0, 1.0, 1.0),
                                                                  strict=True))
    skewed = dataclasses.replace(s, goals=goals)
    line = planner.straight_line(s.start, s.goal_position, 40)
    e = scores.evaluate(skewed, line)
    np.testing.assert_allclose(e.beliefs[0, 0], [0.6, 0.2, 0.2], rtol=1e-12)
    assert float(e.scores.legibility[0]) < float(scores.evaluate(s, line).scores.legibility[0])


def test_mismatched_shapes_are_refused_before_the_kernel():
    """The kernels do not check bounds: a wrong shape must stop at the door."""
    with pytest.raises(ValueError, match="log_prior"):
        belief.goal_beliefs(np.ones((1, 40), bool), np.zeros((40, 3)), np.zeros(2))
    with pytest.raises(ValueError, match="sq_distances"):
        belief.goal_beliefs(np.ones((1, 40), bool), np.zeros((39, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="remaining"):
        belief.goal_beliefs(np.ones((1, 40), bool), np.zeros((40, 3)), np.zeros(3),
                            remaining=np.ones(39))
    with pytest.raises(ValueError, match="true_index"):
        scores.score(np.zeros((40, 3)), np.ones(40, bool), 3, None)
    with pytest.raises(ValueError, match="decoy_index"):
        scores.score(np.zeros((40, 3)), np.ones(40, bool), 0, 5)
