"""STOMP on toy costs: matrices, endpoints, bounds, determinism, descent, trace, validation;
the compiled loop against the numpy loop it replaced; the fixed prefix of a warm replan."""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pytest
import stomp_oracle
from hypothesis import given, settings
from hypothesis import strategies as st

from dubious_sim.planning.stomp import (
    IterLog,
    Status,
    optimise,
    smoothing_matrices,
)
from dubious_sim.world.scenario import WEIGHTINGS, PlannerSettings

N = 40
BOUNDS = (-1.0, -1.0, 5.0, 3.0)
S = np.linspace(0.0, 1.0, N)
STRAIGHT = np.column_stack([4.0 * S, np.zeros(N)])
BUMP = 2.0 * np.sin(np.pi * S)
FAST = PlannerSettings(iterations=50, rollouts=30)


def bump_cost(paths: np.ndarray) -> np.ndarray:
    """Squared vertical distance of each waypoint to the bump y = 2 sin(pi s), (K, N)."""
    return (paths[..., 1] - BUMP) ** 2


class Recorder:
    """A cost that remembers every batch it was given and what it returned."""

    def __init__(self, cost):
        self.cost, self.inputs, self.outputs = cost, [], []

    def __call__(self, paths: np.ndarray) -> np.ndarray:
        self.inputs.append(paths)
        self.outputs.append(self.cost(paths))
        return self.outputs[-1]


def reference_update(theta, eps, S, weighting, temperature, M, bounds):
    """docs/method.md section 6 written out waypoint by waypoint: theta (n, 2), eps (K, n, 2), S
    (K, n)."""
    delta = np.zeros_like(theta)
    for j in range(theta.shape[0]):
        s = S[:, j]
        if weighting == "softmax":
            p = np.exp(-s / temperature - np.max(-s / temperature))
        elif s.max() == s.min():
            p = np.ones_like(s)
        else:
            p = np.exp(-(s - s.min()) / (temperature * (s.max() - s.min())))
        p /= p.sum()
        delta[j] = (p[:, None] * eps[:, j]).sum(axis=0)
    return np.clip(theta + M @ delta, bounds[:2], bounds[2:])


# --- the matrices -------------------------------------------------------------------------


def test_second_difference_matrix_has_the_1_2_1_pattern():
    expected = np.array(
        [
            [1, 0, 0, 0],
            [-2, 1, 0, 0],
            [1, -2, 1, 0],
            [0, 1, -2, 1],
            [0, 0, 1, -2],
            [0, 0, 0, 1],
        ],
        dtype=float,
    )
    np.testing.assert_array_equal(smoothing_matrices(6).A, expected)


@pytest.mark.parametrize("n_waypoints", [3, 4, 10, 40, 200])
def test_matrices_are_consistent(n_waypoints):
    m = smoothing_matrices(n_waypoints)
    n = n_waypoints - 2
    np.testing.assert_array_equal(m.R, m.R.T)
    assert np.linalg.eigvalsh(m.R).min() > 0.0
    np.testing.assert_allclose(m.R_inv @ m.R, np.eye(n), atol=1e-6)
    np.testing.assert_allclose(m.noise_factor @ m.noise_factor.T, m.R_inv, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(m.noise_factor, np.tril(m.noise_factor))
    np.testing.assert_allclose(m.M.max(axis=0), np.full(n, 1.0 / n), rtol=1e-15)
    np.testing.assert_allclose(m.M * m.R_inv.max(axis=0) * n, m.R_inv, rtol=1e-12)


def test_matrices_are_cached_and_read_only():
    m = smoothing_matrices(12)
    assert smoothing_matrices(12) is m
    for array in (m.A, m.R, m.R_inv, m.noise_factor, m.M):
        with pytest.raises(ValueError, match="read-only"):
            array[0, 0] = 1.0


def test_noise_has_covariance_r_inverse_over_divisor():
    n_waypoints, K, divisor = 8, 5000, 4.0
    initial = np.column_stack([np.linspace(0.0, 1.0, n_waypoints), np.zeros(n_waypoints)])
    cost = Recorder(lambda p: np.zeros(p.shape[:2]))
    config = PlannerSettings(iterations=4, rollouts=K, noise_divisor=divisor)
    optimise(initial, cost, config, np.random.default_rng(3), bounds=(-1e3, -1e3, 1e3, 1e3))
    # Each batch's last row is the path the noise was added to; no clipping this far inside.
    eps = np.concatenate([batch[:K, 1:-1] - batch[K, 1:-1] for batch in cost.inputs])
    K = len(eps)
    expected = smoothing_matrices(n_waypoints).R_inv / divisor
    for d in range(2):
        sample = eps[:, :, d].T @ eps[:, :, d] / K
        assert np.linalg.norm(sample - expected) < 0.05 * np.linalg.norm(expected)
    cross = eps[:, :, 0].T @ eps[:, :, 1] / K
    assert np.linalg.norm(cross) < 0.05 * np.linalg.norm(expected)


# --- one iteration against the formula ----------------------------------------------------


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("bounds", [BOUNDS, (-0.1, -0.05, 4.0, 0.05)], ids=["wide", "tight"])
def test_update_follows_spec_formula(weighting, bounds):
    noise = np.random.default_rng(99)
    cost = Recorder(lambda p: noise.random(p.shape[:2]))
    seen = []
    config = PlannerSettings(iterations=3, rollouts=16, weighting=weighting, temperature=0.3)
    optimise(STRAIGHT, cost, config, np.random.default_rng(0), bounds=bounds, callback=seen.append)
    clipped = np.concatenate(cost.inputs)[:, :, 1]
    assert (np.abs(clipped) == 0.05).any() == (bounds[1] == -0.05)  # tight bounds do clip
    M = smoothing_matrices(N).M
    before = STRAIGHT
    for paths, F, log in zip(cost.inputs, cost.outputs, seen, strict=True):
        theta = before[1:-1]
        np.testing.assert_array_equal(paths[-1], before)
        eps = paths[:-1, 1:-1] - theta
        expected = reference_update(theta, eps, F[:-1, 1:-1], weighting, 0.3, M, bounds)
        np.testing.assert_allclose(log.path[1:-1], expected, rtol=0, atol=1e-12)
        before = log.path


def test_minmax_with_equal_costs_moves_by_m_times_mean_noise():
    cost = Recorder(lambda p: np.full(p.shape[:2], 7.0))
    seen = []
    config = PlannerSettings(iterations=1, rollouts=25, weighting="minmax")
    result = optimise(
        STRAIGHT, cost, config, np.random.default_rng(5), bounds=BOUNDS, callback=seen.append
    )
    eps = cost.inputs[0][:-1, 1:-1] - STRAIGHT[1:-1]
    expected = STRAIGHT[1:-1] + smoothing_matrices(N).M @ eps.mean(axis=0)
    assert np.isfinite(result.path).all()
    assert np.abs(result.path[1:-1] - STRAIGHT[1:-1]).max() > 1e-4  # it did move
    np.testing.assert_allclose(result.path[1:-1], expected, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(seen[0].path, result.path)


def noise_threads():
    return [t for t in threading.enumerate() if t.name.startswith("stomp-noise")]


def test_the_noise_thread_is_gone_when_optimise_returns_or_raises():
    """The generator is the caller's again as soon as optimise is done with it."""
    rng = np.random.default_rng(0)
    optimise(STRAIGHT, bump_cost, FAST, rng, bounds=BOUNDS)
    assert noise_threads() == []
    config = PlannerSettings(iterations=1000, rollouts=30, tolerance=2e-3)  # stops early
    assert optimise(STRAIGHT, bump_cost, config, rng, bounds=BOUNDS).status is Status.CONVERGED
    assert noise_threads() == []

    def failing(paths):
        raise RuntimeError("the cost failed")

    with pytest.raises(RuntimeError, match="the cost failed"):
        optimise(STRAIGHT, failing, FAST, rng, bounds=BOUNDS)
    assert noise_threads() == []


# --- the compiled loop is the numpy loop it replaced ---------------------------------------


def wavy_cost(paths: np.ndarray) -> np.ndarray:
    """A cost with features everywhere, so that the weights differ between waypoints, (K, N)."""
    return np.sin(3.0 * paths[..., 0]) * np.cos(2.0 * paths[..., 1]) + 0.1 * paths[..., 1] ** 2


def assert_same_as_oracle(initial, config, seed, bounds):
    result = optimise(initial, wavy_cost, config, np.random.default_rng(seed), bounds=bounds)
    path, costs, steps = stomp_oracle.optimise(
        initial, wavy_cost, config, np.random.default_rng(seed), bounds=bounds)
    np.testing.assert_array_equal(result.path, path)
    np.testing.assert_array_equal(result.costs, costs)
    np.testing.assert_array_equal(result.steps, steps)
    return result


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_paper_settings_give_the_numpy_loops_bits(weighting):
    """N 40, K 100: 80 iterations cross the compiled loop's blocks of standard normals."""
    config = PlannerSettings(iterations=80, weighting=weighting, noise_divisor=100.0)
    result = assert_same_as_oracle(STRAIGHT, config, 11, BOUNDS)
    assert np.abs(result.path - STRAIGHT).max() > 0.1  # it moved: the bits were exercised


@settings(max_examples=40, deadline=None)
@given(
    n_waypoints=st.integers(3, 60),
    rollouts=st.integers(1, 120),
    weighting=st.sampled_from(WEIGHTINGS),
    temperature=st.sampled_from([1e-300, 1e-3, 0.1, 3.0]),
    tight=st.booleans(),
    tolerance=st.sampled_from([0.0, 1e-3]),
    seed=st.integers(0, 2**32 - 1),
)
def test_any_setting_gives_the_numpy_loops_bits(n_waypoints, rollouts, weighting, temperature,
                                                tight, tolerance, seed):
    initial = np.column_stack([np.linspace(0.0, 4.0, n_waypoints), np.zeros(n_waypoints)])
    bounds = (-0.1, -0.05, 4.0, 0.05) if tight else BOUNDS  # tight: the clips are active
    config = PlannerSettings(iterations=12, rollouts=rollouts, weighting=weighting,
                             temperature=temperature, noise_divisor=100.0, tolerance=tolerance)
    assert_same_as_oracle(initial, config, seed, bounds)


def test_one_block_of_normals_is_the_stream_of_many_draws():
    """What drawing the normals in blocks of iterations relies on."""
    block, single = np.random.default_rng(5), np.random.default_rng(5)
    drawn = block.standard_normal((7, 100, 2, 38))
    np.testing.assert_array_equal(drawn, [single.standard_normal((100, 2, 38)) for _ in range(7)])
    np.testing.assert_array_equal(block.standard_normal(3), single.standard_normal(3))


# --- invariants ---------------------------------------------------------------------------


def test_endpoints_never_move():
    cost = Recorder(bump_cost)
    seen: list[IterLog] = []
    result = optimise(
        STRAIGHT,
        cost,
        FAST,
        np.random.default_rng(0),
        bounds=BOUNDS,
        snapshots=(10,),
        callback=seen.append,
    )
    paths = [result.path, result.snapshots[10]] + [log.path for log in seen]
    paths += [p for batch in cost.inputs for p in batch]
    for path in paths:
        np.testing.assert_array_equal(path[[0, -1]], STRAIGHT[[0, -1]])
    assert np.abs(result.path - STRAIGHT).max() > 0.5  # the interior did move


def test_waypoints_stay_inside_bounds_when_the_cost_pushes_out():
    bounds = (-0.1, -0.1, 4.0, 0.1)
    cost = Recorder(lambda p: -(p[..., 0] + p[..., 1]))  # rewards the top-right corner
    seen: list[IterLog] = []
    result = optimise(
        STRAIGHT, cost, FAST, np.random.default_rng(1), bounds=bounds, callback=seen.append
    )
    low, high = np.array(bounds[:2]), np.array(bounds[2:])
    for path in [result.path] + [log.path for log in seen] + list(np.concatenate(cost.inputs)):
        assert (path >= low).all() and (path <= high).all()
    # Both clips were active, not merely unneeded: rollouts pressed against y = 0.1, and
    # updates against x = 4.
    assert (np.concatenate(cost.inputs)[:, 1:-1, 1] == 0.1).any()
    assert (result.path[1:-1, 0] == 4.0).sum() > 5


@settings(max_examples=30, deadline=None)
@given(
    n_waypoints=st.integers(3, 12),
    rollouts=st.integers(1, 8),
    seed=st.integers(0, 2**32 - 1),
    weighting=st.sampled_from(WEIGHTINGS),
    push=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
)
def test_endpoints_and_bounds_hold_for_any_setting(n_waypoints, rollouts, seed, weighting, push):
    initial = np.column_stack([np.linspace(0.0, 1.0, n_waypoints), np.zeros(n_waypoints)])
    bounds = (0.0, -0.05, 1.0, 0.05)
    config = PlannerSettings(iterations=5, rollouts=rollouts, weighting=weighting,
                             noise_divisor=1e3)
    result = optimise(
        initial, lambda p: p @ np.array(push), config, np.random.default_rng(seed), bounds=bounds
    )
    np.testing.assert_array_equal(result.path[[0, -1]], initial[[0, -1]])
    assert (result.path >= [0.0, -0.05]).all() and (result.path <= [1.0, 0.05]).all()
    assert result.iterations == 5 and result.status is Status.COMPLETED


def test_same_seed_same_path_bit_for_bit_and_other_seeds_differ():
    def run(seed):
        return optimise(STRAIGHT, bump_cost, FAST, np.random.default_rng(seed), bounds=BOUNDS)

    first, again, other = run(7), run(7), run(8)
    np.testing.assert_array_equal(first.path, again.path)
    np.testing.assert_array_equal(first.costs, again.costs)
    np.testing.assert_array_equal(first.steps, again.steps)
    assert not np.array_equal(first.path, other.path)


# --- descent ------------------------------------------------------------------------------


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_cost_decreases_towards_the_bump(weighting):
    config = dataclasses.replace(FAST, weighting=weighting)
    result = optimise(STRAIGHT, bump_cost, config, np.random.default_rng(2), bounds=BOUNDS)
    initial_cost = bump_cost(STRAIGHT).sum()
    final_cost = bump_cost(result.path).sum()
    assert result.costs[0] == initial_cost
    assert final_cost < 0.05 * initial_cost
    assert result.costs[-1] < result.costs[len(result.costs) // 2] < result.costs[0]


# --- trace, snapshots, callback, stopping -------------------------------------------------


def test_cost_called_once_per_iteration_on_rollouts_plus_current_path():
    cost = Recorder(bump_cost)
    seen: list[IterLog] = []
    config = PlannerSettings(iterations=6, rollouts=9)
    result = optimise(
        STRAIGHT, cost, config, np.random.default_rng(0), bounds=BOUNDS, callback=seen.append
    )
    assert len(cost.inputs) == 6
    assert all(batch.shape == (10, N, 2) and batch.flags.c_contiguous for batch in cost.inputs)
    currents = [STRAIGHT] + [log.path for log in seen[:-1]]
    for i, (batch, F, current) in enumerate(zip(cost.inputs, cost.outputs, currents, strict=True)):
        np.testing.assert_array_equal(batch[-1], current)  # kept intact: a fresh array per call
        assert result.costs[i] == F[-1].sum() == seen[i].cost
    assert [log.iteration for log in seen] == [1, 2, 3, 4, 5, 6]
    np.testing.assert_array_equal(result.steps, [log.step for log in seen])
    for log, current in zip(seen, currents, strict=True):
        moved = np.linalg.norm(log.path - current, axis=1).max()
        assert log.step == pytest.approx(moved, rel=1e-12)
    np.testing.assert_array_equal(seen[-1].path, result.path)
    assert result.status is Status.COMPLETED and result.iterations == 6


def test_snapshots_match_initial_and_callback_paths():
    seen: list[IterLog] = []
    result = optimise(
        STRAIGHT,
        bump_cost,
        FAST,
        np.random.default_rng(4),
        bounds=BOUNDS,
        snapshots=(0, 3, 17, 50),
        callback=seen.append,
    )
    assert sorted(result.snapshots) == [0, 3, 17, 50]
    np.testing.assert_array_equal(result.snapshots[0], STRAIGHT)
    for i in (3, 17, 50):
        np.testing.assert_array_equal(result.snapshots[i], seen[i - 1].path)
    np.testing.assert_array_equal(result.snapshots[50], result.path)
    assert not np.array_equal(result.snapshots[3], result.snapshots[17])


def test_callback_paths_are_copies():
    seen: list[IterLog] = []
    optimise(
        STRAIGHT, bump_cost, FAST, np.random.default_rng(0), bounds=BOUNDS, callback=seen.append
    )
    assert not np.array_equal(seen[0].path, seen[-1].path)


def test_tolerance_stops_early_with_converged():
    config = PlannerSettings(iterations=1000, rollouts=30, tolerance=2e-3)
    result = optimise(
        STRAIGHT, bump_cost, config, np.random.default_rng(0), bounds=BOUNDS, snapshots=(0, 1000)
    )
    assert result.status is Status.CONVERGED
    assert 1 <= result.iterations < 1000
    assert result.costs.shape == result.steps.shape == (result.iterations,)
    assert result.steps[-1] < 2e-3 <= result.steps[:-1].min()
    assert sorted(result.snapshots) == [0]  # 1000 was never reached


def test_zero_tolerance_runs_every_iteration():
    result = optimise(STRAIGHT, bump_cost, FAST, np.random.default_rng(0), bounds=BOUNDS)
    assert result.status is Status.COMPLETED and result.iterations == FAST.iterations
    assert result.costs.shape == result.steps.shape == (FAST.iterations,)


# --- a fixed prefix and a warm start (closed-loop replanning) ------------------------------

ARC = np.column_stack([4.0 * S, 1.5 * np.sin(np.pi * S)])
"""A warm start: a curved path, as a previous plan would be."""


def test_fixed_prefix_and_last_waypoint_are_kept_bit_for_bit():
    m = 12
    cost = Recorder(bump_cost)
    seen: list[IterLog] = []
    result = optimise(ARC, cost, FAST, np.random.default_rng(0), bounds=BOUNDS, fixed=m,
                      snapshots=(0, 10), callback=seen.append)
    paths = [result.path, *result.snapshots.values()] + [log.path for log in seen]
    paths += [p for batch in cost.inputs for p in batch]  # the cost sees whole paths
    for path in paths:
        np.testing.assert_array_equal(path[: m + 1], ARC[: m + 1])
        np.testing.assert_array_equal(path[-1], ARC[-1])
    assert all(batch.shape == (FAST.rollouts + 1, N, 2) for batch in cost.inputs)
    np.testing.assert_array_equal(cost.inputs[0][-1], ARC)  # it starts where it was told
    assert np.abs(result.path[m + 1 : -1] - ARC[m + 1 : -1]).min() > 0.0  # every free one moved
    assert result.iterations == FAST.iterations


@pytest.mark.parametrize("m", [0, 1, 5, 9])
def test_free_block_matrices_are_the_block_of_r_over_the_free_waypoints(m):
    """STOMP's R for the free block given its fixed neighbours is R's block over the free
    waypoints, and its inverse is the covariance of the whole interior's noise given zero noise
    at the fixed waypoints (the Schur complement)."""
    whole, free = smoothing_matrices(12), smoothing_matrices(12 - m)
    np.testing.assert_array_equal(free.R, whole.R[m:, m:])
    S_ff, S_fp, S_pp = whole.R_inv[m:, m:], whole.R_inv[m:, :m], whole.R_inv[:m, :m]
    conditional = S_ff - S_fp @ np.linalg.solve(S_pp, S_fp.T) if m else S_ff
    np.testing.assert_allclose(free.R_inv, conditional, rtol=1e-9, atol=1e-9)


def test_free_block_noise_has_covariance_of_its_own_r_inverse():
    n_waypoints, m, K, divisor = 10, 4, 5000, 4.0
    initial = np.column_stack([np.linspace(0.0, 1.0, n_waypoints), np.zeros(n_waypoints)])
    cost = Recorder(lambda p: np.zeros(p.shape[:2]))
    config = PlannerSettings(iterations=4, rollouts=K, noise_divisor=divisor)
    optimise(initial, cost, config, np.random.default_rng(3), bounds=(-1e3, -1e3, 1e3, 1e3),
             fixed=m)
    eps = np.concatenate([batch[:K] - batch[K] for batch in cost.inputs])
    assert not eps[:, : m + 1].any() and not eps[:, -1].any()
    eps = eps[:, m + 1 : -1]
    expected = smoothing_matrices(n_waypoints - m).R_inv / divisor
    for d in range(2):
        sample = eps[:, :, d].T @ eps[:, :, d] / len(eps)
        assert np.linalg.norm(sample - expected) < 0.05 * np.linalg.norm(expected)


def test_fixed_prefix_is_deterministic_and_zero_is_the_default():
    def run(seed, **kwargs):
        return optimise(ARC, bump_cost, FAST, np.random.default_rng(seed), bounds=BOUNDS,
                        **kwargs)

    first, again, other = run(7, fixed=20), run(7, fixed=20), run(8, fixed=20)
    np.testing.assert_array_equal(first.path, again.path)
    np.testing.assert_array_equal(first.costs, again.costs)
    assert not np.array_equal(first.path, other.path)
    np.testing.assert_array_equal(run(7, fixed=0).path, run(7).path)


@pytest.mark.parametrize("m", [1, 19, N - 3])
def test_free_block_descends_towards_the_bump(m):
    """With the first m + 1 waypoints held. A short free block explores little (its noise
    variance grows like its length to the fourth), hence the larger noise here."""
    config = dataclasses.replace(FAST, noise_divisor=100.0)
    result = optimise(STRAIGHT, bump_cost, config, np.random.default_rng(2), bounds=BOUNDS,
                      fixed=m)
    free = slice(m + 1, N - 1)
    before = bump_cost(STRAIGHT)[free].sum()
    assert bump_cost(result.path)[free].sum() < 0.25 * before
    assert result.costs[-1] < result.costs[len(result.costs) // 2] < result.costs[0]
    assert result.costs[0] == bump_cost(STRAIGHT).sum()


# --- validation ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("iterations", 0, "planner.iterations = 0: must be >= 1"),
        ("iterations", True, "planner.iterations = True: expected an integer"),
        ("rollouts", 2.5, "planner.rollouts = 2.5: expected an integer"),
        ("temperature", 0.0, "planner.temperature = 0.0: must be > 0"),
        ("temperature", float("nan"), "planner.temperature = nan: expected a finite number"),
        ("noise_divisor", -1.0, "planner.noise_divisor = -1.0: must be > 0"),
        ("tolerance", -0.1, "planner.tolerance = -0.1: must be >= 0"),
        ("weighting", "max", "planner.weighting = 'max': expected one of softmax, minmax"),
        ("method", "cem", "planner.method = 'cem': expected one of dubious, direct, pi_d1, "
         "pi_d2, pi_d3, pi_d4"),
        ("max_length_ratio", 1.0, "planner.max_length_ratio = 1.0: must be > 1"),
    ],
)
def test_bad_config_is_rejected(field, value, message):
    with pytest.raises(ValueError) as error:
        PlannerSettings(**{field: value})
    assert str(error.value) == message


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"initial": STRAIGHT[:2]}, "initial.shape = (2, 2): must be (N, 2) with N >= 3"),
        ({"initial": STRAIGHT[:, :1]}, "initial.shape = (40, 1): must be (N, 2) with N >= 3"),
        (
            {"initial": np.array([[0.0, 0.0], [9.0, 0.0], [1.0, 0.0]])},
            "initial[1] = [9.0, 0.0]: must lie inside bounds [-1.0, -1.0, 5.0, 3.0]",
        ),
        (
            {"initial": np.array([[0.0, 0.0], [0.5, 0.0], [1.0, np.nan]])},
            "initial[2] = [1.0, nan]: must lie inside bounds [-1.0, -1.0, 5.0, 3.0]",
        ),
        (
            {"bounds": (1.0, 0.0, 0.0, 1.0)},
            "bounds = (1.0, 0.0, 0.0, 1.0): must be finite (xmin, ymin, xmax, ymax), min < max",
        ),
        ({"snapshots": (0, 51)}, "snapshots[1] = 51: must be an integer in [0, 50]"),
        ({"snapshots": (-1,)}, "snapshots[0] = -1: must be an integer in [0, 50]"),
        ({"fixed": -1}, "fixed = -1: must be an integer in [0, 37]"),
        ({"fixed": N - 2}, "fixed = 38: must be an integer in [0, 37]"),
        ({"fixed": True}, "fixed = True: must be an integer in [0, 37]"),
        ({"fixed": 2.0}, "fixed = 2.0: must be an integer in [0, 37]"),
        (
            {"initial": STRAIGHT[:3], "fixed": 1},
            "fixed = 1: must be an integer in [0, 0]",
        ),
    ],
)
def test_bad_input_is_rejected_before_any_cost_call(kwargs, message):
    cost = Recorder(bump_cost)
    arguments = {"initial": STRAIGHT, "bounds": BOUNDS, **kwargs}
    initial = arguments.pop("initial")
    with pytest.raises(ValueError) as error:
        optimise(initial, cost, FAST, np.random.default_rng(0), **arguments)
    assert str(error.value) == message
    assert cost.inputs == []


def test_bad_cost_output_is_rejected():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError) as error:
        optimise(STRAIGHT, lambda p: np.zeros(p.shape[0]), FAST, rng, bounds=BOUNDS)
    assert str(error.value) == "cost returned shape (31,): must be (31, 40)"
    with pytest.raises(ValueError) as error:
        optimise(STRAIGHT, lambda p: np.full(p.shape[:2], np.inf), FAST, rng, bounds=BOUNDS)
    assert str(error.value) == "cost returned a non-finite value at iteration 1"


def test_legacy_random_state_is_rejected():
    with pytest.raises(TypeError) as error:
        optimise(STRAIGHT, bump_cost, FAST, np.random.RandomState(0), bounds=BOUNDS)
    assert str(error.value) == "rng is a RandomState: must be a numpy.random.Generator"


@pytest.mark.parametrize("weighting", ["softmax", "minmax"])
def test_a_tiny_temperature_gives_a_finite_path(weighting):
    """lambda = 1e-310 is > 0, so a scenario may ask for it: no inf * 0 = NaN in the weights."""
    config = PlannerSettings(iterations=5, rollouts=8, temperature=5e-324 if weighting == "minmax"
                         else 1e-310, weighting=weighting)
    result = optimise(STRAIGHT, bump_cost, config, np.random.default_rng(0), bounds=BOUNDS)
    assert np.all(np.isfinite(result.path))
