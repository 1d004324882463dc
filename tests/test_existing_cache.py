"""The disk cache of the paths a plan is compared with (existing_cache.py): the same plans
back, bit for bit; a corrupt, foreign or mismatched entry never used; keyed by what shapes the
paths; bounded; off when asked."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dubious_sim import background, existing_cache
from dubious_sim.planning import direct, registry
from dubious_sim.planning.problem import Problem
from dubious_sim.world import scenario_file


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv(existing_cache.ENV, str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.fixture(scope="module")
def planned():
    s = scenario_file.load("fig3a")
    s = dataclasses.replace(s, planner=dataclasses.replace(s.planner, iterations=30))
    return s, direct.existing_plans(s)


def same(a, b) -> bool:
    return list(a) == list(b) and all(
        np.array_equal(a[k].waypoints, b[k].waypoints) and a[k].strategy == b[k].strategy
        and a[k].decoy_goal == b[k].decoy_goal and a[k].candidates == b[k].candidates
        and (a[k].result is None) == (b[k].result is None)
        and (a[k].result is None or (np.array_equal(a[k].result.costs, b[k].result.costs)
                                     and a[k].result.snapshots.keys()
                                     == b[k].result.snapshots.keys()))
        for k in a)


def test_a_stored_entry_reads_back_the_same_plans(cache, planned):
    s, plans = planned
    assert existing_cache.load(s) is None
    existing_cache.store(s, plans)
    assert same(existing_cache.load(s), plans)
    # The method and the scenario's name change no existing path: the same entry.
    other = dataclasses.replace(s, name="renamed", planner=dataclasses.replace(
        s.planner, method="direct", require_outcomes=False))
    assert same(existing_cache.load(other), plans)


def test_what_shapes_the_paths_is_in_the_key(cache, planned):
    s, plans = planned
    existing_cache.store(s, plans)
    for changed in (dataclasses.replace(s, planner=dataclasses.replace(s.planner, seed=1)),
                    dataclasses.replace(s, start=(s.start[0] + 0.1, s.start[1]))):
        assert existing_cache.load(changed) is None


@pytest.mark.parametrize("damage", ["flip", "truncate", "garbage"])
def test_a_corrupt_entry_is_a_miss_and_is_removed(cache, planned, damage):
    s, plans = planned
    existing_cache.store(s, plans)
    (entry,) = cache.glob("*.npz")
    data = bytearray(entry.read_bytes())
    if damage == "flip":
        data[len(data) // 2] ^= 0xFF
    elif damage == "truncate":
        data = data[: len(data) // 2]
    else:
        data = bytearray(b"not a cache entry")
    entry.write_bytes(bytes(data))
    assert existing_cache.load(s) is None
    assert not entry.exists()


def test_an_entry_renamed_to_another_key_is_not_used(cache, planned):
    s, plans = planned
    other = dataclasses.replace(s, planner=dataclasses.replace(s.planner, seed=1))
    existing_cache.store(s, plans)
    (entry,) = cache.glob("*.npz")
    entry.rename(cache / existing_cache._name(existing_cache.key(other)))
    assert existing_cache.load(other) is None


def test_the_folder_stays_bounded(cache, planned, monkeypatch):
    s, plans = planned
    existing_cache.store(s, plans)
    size = next(cache.glob("*.npz")).stat().st_size
    monkeypatch.setattr(existing_cache, "MAX_BYTES", int(2.5 * size))
    for seed in range(1, 5):
        existing_cache.store(dataclasses.replace(
            s, planner=dataclasses.replace(s.planner, seed=seed)), plans)
    assert len(list(cache.glob("*.npz"))) == 2


def test_off_disables_it(monkeypatch, planned):
    s, plans = planned
    monkeypatch.setenv(existing_cache.ENV, "off")
    existing_cache.store(s, plans)
    assert existing_cache.load(s) is None


def test_a_direct_plan_from_the_cache_is_the_same_plan(cache, planned):
    s, _ = planned
    problem, chosen = Problem(s, "fig3a.toml"), registry.planner_for("direct")
    first, existing, _ = background.planned(chosen, problem)
    assert list(cache.glob("*.npz"))
    again, cached, _ = background.planned(chosen, problem)
    assert same(cached, existing)
    assert np.array_equal(first.waypoints, again.waypoints)


def test_a_dubious_plans_baselines_and_a_direct_plans_paths_share_one_entry(cache, planned):
    s, _ = planned
    problem = Problem(s, "fig3a.toml")
    _, baselines, _ = background.planned(registry.planner_for("dubious"), problem)
    assert set(baselines) <= set(existing_cache.load(s))
    _, existing, _ = background.planned(registry.planner_for("direct"), problem)
    held = existing_cache.load(s)
    assert len(list(cache.glob("*.npz"))) == 1 and set(existing) <= set(held)
    assert same({k: held[k] for k in baselines}, baselines)
