"""The paper's experiments at the paper's settings (docs/method.md section 13): the claims,
asserted as they stand.

Runs the whole reproduction once (about 5 s). The expected status of every claim is pinned: a
relation that fails with the method exactly as docs/method.md defines it is reported in table.md and
pinned as failing here, not hidden by tuning or a looser check. If one flips, this test says so
and the README's comparison must be updated.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from dubious_sim.experiments import reproduction

EXPECTED = {
    ("3a", "DUBIOUS legibility > straight > max-legible (green)"): True,
    ("3a", "max-legible grazes the region: one visible waypoint, legibility 1/3"): True,
    ("3a", "DUBIOUS stays longer in view than straight"): True,
    ("3b", "DUBIOUS-decoy illeg_decoy > max-decoy > straight (red)"): True,
    ("3b", "DUBIOUS-decoy legibility < straight (red)"): True,
    ("3b", "DUBIOUS-ambiguous never enters the region (legibility 0, illeg_ambiguous 1)"): True,
    ("4", "both strategies raise the +1 observer's legibility above straight's"): True,
    ("4", "the ambiguous path never enters the -1 region"): True,
    ("4", "the ambiguous path is the best of all for the +1 observer"): True,
    ("5", "DUBIOUS-decoy legibility far below straight's (less than half)"): True,
    ("5", "DUBIOUS-decoy illeg_decoy above straight's"): True,
    ("6a", "both observers' legibility drops below straight's"): True,
    ("6a", "the negative observer's illeg_decoy rises clearly (by > 0.02) over straight's"): True,
    ("6b", "both observers' legibility drops below straight's"): True,
    # Fails narrowly (0.309 vs 0.311 at seed 0): reported in table.md and the README.
    ("6b", "the negative observer's illeg_decoy does not fall below straight's"): False,
}


@pytest.fixture(scope="module")
def experiments():
    return reproduction.run()


def test_every_claim_has_its_expected_status(experiments):
    found = {(c.figure, c.text): c for c in reproduction.claims(experiments)}
    assert set(found) == set(EXPECTED)
    wrong = [f"fig. {k[0]}: {k[1]}: holds={found[k].holds} ({found[k].detail})"
             for k, v in EXPECTED.items() if found[k].holds != v]
    assert not wrong, "\n".join(wrong)


def test_runs_at_the_paper_settings(experiments):
    for e in experiments:
        p = e.scenario.planner
        assert (p.waypoints, p.iterations, p.rollouts, p.temperature, p.noise_divisor,
                p.weighting, p.normalize) == (40, 1000, 100, 0.1, 10000.0, "softmax", "count")
        assert set(e.plans) == {"straight", "max-legible", "max-decoy", "dubious"}


def test_table_lists_every_path_and_the_failing_claim(experiments):
    found = reproduction.claims(experiments)
    text = reproduction.table_markdown(experiments, found)
    rows = [line for line in text.splitlines()
            if line.startswith("| fig") and not line.startswith("| fig. |")]
    n_obs = sum(len(e.scenario.observers) * len(e.plans) for e in experiments)
    assert len(rows) == n_obs
    assert "14 of 15 hold" in text
    assert "fig. 6b: the negative observer's illeg_decoy does not fall below" in text
    data = reproduction.table_json(experiments, found)
    assert len(data["rows"]) == n_obs
    assert len(data["waypoints"]["fig4-decoy"]["dubious"]) == 40


PINNED = Path(__file__).parent / "data" / "paper_plans.json"


def test_paper_plans_are_unchanged_bit_for_bit(experiments):
    """Every paper plan (DUBIOUS and baselines, seed 0) hashes as it did when the paper's part
    was finished: a change anywhere in the stages that alters one bit of one path fails here."""
    pinned = json.loads(PINNED.read_text("utf-8"))
    found = {}
    for e in experiments:
        for label, p in e.plans.items():
            found[f"{e.scenario.name}/{label}"] = {
                "sha256": hashlib.sha256(p.waypoints.astype("<f8").tobytes()).hexdigest(),
                "objective": float(e.evaluations[label].objective)}
    assert set(found) == set(pinned)
    changed = [k for k in pinned if found[k]["sha256"] != pinned[k]["sha256"]]
    assert not changed, f"paths changed: {changed}"
    assert all(found[k]["objective"] == pinned[k]["objective"] for k in pinned)
