"""Scores and the objective (docs/method.md section 4): reference fixtures, ranges, invariances,
edge cases."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from worlds import moved_bounds, rigid_motion, rotation

from dubious_sim.execution import schedule
from dubious_sim.observers import scores, visibility
from dubious_sim.planning import planner
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Goal, Observer, Scenario


def straight(s: Scenario, n: int = 40) -> np.ndarray:
    return planner.straight_line(s.start, s.goal_position, n)


def one(evaluation: scores.Evaluation, field: str, o: int = 0) -> float:
    return float(getattr(evaluation.scores, field)[o])


def test_full_observability_fixture_of_spec_12():
    s = scenario_file.load("fig1-legible")
    e = scores.evaluate(s, straight(s))
    assert one(e, "legibility") == pytest.approx(0.422422, abs=1e-6)
    assert one(e, "illeg_decoy") == pytest.approx(0.238544, abs=1e-6)
    assert one(e, "illeg_ambiguous") == pytest.approx(0.910911, abs=1e-6)
    assert one(e, "illegibility") == pytest.approx(1 - 0.422422, abs=1e-6)
    assert int(e.scores.visible_steps[0]) == 40


def test_partial_box_fixture_of_spec_12():
    s = scenario_file.load("fig3a")
    e = scores.evaluate(s, straight(s))
    assert np.flatnonzero(e.visible[0]).tolist() == list(range(8, 30))
    assert one(e, "legibility") == pytest.approx(0.384931, abs=1e-6)
    assert one(e, "illeg_decoy") == pytest.approx(0.268271, abs=1e-6)
    assert one(e, "illeg_ambiguous") == pytest.approx(0.948402, abs=1e-6)
    assert float(e.objective) == pytest.approx(0.384931, abs=1e-6)


def test_weights_count_down_over_the_visible_steps():
    """w_k = T_o - k over the visible steps only: 3, 2, 1 here."""
    visible = np.array([False, True, False, True, True, False])
    belief = np.full((6, 3), 1 / 3)
    belief[[1, 3, 4], 2] = [0.2, 0.5, 0.9]
    belief[[1, 3, 4], 0] = [0.5, 0.3, 0.05]
    belief[[1, 3, 4], 1] = 1 - belief[[1, 3, 4], 0] - belief[[1, 3, 4], 2]
    s = scores.score(belief, visible, 2, 0)
    assert float(s.legibility) == pytest.approx((3 * 0.2 + 2 * 0.5 + 0.9) / 6, abs=1e-15)
    assert float(s.illeg_decoy) == pytest.approx((3 * 0.5 + 2 * 0.3 + 0.05) / 6, abs=1e-15)
    gap = np.abs(belief[:, 2:3] - belief).sum(axis=1)
    ambiguous = (3 * (1 - gap[1] / 3) + 2 * (1 - gap[3] / 3) + (1 - gap[4] / 3)) / 6
    assert float(s.illeg_ambiguous) == pytest.approx(ambiguous, abs=1e-15)
    assert int(s.visible_steps) == 3


def test_region_never_entered():
    s = scenario_file.load("fig3a")
    far = dataclasses.replace(s.observers[0], region=((-8, 5), (-7, 5), (-7, 6), (-8, 6)))
    e = scores.evaluate(dataclasses.replace(s, observers=(far,)), straight(s))
    assert int(e.scores.visible_steps[0]) == 0
    assert one(e, "legibility") == 0.0
    assert one(e, "illegibility") == 1.0
    assert one(e, "illeg_decoy") == 0.0
    assert one(e, "illeg_ambiguous") == 1.0
    assert int(e.scores.first_correct_step[0]) == -1
    assert np.all(e.beliefs == 0.0)


def test_first_correct_step_needs_the_margin():
    belief = np.array([[0.0, 0.0, 0.0], [0.33, 0.33, 0.34], [0.30, 0.32, 0.38], [0.1, 0.1, 0.8]])
    s = scores.score(belief, np.ones(4, dtype=bool), 2, 0)
    assert int(s.first_correct_step) == 2
    wrong = scores.score(belief[:, ::-1], np.ones(4, dtype=bool), 2, 0)
    assert int(wrong.first_correct_step) == -1


def test_objective_weights_motives_and_flips_negatives():
    legibility = np.array([[0.5, 0.2], [0.25, 0.9]])
    j = scores.objective(np.array([0.5, -1.0]), legibility)
    np.testing.assert_allclose(j, [0.5 * 0.5 + 0.75, 0.5 * 0.2 + 0.1])


# --- properties over random paths ------------------------------------------------------------

def loaded(scenario_id: str) -> Scenario:
    """A shipped scenario as every command loads it: a moving world on its schedule
    (docs/method.md section 10), so that its scores have the waypoints' times."""
    return schedule.scheduled(scenario_file.load(scenario_id))


def modelled(scenario_id: str) -> bool:
    """Whether the visibility stage sees every observer of the scenario (sensors come with
    the visibility stage's sensor model)."""
    s = loaded(scenario_id)
    try:
        visibility.masks(s, np.array([s.start]), times=np.zeros(1))
    except NotImplementedError:
        return False
    return True


SHIPPED = [i for i in scenario_file.shipped_ids() if modelled(i)]


def random_paths(s: Scenario, seed: int, k: int = 6) -> np.ndarray:
    rng = np.random.default_rng(seed)
    xmin, ymin, xmax, ymax = s.bounds
    bump = np.sin(np.linspace(0, np.pi, 40))[:, None]
    paths = straight(s) + rng.normal(0, 1.5, (k, 40, 2)) * bump
    return np.clip(paths, [xmin, ymin], [xmax, ymax])


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(SHIPPED), st.integers(0, 10_000))
def test_scores_lie_in_their_ranges(scenario_id, seed):
    s = loaded(scenario_id)
    e = scores.evaluate(s, random_paths(s, seed))
    sc = e.scores
    for field in (sc.legibility, sc.illegibility, sc.illeg_decoy, sc.illeg_ambiguous):
        assert np.all((field >= 0) & (field <= 1))
    seen = sc.visible_steps > 0
    assert np.all(sc.illeg_ambiguous[seen] >= 1 / len(s.goals) - 1e-12)
    sums = e.beliefs.sum(axis=-1)
    assert np.all(np.isclose(sums, 1.0) | (sums == 0.0))
    assert np.all(np.isfinite(e.objective))


def transform(s: Scenario, angle: float, shift: tuple[float, float], mirror: bool,
              order: list[int]) -> Scenario:
    """The whole scenario moved rigidly (and maybe mirrored), goals reordered."""
    f = rigid_motion(angle, shift, mirror)
    goals = tuple(Goal(s.goals[i].name, f(s.goals[i].position), s.goals[i].prior) for i in order)
    observers = tuple(Observer(o.name, o.motive, tuple(f(p) for p in o.region))
                      for o in s.observers)
    return dataclasses.replace(s, bounds=moved_bounds(s.bounds, f), start=f(s.start),
                               goals=goals, observers=observers)


# Around obstacles goal distances are invariant only to the geodesic field's accuracy (and
# `transform` leaves obstacles where they are): tests/test_distances.py checks those. It moves
# regions, not sensors: the moving worlds' scores are checked in tests/test_closed_loop.py.
PLAIN = [i for i in SHIPPED if not scenario_file.load(i).obstacles
         and not scenario_file.load(i).moving_observers]


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(PLAIN), st.integers(0, 10_000), st.floats(0, 2 * np.pi),
       st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)), st.booleans(), st.randoms())
def test_scores_are_invariant_under_rigid_motion_mirroring_and_goal_order(
        scenario_id, seed, angle, shift, mirror, random):
    s = scenario_file.load(scenario_id)
    order = list(range(len(s.goals)))
    random.shuffle(order)
    moved = transform(s, angle, shift, mirror, order)
    paths = random_paths(s, seed)
    moved_paths = paths @ rotation(angle, mirror).T + shift
    a, b = scores.evaluate(s, paths), scores.evaluate(moved, moved_paths)
    np.testing.assert_array_equal(a.visible, b.visible)
    for field in ("legibility", "illeg_decoy", "illeg_ambiguous", "first_correct_step"):
        np.testing.assert_allclose(getattr(b.scores, field), getattr(a.scores, field),
                                   atol=1e-7, err_msg=field)
    np.testing.assert_allclose(b.beliefs, a.beliefs[..., order], atol=1e-7)
    np.testing.assert_allclose(b.objective, a.objective, atol=1e-7)


def test_far_away_coordinates_keep_the_fixture():
    s = scenario_file.load("fig3a")
    far = transform(s, 0.0, (1e6, -1e6), False, [0, 1, 2])
    e = scores.evaluate(far, straight(far))
    assert one(e, "legibility") == pytest.approx(0.384931, abs=1e-6)


def test_nearly_coincident_goals_split_the_belief():
    s = scenario_file.load("fig1-legible")
    g = list(s.goals)
    g[1] = Goal("G2", (4.0, -4.0 + 1e-9))  # next to the true goal G3
    e = scores.evaluate(dataclasses.replace(s, goals=tuple(g)), straight(s))
    b = e.beliefs[0]
    np.testing.assert_allclose(b[:, 1], b[:, 2], atol=1e-8)
    assert np.all(np.isfinite(b))
    assert 0 < one(e, "legibility") < 0.5
