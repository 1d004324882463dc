"""The per-world record and its store (world/precomputed.py): one record per world, bounded,
cleared in one call, carried by the prepared problem and used by the planners given it."""

from __future__ import annotations

import ast
import dataclasses
import pickle
import re
from pathlib import Path

import numpy as np
import pytest

from dubious_sim.execution.prepare import prepare
from dubious_sim.experiments import world_bench
from dubious_sim.observers import visibility
from dubious_sim.planning import protocol, registry
from dubious_sim.planning.problem import Problem
from dubious_sim.world import precomputed, scenario_file
from dubious_sim.world.precomputed import Table, WorldData

PACKAGE = Path(__file__).resolve().parents[1] / "dubious_sim"


@pytest.fixture(autouse=True)
def empty_store():
    precomputed.clear()
    yield
    precomputed.clear()


def quick(scenario_id: str, iterations: int = 20):
    s = scenario_file.load(scenario_id)
    return dataclasses.replace(s, planner=dataclasses.replace(s.planner, iterations=iterations))


def boxes():
    """fig4 with four boxes and two sensors (the world benchmark's)."""
    return world_bench.world_scenario(sensors=True)


def test_one_record_per_world_whatever_the_observers_and_goals():
    s = boxes()
    w = precomputed.of(s)
    assert precomputed.of(dataclasses.replace(s, observers=s.observers[:1])) is w
    assert precomputed.of(dataclasses.replace(s, goals=s.goals[::-1])) is w
    wider = dataclasses.replace(s, robot=dataclasses.replace(s.robot, radius=s.robot.radius * 2))
    assert precomputed.of(wider) is not w
    assert precomputed.of(dataclasses.replace(s, obstacles=s.obstacles[:1])) is not w
    assert precomputed.stored() == 3


def test_the_record_makes_each_precomputation_once():
    s = boxes()
    w = precomputed.of(s)
    assert w.graph(w.space.radius) is w.graph(w.space.radius)
    assert precomputed.field(s) is precomputed.field(s, world=w)
    assert visibility.view_model(s) is visibility.view_model(s, world=w)
    others = dataclasses.replace(s, observers=s.observers[:1])
    assert visibility.view_model(others) is not visibility.view_model(s)
    # A handed-out shortest path is a copy: writing into it leaves the record's alone.
    path = precomputed.shortest_path(s)
    path[:] = 0.0
    assert not np.array_equal(precomputed.shortest_path(s), path)


def test_the_store_is_bounded_and_drops_the_least_recently_used():
    s = scenario_file.load("hide-behind-wall")
    radii = s.robot.radius + 0.001 * np.arange(precomputed.MAX_WORLDS + 1)
    worlds = [dataclasses.replace(s, robot=dataclasses.replace(s.robot, radius=float(r)))
              for r in radii]
    first = precomputed.of(worlds[0])
    for w in worlds[1:-1]:
        precomputed.of(w)
    assert precomputed.of(worlds[0]) is first  # used again: now the most recent
    precomputed.of(worlds[-1])
    assert precomputed.stored() == precomputed.MAX_WORLDS
    assert precomputed.of(worlds[0]) is first
    assert precomputed.of(worlds[1]) is not None  # dropped, then made again
    assert precomputed.stored() == precomputed.MAX_WORLDS


def test_clear_forgets_every_record():
    s = scenario_file.load("hide-behind-wall")
    w = precomputed.of(s)
    f = precomputed.field(s)
    precomputed.clear()
    assert precomputed.stored() == 0
    assert precomputed.of(s) is not w
    again = precomputed.field(s)
    assert again is not f
    np.testing.assert_array_equal(again.routes, f.routes)


def test_a_table_keeps_at_most_its_size():
    made: list[int] = []

    def make(k: int) -> int:
        made.append(k)
        return k * 10

    table: Table[int] = Table(2, make)
    assert [table.get(k) for k in (1, 2, 1, 3, 1, 2)] == [10, 20, 10, 30, 10, 20]
    assert made == [1, 2, 3, 2]  # 2 was the least recently used when 3 came
    assert len(table) == 2


def test_a_record_the_store_drops_is_freed_at_once():
    import gc
    import weakref

    s = scenario_file.load("hide-behind-wall")
    w = precomputed.of(s)
    precomputed.field(s)
    visibility.view_model(s)
    gone = weakref.ref(w)
    del w
    gc.disable()
    try:
        precomputed.clear()
        assert gone() is None
    finally:
        gc.enable()


def test_a_pickled_record_is_the_store_s_record_of_its_world():
    s = scenario_file.load("hide-behind-wall")
    w = precomputed.of(s)
    assert pickle.loads(pickle.dumps(w)) is w
    problem = prepare(s, label="hide-behind-wall.toml").problem
    assert pickle.loads(pickle.dumps(problem)).world is w


def test_the_prepared_problem_carries_its_world_s_record():
    s = scenario_file.load("hide-behind-wall")
    problem = prepare(s, label="hide-behind-wall.toml").problem
    assert problem.world is precomputed.of(s)
    assert Problem(s, "s").world is problem.world
    other = precomputed.of(dataclasses.replace(s, obstacles=()))
    with pytest.raises(ValueError, match="not its scenario's"):
        Problem(s, "s", other)


@pytest.mark.parametrize("scenario_id", ["hide-behind-wall", "patrol-guard"])
def test_dubious_plans_with_the_record_it_is_given(scenario_id):
    s = quick(scenario_id)
    expected = protocol.plan_here(registry.planner_for("dubious"),
                                  prepare(s, label="s").problem).waypoints
    precomputed.clear()
    prepared = prepare(s, label="s").problem
    own = WorldData.of_key(precomputed.world_key(prepared.scenario))  # not in the store
    problem = Problem(prepared.scenario, "s", own)
    precomputed.clear()
    found = protocol.plan_here(registry.planner_for("dubious"), problem)
    np.testing.assert_array_equal(found.waypoints, expected)
    assert precomputed.stored() == 0  # nothing looked up again
    assert len(own._views) == 1
    if s.obstacles:
        assert len(own._graphs) and len(own._fields) == 1 and len(own._routes)


def test_the_direct_planner_searches_on_the_record_it_is_given():
    s = quick("hide-behind-wall", iterations=30)
    problem = prepare(s, label="s").problem
    own = WorldData.of_key(precomputed.world_key(problem.scenario))
    found = registry.planner_for("direct").plan(
        Problem(problem.scenario, "s", own), problem.scenario.planner,
        np.random.default_rng(0), existing=dict)
    assert found.waypoints.shape == (s.planner.waypoints, 2)
    assert len(own._graphs) and len(own._routes)  # its starting paths came from `own`


MEMO_TABLES = {
    ("planning/cost.py", "_remaining"), ("planning/robust.py", "planning_models"),
    ("planning/stomp.py", "smoothing_matrices"), ("planning/registry.py", "planner_for"),
    ("planning/curves.py", "basis"), ("plugins.py", "entry_points"),
    ("observers/models/registry.py", "_plugins"), ("observers/models/registry.py", "model_class"),
    ("observers/models/registry.py", "_make"), ("observers/models/registry.py", "spec"),
    ("observers/models/registry.py", "_observer_models"),
    ("review/figures.py", "_font_characters"), ("observers/uncertain_views.py", "_nodes"),
}
"""The module-level memo tables docs/architecture.md lists, none of them per world."""


def test_the_only_memo_tables_are_the_documented_ones():
    found = set()
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text("utf-8"))):
            if isinstance(node, ast.FunctionDef) and any(
                    ast.unparse(d) in ("functools.cache", "functools.lru_cache")
                    or ast.unparse(d).startswith("functools.lru_cache(")
                    for d in node.decorator_list):
                found.add((path.relative_to(PACKAGE).as_posix(), node.name))
    assert found == MEMO_TABLES
    text = (PACKAGE.parent / "docs" / "architecture.md").read_text("utf-8")
    for _, name in MEMO_TABLES:
        assert re.search(rf"`(\w+\.)?{name}`", text), name
