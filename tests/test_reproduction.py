"""The paper's experiments at the paper's settings (docs/method.md section 13): the claims,
asserted as they stand.

Runs the whole reproduction once (about 5 s). The expected status of every claim is pinned: a
relation that fails with the method exactly as docs/method.md defines it is reported in table.md and
pinned as failing here, not hidden by tuning or a looser check. If one flips, this test says so
and the README's comparison must be updated.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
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


def test_paper_plans_are_unchanged(experiments):
    """Every paper plan (DUBIOUS and baselines, seed 0) is as it was when the paper's part was
    finished: its J to 1e-12 and every waypoint to 1e-9 m. Not bit for bit: the last bits of
    the compiled kernels' sums move with the numba and numpy release and the CPU's vector
    units (a fresh install on 2026-12-24 moved every optimised path by about 1e-14 m), while a
    change to a stage moves a path by far more than 1e-9."""
    pinned = json.loads(PINNED.read_text("utf-8"))
    found = {f"{e.scenario.name}/{label}": (p.waypoints, float(e.evaluations[label].objective))
             for e in experiments for label, p in e.plans.items()}
    assert set(found) == set(pinned)
    moved = {k: float(np.abs(found[k][0] - np.array(pinned[k]["waypoints"])).max())
             for k in pinned}
    assert all(m <= 1e-9 for m in moved.values()), f"paths moved [m]: {moved}"
    off = {k: found[k][1] - pinned[k]["objective"] for k in pinned}
    assert all(abs(d) <= 1e-12 for d in off.values()), f"J changed: {off}"
