"""Beliefs (docs/method.md section 3): reference numbers, properties, log-space robustness."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dubious_sim.observers import belief
from dubious_sim.planning import planner
from dubious_sim.world import scenario_file

GOALS = np.array([[4.0, 4.0], [4.0, 0.0], [4.0, -4.0]])
UNIFORM = np.log(np.full(3, 1 / 3))


def straight(n: int = 40) -> np.ndarray:
    return planner.straight_line(np.array([-6.0, 0.0]), GOALS[2], n)


def test_reference_beliefs_of_spec_12():
    b = belief.beliefs(straight(), np.ones(40, dtype=bool), GOALS, UNIFORM)
    expected = {1: (0.3291, 0.3345, 0.3363), 10: (0.2806, 0.3470, 0.3724),
                20: (0.1893, 0.3618, 0.4490)}
    for step, values in expected.items():
        np.testing.assert_allclose(b[step], values, atol=5e-5)


def test_belief_is_zero_before_first_sight_then_holds_out_of_view():
    visible = np.zeros(40, dtype=bool)
    visible[10:15] = True
    b = belief.beliefs(straight(), visible, GOALS, UNIFORM)
    assert np.all(b[:10] == 0.0)
    np.testing.assert_allclose(b[10:].sum(axis=1), 1.0)
    # First sighting: f = m, so the belief is the prior.
    np.testing.assert_allclose(b[10], 1 / 3)
    for t in range(15, 40):
        np.testing.assert_array_equal(b[t], b[14])


def test_visible_portion_is_concatenated_across_gaps():
    """f stays the first visible step even after the path leaves and re-enters the region."""
    path = straight()
    visible = np.zeros(40, dtype=bool)
    visible[[3, 4, 20, 21]] = True
    b = belief.beliefs(path, visible, GOALS, UNIFORM)
    r = belief.remaining_steps(40)
    c3 = ((path[3] - GOALS) ** 2).sum(axis=1) / (2 * r[3])
    c21 = ((path[21] - GOALS) ** 2).sum(axis=1) / (2 * r[21])
    expected = np.exp(c3 - c21) / np.exp(c3 - c21).sum()
    np.testing.assert_allclose(b[21], expected, rtol=1e-12)
    np.testing.assert_array_equal(b[19], b[4])


def test_prior_shifts_the_belief():
    prior = np.log(np.array([0.6, 0.2, 0.2]))
    b = belief.beliefs(straight(), np.ones(40, dtype=bool), GOALS, prior)
    np.testing.assert_allclose(b[0], [0.6, 0.2, 0.2])
    # Later: P(G) exp(C*_G(f) - C*_G(m)), normalised (docs/method.md section 3).
    uniform = belief.beliefs(straight(), np.ones(40, dtype=bool), GOALS, UNIFORM)
    expected = np.array([0.6, 0.2, 0.2]) * uniform[20]
    np.testing.assert_allclose(b[20], expected / expected.sum(), rtol=1e-12)


def test_batch_equals_one_path_at_a_time():
    rng = np.random.default_rng(1)
    paths = straight() + rng.normal(0, 0.5, (7, 40, 2))
    visible = rng.random((3, 7, 40)) < 0.6
    batch = belief.beliefs(paths, visible, GOALS, UNIFORM)
    assert batch.shape == (3, 7, 40, 3)
    for o in range(3):
        for k in range(7):
            np.testing.assert_array_equal(batch[o, k],
                                          belief.beliefs(paths[k], visible[o, k], GOALS, UNIFORM))


finite = st.floats(-1e9, 1e9, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(finite, finite), min_size=3, max_size=30),
       st.lists(st.tuples(finite, finite), min_size=2, max_size=5, unique=True),
       st.integers(0, 2**32 - 1))
def test_beliefs_are_finite_distributions_for_any_finite_input(points, goals, seed):
    path = np.array(points)
    g = np.array(goals)
    visible = np.random.default_rng(seed).random(len(path)) < 0.5
    b = belief.beliefs(path, visible, g, np.log(np.full(len(g), 1 / len(g))))
    assert np.all(np.isfinite(b))
    sums = b.sum(axis=-1)
    seen = np.maximum.accumulate(visible)
    np.testing.assert_allclose(sums[seen], 1.0, rtol=1e-12)
    assert np.all(sums[~seen] == 0.0)
    assert np.all((b >= 0) & (b <= 1))


def test_live_beliefs_equal_waypoint_beliefs_at_waypoint_times():
    path = straight()
    duration = 12.0
    times = np.linspace(0, duration, 40)
    visible = np.ones(40, dtype=bool)
    live = belief.live_beliefs(path, times, visible, GOALS, UNIFORM, duration=duration,
                               n_waypoints=40)
    np.testing.assert_allclose(live, belief.beliefs(path, visible, GOALS, UNIFORM), rtol=1e-12)


@pytest.mark.parametrize("scenario_id", ["fig1-legible", "fig5-decoy"])
def test_far_away_coordinates_give_the_same_beliefs(scenario_id):
    """Translating everything by 1e6 m changes nothing beyond rounding (log space)."""
    s = scenario_file.load(scenario_id)
    path = planner.straight_line(s.start, s.goal_position, 40)
    visible = np.ones(40, dtype=bool)
    near = belief.beliefs(path, visible, s.goal_positions, s.log_prior)
    far = belief.beliefs(path + 1e6, visible, s.goal_positions + 1e6, s.log_prior)
    np.testing.assert_allclose(far, near, atol=1e-6)
