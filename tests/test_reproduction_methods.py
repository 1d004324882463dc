"""Both planners side by side in `reproduce` (docs/method.md sections 8, 13): the direct
planner's columns and claims beside DUBIOUS's unchanged rows, on the paper and the world
scenarios, read back from the files one `dubious-sim reproduce` wrote (the session's
`reproduced` fixture)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dubious_sim.experiments import reproduction
from dubious_sim.observers import scores
from dubious_sim.planning import direct
from dubious_sim.world import scenario_file

RULE_1 = ("rule 1: in every {} scenario the direct plan ranks at least as high as every existing "
          "path within the length budget (DUBIOUS for every strategy and decoy, the baselines): "
          "outcomes met first, then the objective; where none meets them, the smallest "
          "shortfall")
OUTCOMES_HOLD = "executed, the outcomes are those planned for at least 90 % of the plans (both " \
    "planners)"
PRICE = ("the price of the outcomes (the best existing objective, outcomes ignored, minus the "
         "direct plan's) is reported")
RULE_3 = "rule 3: executed, the direct plan's objective is within 0.05 of the planned one"
ABOVE = ("where DUBIOUS's objective is below the straight (shortest) path's or a baseline's, "
         "the direct plan is above all of them")
EXPECTED = {
    "paper": {
        RULE_1.format("paper"): True,
        # fig1-decoy and fig5-decoy: the adversary sees all of E, so the arrival: infeasible.
        "the direct plan meets every outcome in at least 8 of the 10 paper scenarios": True,
        OUTCOMES_HOLD: True,
        PRICE: True,
        # With the outcomes required 6 of 10 (fig1-legible, fig3a, fig4-decoy, fig4-ambiguous,
        # fig6a, fig6b): fig3b-decoy meets them by hiding (J_decoy 0, as the best existing
        # path that meets them), the two infeasible ones fall short, fig3b-ambiguous ties
        # DUBIOUS's 1.0. Reported in table.md, not tuned away.
        "it is higher by >= 0.02 (or meets the outcomes where no existing path does) in at "
        "least 7 of the 10": False,
        ABOVE: True,
        # fig5-decoy's direct plan no longer keeps DUBIOUS-decoy's fragile path (whose
        # outcome fails): rule 3 holds everywhere.
        RULE_3: True,
    },
    "world": {
        RULE_1.format("world"): True,
        # guarded-doorway (ally, guard) and warehouse (rival): no path found within the
        # budget meets them (docs/method.md section 16).
        "the direct plan meets every outcome in at least 3 of the 3 world scenarios": False,
        # warehouse's kept path: its supervisor's outcome holds as planned, not executed
        # (5 of 6 here; 25 of 26 with the paper scenarios).
        OUTCOMES_HOLD: False,
        PRICE: True,
        # warehouse: the path nearest to meeting the outcomes is below max-legible's J.
        ABOVE: False,
        RULE_3: True,
        "around obstacles the direct plan executes without contact": True,
        "hide-behind-wall: the direct plan (auto) hides behind the wall, never seen: J = 1":
            True,
    },
}


@pytest.fixture(scope="module")
def table(reproduced) -> dict:
    status, _, _, out = reproduced
    assert status == 0
    return json.loads((out / "table.json").read_text("utf-8"))


@pytest.mark.slow
@pytest.mark.parametrize("part", ["paper", "world"])
def test_every_direct_claim_has_its_expected_status(table, part):
    found = {c["text"]: c for c in table["methods" if part == "paper" else "world_methods"]
             ["claims"]}
    assert set(found) == set(EXPECTED[part])
    wrong = [f"{k}: holds={found[k]['holds']} ({found[k]['detail']})"
             for k, v in EXPECTED[part].items() if found[k]["holds"] != v]
    assert not wrong, "\n".join(wrong)


@pytest.mark.slow
def test_rule_3_holds_on_every_paper_scenario(table):
    rows = {r["scenario"]: r for r in table["methods"]["rows"] if r["method"] == "direct"}
    failing = {k for k, r in rows.items()
               if abs(r["executed_objective"] - r["objective"]) > direct.EXECUTION_TOLERANCE}
    assert failing == set()


@pytest.mark.slow
@pytest.mark.parametrize("part, ids", [("methods", reproduction.SCENARIOS),
                                       ("world_methods", reproduction.WORLD_SCENARIOS)])
def test_one_row_per_scenario_and_method_and_the_direct_plan_is_never_below(table, part, ids):
    rows = table[part]["rows"]
    assert [(r["scenario"], r["method"]) for r in rows] == [
        (s, m) for s in ids for m in reproduction.METHODS]
    for r in rows:
        if r["method"] == "direct":
            # Rule 1, outcomes first: no existing path meeting the outcomes (where the plan
            # meets them) has a higher objective.
            met = not r["outcomes_unmet"]
            best = max((p["objective"] for p in table[part]["existing"][r["scenario"]]
                        if p["feasible"] and (p["outcomes_met"] or not met)), default=-1.0)
            if met:
                assert r["objective"] >= best, r["scenario"]
        assert r["length_ratio"] <= 1.6 + 1e-12
        assert r["contacts"] == 0


@pytest.mark.slow
def test_the_dubious_rows_are_the_paper_plans(table):
    """The methods table scores the DUBIOUS plans of Table 1, unchanged: same J per scenario."""
    table1 = {(r["scenario"], r["path"]): r["objective"] for r in table["rows"]}
    for r in table["methods"]["rows"]:
        if r["method"] == "dubious":
            assert r["J"] == table1[(r["scenario"], "dubious")]


@pytest.mark.slow
def test_the_direct_objectives_are_what_evaluate_reports(table):
    for sid in ("fig4-decoy", "fig6b"):
        s = scenario_file.load(sid)
        path = np.array(table["methods"]["waypoints"][sid])
        e = scores.evaluate(s, path)
        row = next(r for r in table["methods"]["rows"]
                   if r["scenario"] == sid and r["method"] == "direct")
        assert row["objective"] == float(e.objectives.of_strategy(s.strategy))
        assert row["J"] == float(e.objective)


@pytest.mark.slow
def test_table_md_has_both_planners_and_marks_the_plans_below_a_baseline(reproduced, table):
    _, _, _, out = reproduced
    text = (out / "table.md").read_text("utf-8")
    assert "# Paper scenarios: DUBIOUS and the direct planner" in text
    assert "# World scenarios: DUBIOUS and the direct planner" in text
    assert "## The direct planner's claims: 6 of 7 hold" in text
    assert "## The direct planner's claims: 5 of 8 hold" in text
    marked = {r["scenario"] for r in table["rows"] if r["below"]}
    assert marked  # fig6b's DUBIOUS plan is below the straight line by J_decoy (seed 0)
    # The tables before the observer models' (whose rows name every plan under each model).
    planners = text.split("## Plans made under dragan")[0]
    for line in planners.splitlines():
        if line.startswith("| fig") and "| dubious" in line:
            scenario = line.split("|")[1].strip()
            assert (reproduction.MARK in line) == (scenario in marked), line
    fig6b = next(r for r in table["methods"]["rows"]
                 if r["scenario"] == "fig6b" and r["method"] == "dubious")
    assert fig6b["below"] == ["straight", "max-decoy"]
    assert f"| fig6b | J_decoy | {fig6b['objective']:.3f} {reproduction.MARK} |" in text


def test_the_existing_paths_shared_by_scenarios_are_those_each_would_plan():
    """fig3b's two scenarios share their map and observer: the cache plans each DUBIOUS
    candidate once, bit for bit what each scenario's own `existing_paths` gives."""
    experiments = reproduction.run(("fig3b-decoy", "fig3b-ambiguous"))
    cache: dict = {}
    for e in experiments:
        shared = reproduction._existing(e, cache)
        own = direct.existing_paths(e.scenario)
        assert list(shared) == list(own)
        for label in own:
            assert np.array_equal(shared[label], own[label]), (e.scenario.name, label)
    assert len(cache) == 4  # decoy and ambiguous with G1 and G2, planned once for both
