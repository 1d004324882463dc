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

EXPECTED = {
    "paper": {
        "rule 1: in every paper scenario the direct plan's objective is at least that of every "
        "existing path within the length budget (DUBIOUS for every strategy and decoy, the "
        "baselines)": True,
        "it is higher by >= 0.02 in at least 7 of the 10": True,
        "where DUBIOUS's objective is below the straight (shortest) path's or a baseline's, "
        "the direct plan is above all of them": True,
        # fig5-decoy: no robust path reaches DUBIOUS-decoy's planned 0.565 (its waypoints bunch
        # where the decoy belief is high; executed it gives 0.443), so rule 1 keeps it and
        # rule 3 fails there. Reported in table.md, not tuned away.
        "rule 3: executed, the direct plan's objective is within 0.05 of the planned one":
            False,
    },
    "world": {
        "rule 1: in every world scenario the direct plan's objective is at least that of every "
        "existing path within the length budget (DUBIOUS for every strategy and decoy, the "
        "baselines)": True,
        "where DUBIOUS's objective is below the straight (shortest) path's or a baseline's, "
        "the direct plan is above all of them": True,
        "rule 3: executed, the direct plan's objective is within 0.05 of the planned one": True,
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


@pytest.mark.parametrize("part", ["paper", "world"])
def test_every_direct_claim_has_its_expected_status(table, part):
    found = {c["text"]: c for c in table["methods" if part == "paper" else "world_methods"]
             ["claims"]}
    assert set(found) == set(EXPECTED[part])
    wrong = [f"{k}: holds={found[k]['holds']} ({found[k]['detail']})"
             for k, v in EXPECTED[part].items() if found[k]["holds"] != v]
    assert not wrong, "\n".join(wrong)


def test_rule_3_fails_only_where_an_existing_path_was_kept(table):
    rows = {r["scenario"]: r for r in table["methods"]["rows"] if r["method"] == "direct"}
    failing = {k for k, r in rows.items()
               if abs(r["executed_objective"] - r["objective"]) > direct.EXECUTION_TOLERANCE}
    assert failing == {"fig5-decoy"}
    assert rows["fig5-decoy"]["status"] == "kept_existing"
    assert rows["fig5-decoy"]["robustness"] > direct.EXECUTION_TOLERANCE  # and it says so


@pytest.mark.parametrize("part, ids", [("methods", reproduction.SCENARIOS),
                                       ("world_methods", reproduction.WORLD_SCENARIOS)])
def test_one_row_per_scenario_and_method_and_the_direct_plan_is_never_below(table, part, ids):
    rows = table[part]["rows"]
    assert [(r["scenario"], r["method"]) for r in rows] == [
        (s, m) for s in ids for m in reproduction.METHODS]
    for r in rows:
        if r["method"] == "direct":
            assert r["below"] == [], r["scenario"]
            best = max(p["objective"] for p in table[part]["existing"][r["scenario"]]
                       if p["feasible"])
            assert r["objective"] >= best
        assert r["length_ratio"] <= 1.6 + 1e-12
        assert r["contacts"] == 0


def test_the_dubious_rows_are_the_paper_plans(table):
    """The methods table scores the DUBIOUS plans of Table 1, unchanged: same J per scenario."""
    table1 = {(r["scenario"], r["path"]): r["objective"] for r in table["rows"]}
    for r in table["methods"]["rows"]:
        if r["method"] == "dubious":
            assert r["J"] == table1[(r["scenario"], "dubious")]


def test_the_direct_objectives_are_what_evaluate_reports(table):
    for sid in ("fig4-decoy", "fig6b"):
        s = scenario_file.load(sid)
        path = np.array(table["methods"]["waypoints"][sid])
        e = scores.evaluate(s, path)
        row = next(r for r in table["methods"]["rows"]
                   if r["scenario"] == sid and r["method"] == "direct")
        assert row["objective"] == float(e.objectives.of_strategy(s.strategy))
        assert row["J"] == float(e.objective)


def test_table_md_has_both_planners_and_marks_the_plans_below_a_baseline(reproduced, table):
    _, _, _, out = reproduced
    text = (out / "table.md").read_text("utf-8")
    assert "# Paper scenarios: DUBIOUS and the direct planner" in text
    assert "# World scenarios: DUBIOUS and the direct planner" in text
    assert "## The direct planner's claims: 3 of 4 hold" in text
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
