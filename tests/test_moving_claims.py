"""The closed loop's claim on the shipped moving scenarios (docs/method.md sections 10, 13),
asserted as it stands at seed 0.

Runs each moving scenario open and closed loop, with both kinds of observer knowledge (about
10 s). The status of each claim is pinned, holding or not: if one flips, this test says so, and
the docs and the report must be updated (a claim is never tuned to pass).
"""

from __future__ import annotations

import pytest

from dubious_sim.experiments import reproduction

TEXT = ("with observer knowledge \"current\", the closed loop's executed J >= the open loop's "
        "(\"full\": the informed reference)")
EXPECTED = {
    # Neither holds at seed 0 (closed against open, "current"): 0.481 against 0.482, and
    # 0.4287 against 0.4290; with "full" the closed loop is at least the open loop (0.491
    # against 0.461, 0.497 against 0.497). The margins are within what the replans' own
    # randomness moves, and the statuses moved with details of the timing while it was built
    # (docs/method.md section 10).
    "patrol-guard": False,
    "ally-alongside": False,
}


@pytest.fixture(scope="module")
def experiments():
    return reproduction.run_moving()


def test_every_moving_claim_has_its_expected_status(experiments):
    found = {c.figure: c for c in reproduction.moving_claims(experiments)}
    assert set(found) == set(EXPECTED)
    assert {c.text for c in found.values()} == {TEXT}
    wrong = [f"{k}: holds={found[k].holds} ({found[k].detail})"
             for k, v in EXPECTED.items() if found[k].holds != v]
    assert not wrong, "\n".join(wrong)


def test_each_scenario_runs_open_and_closed_with_both_knowledges(experiments):
    for e in experiments:
        assert set(e.runs) == set(reproduction.LOOPS)
        for label, run in e.runs.items():
            assert (run.replans > 0) == label.startswith("closed")
            assert 0.0 <= run.executed_objective <= 1.0  # one observer, |M| = 1
            assert run.duration_s >= e.scenario.duration - 1e-6
    text = reproduction.moving_table_markdown(experiments,
                                              reproduction.moving_claims(experiments))
    assert text.count("| patrol-guard |") == 4 + 1 and text.count("| ally-alongside |") == 5
    data = reproduction.moving_table_json(experiments, reproduction.moving_claims(experiments))
    assert len(data["rows"]) == 8 and len(data["claims"]) == 2
