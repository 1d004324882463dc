"""`[planner] path_length_weight`: the authors' efficiency weight (docs/method.md section 5)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dubious_sim.errors import ScenarioError
from dubious_sim.planning import cost, planner
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import PlannerSettings


def _length(path: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def _with(s, **changes):
    return dataclasses.replace(s, planner=dataclasses.replace(s.planner, **changes))


def test_a_weight_above_0_shortens_a_plan():
    s = scenario_file.load("fig1-decoy")  # the paper's settings: 12.733 m, 12.341 m, 12.041 m
    lengths = [_length(planner.optimise(_with(s, path_length_weight=w), strategy="decoy",
                                        decoy_goal=s.decoy_goal).path) for w in (0.0, 0.5, 1.0)]
    straight = float(np.hypot(*(s.goal_position - np.asarray(s.start))))
    assert lengths[0] > lengths[1] > lengths[2] >= straight


def test_weight_0_is_the_paper_cost_bit_for_bit():
    s = _with(scenario_file.load("fig4-decoy"), iterations=30)
    a = planner.optimise(s, strategy="decoy", decoy_goal=s.decoy_goal).path
    b = planner.optimise(_with(s, path_length_weight=0.0), strategy="decoy",
                         decoy_goal=s.decoy_goal).path
    assert a.tobytes() == b.tobytes()


def test_the_term_is_half_the_squared_segments_each_waypoint_moves():
    s = scenario_file.load("fig1-decoy")
    model = cost.cost_model(s, alpha=1.0, normalize="count")
    paths = np.array([[[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]]])
    seen = np.array([[[True, False, True]]])
    term = cost.path_length_cost(model, seen, paths, 2.0)
    # Segments 1 and 4 (squared): waypoint shares 1/4, 5/4, 4/4, times 2; D = 1 everywhere.
    assert term.tolist() == [[0.5, 2.5, 2.0]]
    assert term.sum() == pytest.approx(2.0 * 0.5 * (1 + 4))  # weight x Dragan's C(xi)


def test_the_field_is_checked():
    with pytest.raises(ValueError, match="path_length_weight"):
        PlannerSettings(path_length_weight=-0.5)
    text = scenario_file.shipped_text("fig3a") + "\n"
    text = text.replace("[planner]", "[planner]\npath_length_weight = -1.0") \
        if "[planner]" in text else text + "[planner]\npath_length_weight = -1.0\n"
    with pytest.raises(ScenarioError, match=r"planner.path_length_weight = -1.0: must be >= 0"):
        scenario_file.loads(text, label="s.toml")
