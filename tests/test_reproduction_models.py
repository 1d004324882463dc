"""The observer-models group of reproduce (docs/method.md sections 13, 15): the transfer
table and the robust plans, on light stand-ins for the experiments' plans."""

from __future__ import annotations

import dataclasses
import json
from types import SimpleNamespace

import numpy as np
import pytest
from test_scores import random_paths

from dubious_sim.experiments import reproduction
from dubious_sim.experiments.reproduction import models
from dubious_sim.observers import scores
from dubious_sim.observers.models import registry
from dubious_sim.planning import direct, planner
from dubious_sim.world import scenario_file


def stand_ins(scenario_id: str, **settings):
    s = scenario_file.load(scenario_id)
    s = dataclasses.replace(s, planner=dataclasses.replace(s.planner, **settings))
    line = planner.straight_line(s.start, s.goal_position, s.planner.waypoints)
    bent = random_paths(s, 2, k=2)
    bent[:, 0], bent[:, -1] = line[0], line[-1]
    plans = {"straight": line, "max-legible": bent[0], "dubious": bent[1]}
    experiment = SimpleNamespace(scenario=s, plans={k: SimpleNamespace(waypoints=p)
                                                    for k, p in plans.items()})
    found = direct.optimise(s, existing={"straight": line})
    methods = SimpleNamespace(scenario=s, results={"direct": SimpleNamespace(
        waypoints=found.path)}, direct=found)
    return s, experiment, methods


def test_the_transfer_table_scores_every_plan_under_every_model():
    s, e, m = stand_ins("fig4-decoy", iterations=3, rollouts=20)
    [t] = reproduction.transfer([e], [m])
    assert t.methods == ("straight", "max-legible", "dubious", "direct")
    assert t.models == reproduction.TRANSFER_MODELS
    for i, label in enumerate(t.methods):
        path = m.results["direct"].waypoints if label == "direct" else e.plans[label].waypoints
        for k, spec in enumerate(t.models):
            expected = scores.evaluate(s, path, observer_model=registry.parse(spec))
            assert t.values[i, k] == float(expected.objectives.J_decoy)
    # Under the planners' own model the values are the reports' own.
    assert t.values[0, 0] == float(scores.evaluate(s, e.plans["straight"].waypoints)
                                   .objectives.J_decoy)
    assert t.survives(0)
    table = reproduction.transfer_markdown([t], title="paper scenarios")
    assert "| fig4-decoy | J_decoy | direct |" in table
    rows = reproduction.transfer_json([t])
    assert set(rows[0]["plans"]) == set(t.methods)


def test_a_ranking_survives_unless_a_strict_pair_swaps():
    s = scenario_file.load("fig3a")
    t = models.Transfer(scenario=s, objective_name="J", methods=("a", "b", "c"),
                        models=("dragan", "x", "y"),
                        values=np.array([[0.5, 0.6, 0.3], [0.4, 0.6, 0.4], [0.4, 0.1, 0.2]]))
    assert t.survives(1)  # a tie under x is not a swap
    assert not t.survives(2) and t.swapped(2) == 1  # a and b change places under y
    assert t.swapped(0) == 0


def test_the_robust_plan_is_compared_with_the_same_existing_paths():
    s, _, m = stand_ins("fig3a", iterations=8, rollouts=24, method="direct")
    [p] = reproduction.run_robust([m])
    worst = lambda path: robust_worst(s, path)  # noqa: E731
    assert p.robust.min() == worst(p.waypoints)
    assert p.plain.min() == worst(m.results["direct"].waypoints)
    assert p.robust.min() >= max(worst(e.waypoints) for e in m.direct.existing if e.feasible)
    assert p.gain == p.robust.min() - p.plain.min()
    assert p.dragan_lost == p.plain[0] - p.robust[0]
    found = reproduction.robust_claims([p])
    assert [c.holds for c in found] == [p.gain >= 0.02, p.gain >= -0.01]
    assert "| fig3a | robust (" in reproduction.robust_markdown([p], found)
    assert reproduction.robust_json([p], found)["rows"][0]["gain"] == p.gain


def robust_worst(s, path):
    values, _ = models.robust.objectives_under_models(
        s, path, models.robust.planning_models(reproduction.ROBUST_MODELS))
    return float(values.min())


ROBUST_EXPECTED = {
    # 6 of 10 at seed 0 (docs/method.md section 15 says why the other four do not gain).
    "the robust plan's worst case beats the dragan-only plan's by >= 0.02 on >= 7 of the "
    "paper's scenarios": False,
    "the robust plan's worst case is never below the dragan-only plan's by more than 0.01":
        True,
}
GAINING = {"fig1-legible", "fig1-decoy", "fig3a", "fig3b-decoy", "fig4-decoy",
           "fig4-ambiguous"}


@pytest.mark.slow
def test_the_robust_claims_have_their_expected_status(reproduced):
    status, stdout, _, out = reproduced
    assert status == 0
    table = json.loads((out / "table.json").read_text("utf-8"))
    found = {c["text"]: c["holds"] for c in table["robust"]["claims"]}
    assert found == ROBUST_EXPECTED
    rows = table["robust"]["rows"]
    assert [r["scenario"] for r in rows] == list(reproduction.SCENARIOS)
    assert {r["scenario"] for r in rows if r["gain"] >= 0.02} == GAINING
    assert f"{out / 'table.md'}: 1 of 2 of robust planning's claims hold\n" in stdout
    # Every paper and world scenario's plans under every model, the planners' own first.
    assert [t["scenario"] for t in table["transfer"]] == list(reproduction.SCENARIOS)
    assert [t["scenario"] for t in table["world_transfer"]] == list(
        reproduction.WORLD_SCENARIOS)
    for t in table["transfer"] + table["world_transfer"]:
        assert t["models"] == list(reproduction.TRANSFER_MODELS)
        assert t["ranking_survives"]["dragan"] is True
        assert "direct" in t["plans"]
    text = (out / "table.md").read_text("utf-8")
    assert "## Plans made under dragan, scored under every model: paper scenarios" in text
    assert "## Robust direct plans (worst case over dragan, cost_difference, heading)" in text
