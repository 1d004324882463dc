"""The direct planner around obstacles (docs/method.md sections 8, 9): collision-free with the
execution margin through the `violation` hook, a search from every homotopy class, and plans
that execute without contact. The comparison with the existing paths on the shipped world
scenarios is `reproduce`'s (tests/test_reproduction_methods.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dubious_sim.execution import execute
from dubious_sim.observers import scores
from dubious_sim.planning import direct
from dubious_sim.world import free_space, homotopy, precomputed, scenario_file


@pytest.fixture(scope="module")
def searched() -> dict[str, direct.Search]:
    return {sid: direct.search(scenario_file.load(sid))
            for sid in ("hide-behind-wall", "guarded-doorway", "warehouse")}


def test_the_collision_violation_is_zero_exactly_for_collision_free_paths():
    s = scenario_file.load("warehouse")
    space = precomputed.of(s).space
    violation = direct.collision_violation(s)
    assert violation is not None
    assert direct.collision_violation(scenario_file.load("fig4-decoy")) is None
    rng = np.random.default_rng(4)
    base = homotopy.homotopy_starts(s)[0].waypoints
    paths = base + rng.normal(0.0, 0.15, (200, *base.shape)) * np.r_[0, [1] * 38, 0][:, None]
    paths = np.clip(paths, s.bounds[:2], s.bounds[2:])
    found = violation(paths)
    free = np.array([free_space.collision_free(space, p, margin=free_space.EXECUTION_MARGIN)
                     for p in paths])
    assert free.any() and (~free).any()  # both kinds among the samples
    np.testing.assert_array_equal(found == 0.0, free)
    assert np.all(found >= 0.0)


@pytest.mark.slow
def test_one_search_starts_from_each_homotopy_class(searched):
    s = scenario_file.load("hide-behind-wall")
    labels = [label for label, _ in direct.starting_paths(s)]
    assert labels == [start.label for start in homotopy.homotopy_starts(s)]
    assert labels[0] == "shortest" and len(labels) >= 2  # over and under the wall
    per_search = sum(g for _, g, _ in direct.LEVELS)
    assert len(searched["hide-behind-wall"].trace) == len(labels) * per_search
    assert searched["hide-behind-wall"].start in labels


@pytest.mark.parametrize("scenario_id", ["hide-behind-wall", "guarded-doorway", "warehouse"])
def test_the_plan_is_collision_free_and_executes_without_contact(searched, scenario_id):
    s = scenario_file.load(scenario_id)
    found = searched[scenario_id]
    assert found.path is not None
    space = precomputed.of(s).space
    assert free_space.collision_free(space, found.path, margin=free_space.EXECUTION_MARGIN)
    assert float(scores.evaluate(s, found.path).length_ratio) <= s.planner.max_length_ratio
    done = execute.execute(s, found.path)
    assert done.summary.contacts == 0
    assert done.summary.min_clearance_m is not None and done.summary.min_clearance_m > 0.0
    executed = float(done.executed.objectives.of_strategy(s.strategy))
    assert executed == pytest.approx(found.objective, abs=direct.EXECUTION_TOLERANCE)


def test_hidden_behind_the_wall_the_guard_never_sees_the_robot(searched):
    s = scenario_file.load("hide-behind-wall")
    e = scores.evaluate(s, searched["hide-behind-wall"].path)
    assert int(e.scores.visible_steps[0]) == 0 and float(e.objective) == 1.0
    # The shortest path is seen: hiding needs the route around the wall's far side.
    shortest = scores.evaluate(s, homotopy.homotopy_starts(s)[0].waypoints)
    assert int(shortest.scores.visible_steps[0]) > 0


def test_an_extra_constraint_joins_the_collision_check(searched):
    """The `violation` hook adds to the room around obstacles: keep right of x = -7.2 (the
    start is at -6.5), as well as clear of the wall."""
    s = scenario_file.load("hide-behind-wall")
    quick = dataclasses.replace(s, planner=dataclasses.replace(s.planner, iterations=20))

    def right(paths: np.ndarray) -> np.ndarray:
        return np.maximum(-7.2 - paths[..., 0], 0.0).sum(axis=-1)

    found = direct.search(quick, violation=right)
    assert found.path is not None and found.path[:, 0].min() >= -7.2
    assert free_space.collision_free(precomputed.of(s).space, found.path,
                                     margin=free_space.EXECUTION_MARGIN)
