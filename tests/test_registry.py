"""The planner registry and its protocol: the built-in planners, plug-ins by entry point, one
clear line for an unknown or broken one, and DUBIOUS through the protocol bit for bit."""

from __future__ import annotations

import dataclasses
import importlib.metadata
import sys
import types

import numpy as np
import pytest

from dubious_sim import plugins
from dubious_sim.errors import InputError
from dubious_sim.observers import scores
from dubious_sim.planning import planner, protocol, registry
from dubious_sim.planning.problem import Problem
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import PlannerSettings, planner_problem


class Straight:
    """A toy plug-in: the straight line, compared with nothing."""

    name = "toy"
    needs_existing = False
    searching = "the straight line"

    def existing_jobs(self, problem):
        return []

    def plan(self, problem, settings, rng, *, existing, progress=None, snapshots=()):
        s = problem.scenario
        return planner.Plan(label=self.name, waypoints=planner.straight_line(
            s.start, s.goal_position, settings.waypoints), strategy=s.strategy,
            decoy_goal=s.decoy_goal, result=None, elapsed_s=0.0)

    def shown_with(self, problem, existing):
        return dict(existing)

    def replan(self, problem, previous, warm, *, fixed, iterations, rng, at):
        return warm

    def work(self, scenario, *, shown):
        return 0.0, 1


class Misnamed(Straight):
    name = "other"


@pytest.fixture
def installed(monkeypatch):
    """Entry points as a plug-in package would declare them, in a module of its own."""
    module = types.ModuleType("toy_planners")
    module.Straight, module.Misnamed = Straight, Misnamed
    monkeypatch.setitem(sys.modules, "toy_planners", module)
    points = {name: importlib.metadata.EntryPoint(name, value, plugins.PLANNERS)
              for name, value in [("toy", "toy_planners:Straight"),
                                  ("misnamed", "toy_planners:Misnamed"),
                                  ("broken", "toy_planners_missing:Nothing"),
                                  ("direct", "toy_planners:Straight")]}
    monkeypatch.setattr(plugins, "entry_points", lambda group: points)
    registry.planner_for.cache_clear()
    yield
    registry.planner_for.cache_clear()


def test_the_built_in_planners_are_planners_named_as_registered():
    assert registry.names()[:2] == ("dubious", "direct")
    for name in ("dubious", "direct"):
        found = registry.planner_for(name)
        assert isinstance(found, protocol.Planner) and found.name == name
        assert registry.planner_for(name) is found  # made once


def test_an_unknown_method_lists_the_registered_ones():
    with pytest.raises(InputError, match=r"^planner\.method = 'cem': expected one of "
                                         r"dubious, direct, pi_d1, pi_d2, pi_d3, pi_d4"):
        registry.planner_for("cem")
    assert planner_problem("method", "cem").startswith(
        "expected one of dubious, direct, pi_d1, pi_d2, pi_d3, pi_d4")
    assert planner_problem("method", 3) == "expected a string"


def test_a_plug_in_is_a_method_everywhere_and_cannot_take_a_built_in_name(installed):
    assert registry.names() == ("dubious", "direct", "pi_d1", "pi_d2", "pi_d3", "pi_d4", "broken",
                              "misnamed", "toy")
    assert planner_problem("method", "toy") is None
    assert PlannerSettings(method="toy").method == "toy"
    toy = registry.planner_for("toy")
    assert isinstance(toy, Straight)
    assert type(registry.planner_for("direct")).__name__ == "DirectPlanner"  # built in wins
    s = dataclasses.replace(scenario_file.load("fig3a"),
                            planner=PlannerSettings(method="toy", waypoints=12))
    found = protocol.plan_here(toy, Problem(s, "fig3a.toml"))
    assert found.label == "toy" and found.waypoints.shape == (12, 2)


def test_a_broken_or_misnamed_plug_in_is_one_line_naming_it(installed):
    with pytest.raises(InputError, match=r"^dubious_sim\.planners: entry point broken = "
                                         r"'toy_planners_missing:Nothing' cannot be loaded: "
                                         r"ModuleNotFoundError"):
        registry.planner_for("broken")
    with pytest.raises(InputError, match=r"^dubious_sim\.planners: entry point misnamed gives "
                                         r".*: expected a Planner .* whose name is 'misnamed'$"):
        registry.planner_for("misnamed")


@pytest.mark.parametrize("strategy", ["decoy", "auto"])
def test_dubious_through_the_protocol_is_planner_plan_bit_for_bit(strategy):
    s = scenario_file.load("fig4-decoy")
    s = dataclasses.replace(s, strategy=strategy,
                            planner=dataclasses.replace(s.planner, iterations=40))
    found = protocol.plan_here(registry.planner_for("dubious"), Problem(s, "fig4-decoy.toml"))
    again = planner.plan(s)
    assert np.array_equal(found.waypoints, again.waypoints)
    assert found.candidates == again.candidates
    if strategy == "auto":  # each candidate from the same generator state, as from the seed
        assert len(found.candidates) > 1
        first = planner.search(s, strategy="decoy", decoy_goal=found.candidates[0].decoy_goal)
        assert found.candidates[0].objective == float(scores.evaluate(s, first.waypoints)
                                                      .objective)
