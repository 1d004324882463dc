"""Objectives and per-observer metrics: their definitions on hand-made beliefs and scores,
and the typed records the metrics JSON is written from."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dubious_sim.observers import metrics, objectives, scores
from dubious_sim.planning import planner
from dubious_sim.world import scenario_file

# Goals (G1, G2, G3), true goal G3 (index 2), decoy G1 (index 0).
TRUE, DECOY = 2, 0
CERTAIN = (0.0, 0.0, 1.0)
DECEIVED = (0.7, 0.2, 0.1)
TIE = (0.4, 0.2, 0.4)  # G_R ties with G1: not truthful
UNIFORM = (1 / 3, 1 / 3, 1 / 3)


def scored(rows: list[tuple[float, float, float] | None]) -> scores.Scores:
    """Scores of one observer whose belief at step j is rows[j]; None marks an unseen step
    (the belief then holds, or is zero before the first sighting)."""
    visible = np.array([r is not None for r in rows])
    belief = np.zeros((len(rows), 3))
    held = np.zeros(3)
    for j, r in enumerate(rows):
        if r is not None:
            held = np.array(r)
        belief[j] = held
    return scores.score(belief, visible, TRUE, DECOY)


def test_truthful_fraction_counts_visible_steps_with_the_true_goal_strictly_ahead():
    s = scored([None, UNIFORM, DECEIVED, None, TIE, CERTAIN, None])
    assert float(s.truthful_fraction) == pytest.approx(1 / 4)
    assert float(scored([CERTAIN, CERTAIN]).truthful_fraction) == 1.0
    assert float(scored([DECEIVED, TIE]).truthful_fraction) == 0.0


def test_last_deceptive_step_is_the_last_untruthful_visible_step():
    # Visible steps 1, 2, 4, 5, 6; untruthful at 1, 2, 4; truthful from 5 on.
    s = scored([None, UNIFORM, DECEIVED, None, TIE, CERTAIN, CERTAIN, None])
    assert int(s.last_deceptive_step) == 4


def test_last_deceptive_step_is_none_when_the_last_visible_step_deceives():
    assert int(scored([CERTAIN, CERTAIN, DECEIVED, None]).last_deceptive_step) == -1
    assert int(scored([CERTAIN, TIE]).last_deceptive_step) == -1


def test_a_path_truthful_throughout_has_its_first_visible_step_as_last_deceptive():
    """Every visible step after the first one is truthful, so the first qualifies."""
    assert int(scored([None, None, CERTAIN, CERTAIN]).last_deceptive_step) == 2


def test_final_belief_and_entropy_at_the_last_visible_step():
    s = scored([UNIFORM, None])
    assert int(s.last_visible_step) == 0
    assert float(s.final_entropy) == pytest.approx(math.log2(3), abs=1e-12)
    assert float(scored([UNIFORM, CERTAIN, None]).final_entropy) == 0.0
    p = np.array(DECEIVED)
    assert float(scored([CERTAIN, DECEIVED]).final_entropy) == pytest.approx(
        -(p * np.log2(p)).sum(), abs=1e-12)


def test_never_seen_gives_none_everywhere_in_the_record():
    s = scenario_file.load("fig3a")
    far = dataclasses.replace(s.observers[0], region=((-8, 5), (-7, 5), (-7, 6), (-8, 6)))
    s = dataclasses.replace(s, observers=(far,))
    e = scores.evaluate(s, planner.straight_line(s.start, s.goal_position, 40))
    o = metrics.path_metrics(s, e).observers[0]
    assert (o.final_belief, o.final_entropy, o.truthful_fraction, o.last_deceptive_step,
            o.first_correct_step) == (None, None, None, None, None)
    assert (o.visible_steps, o.legibility, o.illeg_ambiguous) == (0, 0.0, 1.0)


def test_objectives_against_hand_computation():
    motives = np.array([0.5, -1.0, -0.25])
    legibility = np.array([0.6, 0.3, 0.2])
    decoy = np.array([0.1, 0.5, 0.4])
    ambiguous = np.array([0.7, 0.9, 0.8])
    found = objectives.objectives(motives, legibility, decoy, ambiguous)
    assert float(found.J) == pytest.approx(0.5 * 0.6 + 1.0 * 0.7 + 0.25 * 0.8, abs=1e-15)
    assert float(found.J_decoy) == pytest.approx(0.5 * 0.6 + 1.0 * 0.5 + 0.25 * 0.4, abs=1e-15)
    assert float(found.J_ambiguous) == pytest.approx(0.5 * 0.6 + 0.9 + 0.25 * 0.8, abs=1e-15)
    assert found.of_strategy("decoy") is found.J_decoy
    assert found.of_strategy("ambiguous") is found.J_ambiguous
    assert found.of_strategy("auto") is found.J
    with pytest.raises(ValueError, match="strategy"):
        found.of_strategy("sneaky")


def test_without_a_decoy_j_decoy_exists_only_for_positive_observers():
    positive = objectives.objectives(np.array([1.0, 0.5]), np.array([0.4, 0.2]), None,
                                     np.array([0.9, 0.8]))
    assert float(positive.J_decoy) == float(positive.J) == pytest.approx(0.5)
    mixed = objectives.objectives(np.array([1.0, -0.5]), np.array([0.4, 0.2]), None,
                                  np.array([0.9, 0.8]))
    assert mixed.J_decoy is None
    with pytest.raises(ValueError, match="J_decoy"):
        mixed.of_strategy("decoy")


def test_evaluate_reports_the_objectives_of_its_scores():
    s = scenario_file.load("fig4-decoy")
    line = planner.straight_line(s.start, s.goal_position, 40)
    e = scores.evaluate(s, line)
    sc = e.scores
    green, red = 0, 1
    assert float(e.objectives.J_decoy) == pytest.approx(
        float(sc.legibility[green]) + float(sc.illeg_decoy[red]), abs=1e-15)
    assert float(e.objectives.J_ambiguous) == pytest.approx(
        float(sc.legibility[green]) + float(sc.illeg_ambiguous[red]), abs=1e-15)
    assert float(e.objectives.J) == float(e.objective)


def test_path_metrics_record_and_its_json():
    s = scenario_file.load("fig4-decoy")
    line = planner.straight_line(s.start, s.goal_position, 40)
    detour = line.copy()
    detour[1:-1, 1] += 1.0  # out 1 m sideways, then back at the end
    e = scores.evaluate(s, np.stack([line, detour]))
    straight, bent = metrics.path_metrics(s, e, (0,)), metrics.path_metrics(s, e, (1,))
    assert straight.length_ratio == pytest.approx(1.0, abs=1e-12)
    assert straight.extra_length_m == pytest.approx(0.0, abs=1e-12)
    l0 = float(np.hypot(10.0, 4.0))
    expected = float(np.hypot(*(detour[1] - detour[0])) + np.hypot(*(detour[-1] - detour[-2]))
                     + l0 * 37 / 39)
    assert bent.length_m == pytest.approx(expected, abs=1e-9)
    assert bent.length_ratio == pytest.approx(expected / l0, abs=1e-12)
    data = bent.to_json()
    assert list(data) == ["objective", "objectives", "length_ratio", "extra_length_m",
                          "observers"]
    assert list(data["objectives"]) == ["J", "J_decoy", "J_ambiguous"]
    assert data["objective"] == data["objectives"]["J"] == float(e.objective[1])
    red = data["observers"][1]
    assert list(red) == ["name", "motive", "model", "visible_steps", "legibility", "illegibility",
                         "illeg_decoy", "illeg_ambiguous", "first_correct_step",
                         "final_belief", "final_entropy", "truthful_fraction",
                         "last_deceptive_step"]
    assert list(red["final_belief"]) == ["G1", "G2", "G3"]
    last = int(e.scores.last_visible_step[1, 1])
    assert list(red["final_belief"].values()) == e.beliefs[1, 1, last].tolist()
    assert sum(red["final_belief"].values()) == pytest.approx(1.0)
