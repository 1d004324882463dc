"""The teams group of `reproduce` (docs/method.md section 18): both planners against the team
and against its members alone, scored against the team, and the claim on its outcomes."""

from __future__ import annotations

import pytest

from dubious_sim.experiments import reproduction


@pytest.mark.slow
def test_a_plan_made_against_the_team_deceives_it_more() -> None:
    rows = reproduction.run_teams()
    assert [(r.planner, r.against) for r in rows] == [
        ("dubious", "team"), ("dubious", "alone"), ("direct", "team"), ("direct", "alone")]
    found = reproduction.team_claims(rows)
    assert len(found) == 2 and all(c.holds for c in found), [c.detail for c in found]
    by = {(r.planner, r.against): r for r in rows}
    for planner in ("dubious", "direct"):
        assert by[planner, "team"].illeg_decoy > by[planner, "alone"].illeg_decoy
    text = reproduction.teams_markdown(rows, found)
    assert "## The teams' claim: 2 of 2 hold" in text
    table = reproduction.teams_json(rows, found)
    assert len(table["rows"]) == 4 and len(table["claims"]) == 2
