"""Planning for several observer models (docs/method.md section 15): the robust objective,
the direct planner maximising it, and the [planner] fields."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_scores import random_paths

from dubious_sim.errors import ScenarioError
from dubious_sim.observers import scores
from dubious_sim.observers.models import registry
from dubious_sim.planning import direct, planner, robust
from dubious_sim.world import scenario_file

MODELS = ("dragan", "cost_difference", "heading")


def robust_copy(scenario_id: str, mode: str = "worst", **more):
    s = scenario_file.load(scenario_id)
    return dataclasses.replace(s, planner=dataclasses.replace(
        s.planner, method="direct", observer_models=MODELS, robust=mode, **more))


@pytest.mark.parametrize("mode", ["worst", "mean"])
def test_the_robust_objective_combines_each_models_objective(mode):
    s = robust_copy("fig4-decoy", mode)
    paths = random_paths(s, 3)
    value, _ = robust.planning_objective(s, paths)
    each = np.stack([scores.evaluate(s, paths, observer_model=registry.parse(m))
                     .objectives.J_decoy for m in MODELS])
    np.testing.assert_allclose(value, each.min(axis=0) if mode == "worst" else each.mean(0),
                               rtol=0, atol=1e-12)


def test_without_observer_models_the_objective_is_the_strategys():
    s = scenario_file.load("fig4-ambiguous")
    paths = random_paths(s, 4)
    value, e = robust.planning_objective(s, paths)
    np.testing.assert_array_equal(value, scores.evaluate(s, paths).objectives.J_ambiguous)
    np.testing.assert_array_equal(e.length_ratio, scores.evaluate(s, paths).length_ratio)


def test_the_direct_planner_maximises_the_worst_case():
    s = robust_copy("fig3a", iterations=12, rollouts=30)
    line = planner.straight_line(s.start, s.goal_position, s.planner.waypoints)
    found = direct.optimise(s, existing={"straight": line})
    worst = lambda path: float(robust.planning_objective(s, path[None])[0][0])  # noqa: E731
    assert found.objective == pytest.approx(worst(found.path), abs=1e-12)
    assert found.objective >= worst(line)
    # The dragan-only search is another search: its worst case is not what it maximised.
    plain = dataclasses.replace(s, planner=dataclasses.replace(s.planner, observer_models=()))
    assert direct.optimise(plain, existing={"straight": line}).objective != found.objective


def test_the_planner_fields_are_read_and_checked():
    text = scenario_file.shipped_text("fig3a")
    head = "[planner]  # the paper's settings"
    assert head in text

    def with_planner(lines: str):
        return scenario_file.loads(text.replace(head, "[planner]\n" + lines, 1))

    s = with_planner('observer_models = ["dragan", "heading:beta=2"]\nrobust = "mean"')
    assert s.planner.observer_models == ("dragan", "heading:beta=2")
    assert s.planner.robust == "mean"
    registry.check_scenario(s, "f.toml")
    with pytest.raises(ScenarioError, match=r"planner.robust = 'best': expected one of worst, "
                                            "mean"):
        with_planner('robust = "best"')
    with pytest.raises(ScenarioError, match=r"planner.observer_models = 3: expected a list"):
        with_planner("observer_models = 3")
    bad = with_planner('observer_models = ["dragan", "bayes"]')
    with pytest.raises(ScenarioError) as caught:
        registry.check_scenario(bad, "f.toml")
    assert str(caught.value) == ("f.toml: planner.observer_models[1] = 'bayes': model = "
                                 "'bayes': expected one of dragan, cost_difference, heading, "
                                 "last_k")


def test_the_direct_result_names_what_it_maximised():
    s = robust_copy("fig3a", "mean", iterations=2, rollouts=10)
    line = planner.straight_line(s.start, s.goal_position, s.planner.waypoints)
    found = direct.optimise(s, existing={"straight": line})
    assert found.objective_name == "mean J_decoy over dragan, cost_difference, heading"
    plain = dataclasses.replace(s, planner=dataclasses.replace(s.planner, observer_models=()))
    assert direct.optimise(plain, existing={"straight": line}).objective_name == "J_decoy"
