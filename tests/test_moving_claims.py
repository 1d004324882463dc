"""The closed loop's claims on the shipped moving scenarios (docs/method.md sections 10, 13),
asserted as they stand at seed 0.

Runs each moving scenario open and closed loop, with the three kinds of observer knowledge
(about a minute). The status of each claim is pinned, holding or not: if one flips, this test
says so, and the docs and the report must be updated (a claim is never tuned to pass).
"""

from __future__ import annotations

import pytest

from dubious_sim.experiments import reproduction

CURRENT = ("with observer knowledge \"current\", the closed loop's executed J >= the open "
           "loop's (\"full\": the informed reference)")
FORECAST = "with observer knowledge \"forecast\", the closed loop's executed J >= the open " \
           "loop's + 0.02"
FULL = ("with observer knowledge \"full\", the closed loop's executed J >= the closed loop's "
        "with \"forecast\" (the upper reference)")
EXPECTED = {
    # "current" (docs/method.md section 10): neither of the first two holds at seed 0 (0.481
    # against 0.482, 0.4288 against 0.4291); the margins are within what the replans' own
    # randomness moves.
    ("patrol-guard", CURRENT): False,
    ("ally-alongside", CURRENT): False,
    ("sweeping-guard", CURRENT): True,
    ("reactive-guard", CURRENT): True,
    # "forecast": +0.026 for the walker; the sweeps gain less than 0.02 (patrol-guard -0.004,
    # sweeping-guard +0.006: there even "full" gains only +0.015); the reactive guard +0.39.
    ("patrol-guard", FORECAST): False,
    ("ally-alongside", FORECAST): True,
    ("sweeping-guard", FORECAST): False,
    ("reactive-guard", FORECAST): True,
    ("patrol-guard", FULL): True,
    ("ally-alongside", FULL): True,
    ("sweeping-guard", FULL): True,
    ("reactive-guard", FULL): True,
    # Gains on 1 of the 3 predictable ones, within the loss bound on all 3.
    ("predictable", None): False,
}


@pytest.fixture(scope="module")
def experiments():
    return reproduction.run_moving()


@pytest.mark.slow
def test_every_moving_claim_has_its_expected_status(experiments):
    found = {(c.figure, None if c.figure == "predictable" else c.text): c
             for c in reproduction.moving_claims(experiments)}
    assert set(found) == set(EXPECTED)
    wrong = [f"{k}: holds={found[k].holds} ({found[k].detail})"
             for k, v in EXPECTED.items() if found[k].holds != v]
    assert not wrong, "\n".join(wrong)
    assert found[("predictable", None)].detail == \
        "gains on 1 of 3; within the loss bound on 3 of 3"


@pytest.mark.slow
def test_each_scenario_runs_open_and_closed_with_every_knowledge(experiments):
    for e in experiments:
        assert set(e.runs) == set(reproduction.LOOPS)
        assert e.runs["open, forecast"] == e.runs["open, current"]  # held at t = 0
        for label, run in e.runs.items():
            assert (run.replans > 0) == label.startswith("closed")
            assert 0.0 <= run.executed_objective <= 1.0  # one observer, |M| = 1
            assert run.duration_s >= e.scenario.duration - 1e-6
    text = reproduction.moving_table_markdown(experiments,
                                              reproduction.moving_claims(experiments))
    assert text.count("| patrol-guard |") == 6 + 3 and text.count("| reactive-guard |") == 9
    data = reproduction.moving_table_json(experiments, reproduction.moving_claims(experiments))
    assert len(data["rows"]) == 24 and len(data["claims"]) == 13
