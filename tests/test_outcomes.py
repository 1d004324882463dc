"""Outcomes (observers/outcomes.py): the rules on hand-made beliefs, plan.json's `met` flags
recomputed from the final beliefs it reports, and the direct planner's outcome constraint."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from dubious_sim import outputs, pipeline
from dubious_sim.observers import outcomes, scores
from dubious_sim.planning import direct, planner
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Goal, Observer, Scenario

BOX = ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0))


def three_goals(strategy: str, *, confidence: float = 0.5) -> Scenario:
    """G1 true, G2 decoy, G3; a friend and an adversary."""
    return Scenario(name="t", bounds=(0.0, 0.0, 4.0, 4.0), start=(0.0, 0.0),
                    goals=(Goal("G1", (4.0, 4.0)), Goal("G2", (4.0, 0.0)),
                           Goal("G3", (0.0, 4.0))),
                    true_goal="G1", decoy_goal="G2", strategy=strategy,
                    observers=(Observer("friend", 1.0, region=BOX),
                               Observer("enemy", -1.0, region=BOX)),
                    friend_confidence=confidence)


def met(s: Scenario, friend: list[float], enemy: list[float], seen=(True, True)) -> list[bool]:
    found = outcomes.margins(s, np.array([friend, enemy]), np.array(seen))
    # Met: a margin >= 0; a margin > 0: met (0 is a tie for the most probable goal).
    assert np.all(~found.met | (found.margin >= 0)) and np.all(found.met | (found.margin <= 0))
    return found.met.tolist()


def test_a_friend_needs_the_true_goal_most_probable_and_confident():
    s = three_goals("decoy")
    assert met(s, [0.6, 0.3, 0.1], [0.1, 0.8, 0.1])[0]
    assert not met(s, [0.45, 0.3, 0.25], [0.1, 0.8, 0.1])[0]  # most probable, not confident
    assert not met(s, [0.5, 0.5, 0.0], [0.1, 0.8, 0.1])[0]  # a tie is not most probable
    assert met(three_goals("decoy", confidence=0.4), [0.45, 0.3, 0.25], [0, 1, 0])[0]


@pytest.mark.parametrize(("strategy", "enemy", "expected"), [
    ("decoy", [0.2, 0.7, 0.1], True), ("decoy", [0.1, 0.4, 0.5], False),
    ("ambiguous", [0.43, 0.3, 0.27], True), ("ambiguous", [0.44, 0.3, 0.26], False),
    ("auto", [0.1, 0.4, 0.5], True),  # ambiguous enough, though G3 leads
    ("auto", [0.5, 0.45, 0.05], False), ("auto", [0.45, 0.5, 0.05], True)])
def test_an_adversary_ends_on_the_decoy_or_uncertain_as_the_strategy_says(strategy, enemy,
                                                                           expected):
    assert met(three_goals(strategy), [1, 0, 0], enemy)[1] is expected


def test_never_seen_meets_both():
    s = three_goals("decoy")
    found = outcomes.margins(s, np.zeros((2, 3)), np.array([False, False]))
    assert found.met.all() and np.isinf(found.margin).all()
    assert found.shortfall == 0.0


def test_the_margin_is_how_far_from_the_rule():
    s = three_goals("decoy")
    found = outcomes.margins(s, np.array([[0.4, 0.35, 0.25], [0.5, 0.3, 0.2]]),
                             np.array([True, True]))
    assert found.margin == pytest.approx([-0.1, -0.2])
    assert found.shortfall == pytest.approx(0.3)


def recomputed(plan: dict, confidence: float) -> dict[str, bool]:
    """The `met` flag of each observer, from plan.json's own fields and the scenario's
    task.friend_confidence."""
    goals = list(plan["goals"])
    true, decoy = plan["true_goal"], plan["decoy_goal"]
    out = {}
    for o in plan["observers"]:
        final = o["final_belief"]
        assert final == plan["outcomes"][o["name"]]["final_belief"]
        if final is None or o["motive"] == 0:
            out[o["name"]] = True
            continue
        top = max(final.values())
        leaders = [g for g in goals if final[g] == top]
        if o["motive"] > 0:
            out[o["name"]] = leaders == [true] and final[true] >= confidence
            continue
        on_decoy = leaders == [decoy]
        uncertain = final[true] <= 1 / len(goals) + 0.1
        out[o["name"]] = {"decoy": on_decoy, "ambiguous": uncertain,
                          "auto": on_decoy or uncertain}[plan["requested_strategy"]]
    return out


@pytest.mark.parametrize("scenario_id", ["fig3a", "fig4-decoy", "fig3b-ambiguous",
                                         "hide-behind-wall"])
def test_plan_json_met_flags_follow_from_its_final_beliefs(scenario_id):
    s = scenario_file.load(scenario_id)
    s = dataclasses.replace(s, planner=dataclasses.replace(s.planner, iterations=40))
    found = planner.plan(s)
    used = planner.as_planned(s, found)
    record = outputs.plan_record(used, found, scores.evaluate(used, found.waypoints))
    plan = json.loads(outputs.plan_json(record))
    assert list(plan["outcomes"]) == [o.name for o in s.observers]
    assert {k: v["met"] for k, v in plan["outcomes"].items()} == recomputed(
        plan, s.friend_confidence)


@pytest.fixture(scope="module")
def fig4():
    s = scenario_file.load("fig4-decoy")
    return s, direct.existing_paths(s)


def key(objective: float, shortfall: float) -> tuple[bool, float]:
    return (shortfall <= 0.0, objective if shortfall <= 0.0 else -shortfall)


def test_the_direct_planner_meets_the_outcomes_and_then_maximises_its_objective(fig4):
    s, existing = fig4
    found = direct.optimise(s, existing=existing)
    assert found.shortfall == 0.0
    e = scores.evaluate(s, found.path)
    assert outcomes.evaluation_margins(s, e).all_met
    # Rule 1 with the outcomes first: no existing path within the budget ranks above it.
    assert all(key(found.objective, found.shortfall) >= key(p.objective, p.shortfall)
               for p in found.existing if p.feasible)
    alone = direct.optimise(dataclasses.replace(s, planner=dataclasses.replace(
        s.planner, require_outcomes=False)), existing=existing)
    assert alone.objective >= found.objective  # the price of the outcomes, >= 0


def test_where_no_path_meets_them_it_maximises_the_margin(fig4):
    s, existing = fig4
    # An adversary that sees all of E sees the arrival: it ends on the true goal, not the
    # decoy, on every path.
    red = planner.full_observer(s, "red", -1.0)
    strict = dataclasses.replace(s, observers=(s.observers[0], red))
    found = direct.optimise(strict, existing=existing)
    assert found.shortfall > 0.0
    shortfalls = [p.shortfall for p in found.existing if p.feasible]
    assert found.shortfall <= min(shortfalls)


def test_a_team_has_its_outcome_and_its_members_count_through_it():
    """With [[teams]] the scoring has a row per team after the observers': the team is held to
    its motive's promise, its members to none (they count through it), in the planner's
    margins and in plan.json alike."""
    from dubious_sim.observers import metrics as metrics_

    s = pipeline.load("team-disjoint")
    line = planner.straight_line(s.start, s.goal_position, s.planner.waypoints)
    batch = outcomes.evaluation_margins(s, scores.evaluate(s, line[None]))
    assert batch.met.shape == (len(s.observers) + len(s.teams), 1)
    one = scores.evaluate(s, line)
    found = outcomes.outcomes(s, metrics_.path_metrics(s, one),
                              teams=metrics_.team_metrics(s, one))
    assert [o.name for o in found] == [*(o.name for o in s.observers), s.teams[0].name]
    assert [o.required for o in found[:-1]] == ["none"] * len(s.observers)
    assert found[-1].required == f"{s.decoy_goal} most probable"
    assert [o.met for o in found] == [bool(m) for m in batch.met[:, 0]]
