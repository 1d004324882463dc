"""The DUBIOUS cost F (docs/method.md section 5): the compiled kernel against a plain loop of the
formulas, on the masks of the visibility stage and the goal distances."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dubious_sim.observers import visibility
from dubious_sim.planning import cost, planner
from dubious_sim.world import distances, scenario_file
from dubious_sim.world.scenario import Observer, Obstacle, Scenario, Sensor


def cost_of(s: Scenario, paths: np.ndarray, *, alpha: float = 1.0,
            normalize: str = "count") -> np.ndarray:
    """F as the planner computes it: masks and distances from their stages, then the kernel."""
    return cost.dubious_cost(cost.cost_model(s, alpha=alpha, normalize=normalize),
                             visibility.masks(s, paths), distances.goal_sq_distances(s, paths))


def c_star(path: np.ndarray, i: int, goal: np.ndarray) -> float:
    """||q_i - G||^2 / (2 r_i), r_i = max(N - 1 - i, 1) (docs/method.md section 3)."""
    r = max(len(path) - 1 - i, 1)
    return float(np.sum((path[i] - goal) ** 2)) / (2 * r)


def reference_cost(s: Scenario, paths: np.ndarray, *, alpha: float, normalize: str) -> np.ndarray:
    """docs/method.md section 5 written out with loops and no cleverness: the obviously correct
    version."""
    goals = s.goal_positions
    prior = np.exp(s.log_prior)
    n_paths, n_steps, _ = paths.shape
    out = np.zeros((n_paths, n_steps))
    for k in range(n_paths):
        total = np.zeros(n_steps)
        norm = np.zeros(n_steps)
        for o in s.observers:
            target = s.true_index if o.positive else s.decoy_index
            a = o.motive if o.positive else alpha * abs(o.motive)
            if o.sensor is None:
                seen = [j for j in range(n_steps)
                        if visibility.in_polygon(paths[k, j], o.region_array)]
            else:  # the sensor's rule is tested against geometry in test_visibility.py
                row = list(s.observers).index(o)
                seen = [j for j in range(n_steps) if visibility.masks(s, paths)[row, k, j]]
            t_o = len(seen)
            num = den = 0.0
            for rank, j in enumerate(seen):
                f = seen[0]
                weights = [prior[g] * np.exp(c_star(paths[k], f, goals[g])
                                             - c_star(paths[k], j, goals[g]))
                           for g in range(len(goals))]
                b = weights[target] / sum(weights)
                w = t_o - rank
                num += w * b
                den += w
                total[j] += -a * num / den
                norm[j] += 1.0 if normalize == "count" else abs(o.motive)
        for j in range(n_steps):
            out[k, j] = total[j] / norm[j] if norm[j] > 0 else 0.0
    return out


def random_scenario(seed: int) -> Scenario:
    """A shipped scenario with random observers (boxes and general polygons) and goals."""
    rng = np.random.default_rng(seed)
    base = scenario_file.load("fig4-decoy")
    observers = []
    for i in range(rng.integers(1, 4)):
        cx, cy = rng.uniform(-5, 3), rng.uniform(-4, 4)
        if rng.random() < 0.5:
            w, h = rng.uniform(1, 6, 2)
            region = ((cx, cy), (cx + w, cy), (cx + w, cy + h), (cx, cy + h))
        else:  # a star-shaped polygon around (cx, cy): simple by construction
            angles = np.sort(rng.uniform(0, 2 * np.pi, rng.integers(3, 8)))
            radii = rng.uniform(1, 4, len(angles))
            region = tuple((cx + r * np.cos(t), cy + r * np.sin(t))
                           for r, t in zip(radii, angles, strict=True))
        observers.append(Observer(f"o{i}", float(rng.uniform(-1, 1)), region))
    return dataclasses.replace(base, observers=tuple(observers))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([1.0, -1.0]), st.sampled_from(["count", "motive"]))
def test_kernel_matches_the_loop_reference(seed, alpha, normalize):
    s = random_scenario(seed)
    rng = np.random.default_rng(seed)
    line = planner.straight_line(s.start, s.goal_position, 40)
    paths = np.clip(line + rng.normal(0, 1.5, (5, 40, 2)), [-8, -6], [8, 6])
    fast = cost_of(s, paths, alpha=alpha, normalize=normalize)
    slow = reference_cost(s, paths, alpha=alpha, normalize=normalize)
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-12)


def test_kernel_matches_the_loop_reference_with_sensors_and_obstacles():
    base = random_scenario(7)
    guard = Observer("guard", -0.7, sensor=Sensor((0.0, 4.0), -80.0, 120.0, 9.0))
    ally = Observer("ally", 0.6, sensor=Sensor((-2.0, -5.0), 60.0, 360.0, 6.0))
    s = dataclasses.replace(base, observers=(*base.observers, guard, ally), obstacles=(
        Obstacle("wall", ((-1.0, 0.5), (0.0, 0.5), (0.0, 3.0), (-1.0, 3.0))),))
    rng = np.random.default_rng(1)
    line = planner.straight_line(s.start, s.goal_position, 40)
    paths = np.clip(line + rng.normal(0, 1.5, (6, 40, 2)), [-8, -6], [8, 6])
    seen = visibility.masks(s, paths)
    assert seen[-2:].any() and not seen[-2:].all()  # the sensors see part of the paths
    # Straight-line goal distances, as the reference computes them: this test is about what the
    # sensors see (around obstacles the distances become geodesic, tested with them).
    sq = distances.goal_sq_distances(dataclasses.replace(s, obstacles=()), paths)
    for alpha in (1.0, -1.0):
        fast = cost.dubious_cost(cost.cost_model(s, alpha=alpha, normalize="count"), seen, sq)
        np.testing.assert_allclose(fast, reference_cost(s, paths, alpha=alpha, normalize="count"),
                                   rtol=0, atol=1e-12)


def test_the_cost_takes_what_each_observer_sees_from_the_masks():
    """No geometry of its own: a mask that hides an observer removes exactly its terms."""
    s = scenario_file.load("fig4-decoy")
    rng = np.random.default_rng(0)
    line = planner.straight_line(s.start, s.goal_position, 40)
    paths = line + rng.normal(0, 0.5, (4, 40, 2))
    model = cost.cost_model(s, alpha=1.0, normalize="count")
    sq = distances.goal_sq_distances(s, paths)
    seen = visibility.masks(s, paths)
    hidden = seen.copy()
    hidden[1] = False
    alone = dataclasses.replace(s, observers=s.observers[:1])
    np.testing.assert_array_equal(
        cost.dubious_cost(model, hidden, sq),
        cost.dubious_cost(cost.cost_model(alone, alpha=1.0, normalize="count"), seen[:1], sq))
    assert not np.array_equal(cost.dubious_cost(model, hidden, sq),
                              cost.dubious_cost(model, seen, sq))
    assert np.all(cost.dubious_cost(model, np.zeros_like(seen), sq) == 0.0)


def test_masks_and_distances_of_the_wrong_shape_are_refused():
    s = scenario_file.load("fig4-decoy")
    model = cost.cost_model(s, alpha=1.0, normalize="count")
    with pytest.raises(ValueError, match=r"visible: shape \(1, 3, 40\); expected \(2, K, N\)"):
        cost.dubious_cost(model, np.zeros((1, 3, 40), bool), np.zeros((3, 40, 3)))
    with pytest.raises(ValueError, match=r"sq_distances: shape \(3, 40, 2\); expected "
                                         r"\(3, 40, 3\)"):
        cost.dubious_cost(model, np.zeros((2, 3, 40), bool), np.zeros((3, 40, 2)))


def test_straight_line_cost_is_minus_running_legibility():
    """One +1 full observer: F at the last step is minus the legibility (docs/method.md sections 4,
    5)."""
    s = scenario_file.load("fig1-legible")
    line = planner.straight_line(s.start, s.goal_position, 40)[None]
    f = cost_of(s, line)
    assert f[0, -1] == pytest.approx(-0.422422, abs=1e-6)
    assert np.all(f <= 0)


def test_unseen_waypoints_cost_nothing_and_motive_normalisation():
    s = scenario_file.load("fig6b")  # +0.25 outer box, -1 inner box
    line = planner.straight_line(s.start, s.goal_position, 40)[None]
    vis = visibility.masks(s, line[0])
    for normalize in ("count", "motive"):
        f = cost_of(s, line, normalize=normalize)[0]
        assert np.all(f[~vis.any(axis=0)] == 0.0)
    count = cost_of(s, line, normalize="count")[0]
    motive = cost_of(s, line, normalize="motive")[0]
    only_outer = vis[0] & ~vis[1]
    both = vis[0] & vis[1]
    # Seen by the +0.25 observer alone: D = 1 (count) or 0.25 (motive).
    np.testing.assert_allclose(motive[only_outer], 4 * count[only_outer])
    np.testing.assert_allclose(motive[both], count[both] * 2 / 1.25)


def test_negative_observer_without_decoy_is_refused():
    s = dataclasses.replace(scenario_file.load("fig1-decoy"), decoy_goal=None)
    with pytest.raises(ValueError, match="no decoy"):
        cost.cost_model(s, alpha=1.0, normalize="count")


def test_a_repeated_vertex_is_a_zero_length_edge_not_a_crash():
    s = scenario_file.load("fig3a")
    ring = s.observers[0].region
    closed = dataclasses.replace(s.observers[0], region=(*ring, ring[0]))  # API, not TOML
    s2 = dataclasses.replace(s, observers=(closed,))
    line = planner.straight_line(s.start, s.goal_position, 40)[None]
    expected = cost_of(s, line)
    got = cost_of(s2, line)
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(visibility.masks(s2, line), visibility.masks(s, line))


def test_extreme_priors_stay_finite():
    s = scenario_file.load("fig4-decoy")
    goals = tuple(dataclasses.replace(g, prior=p) for g, p in zip(s.goals, (5e-324, 5e-324, 1e9),
                                                                  strict=True))
    s = dataclasses.replace(s, goals=goals)
    assert np.all(np.isfinite(s.log_prior))
    line = planner.straight_line(s.start, s.goal_position, 40)[None]
    assert np.all(np.isfinite(cost_of(s, line)))
