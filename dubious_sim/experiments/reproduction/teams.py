"""The teams group of `reproduce` (docs/method.md sections 13, 20): observers who pool what
they saw are deceived more by a plan made against their team than by one made against each of
them alone.

`TEAM_SCENARIOS` each have one team. Every planner (`PLANNERS`) plans twice: against the
scenario as written (the team scored as one observer) and against the same scenario without
its teams (each member scored alone). Both plans are then scored against the team, and the
claim rests on its outcomes: the team's weighted belief in the decoy (illeg_decoy), the share
of its visible steps at which G_R is its most probable goal (truthful fraction) and its final
belief in G_R.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from dubious_sim.experiments.reproduction.common import Claim, claims_markdown
from dubious_sim.observers import scores
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Scenario

TEAM_SCENARIOS = ("team-disjoint",)
"""The shipped scenarios with a team."""
PLANNERS = ("dubious", "direct")
"""The planners run against the team and against its members alone."""
AGAINST = ("team", "alone")
"""What a plan is made against: the team as one observer, or each member alone."""


@dataclass(frozen=True)
class TeamOutcome:
    """One plan scored against the team (the scenario's first team)."""

    scenario: str
    """Scenario id."""
    planner: str
    """"dubious" or "direct"."""
    against: str
    """"team" or "alone"."""
    illeg_decoy: float
    """The team's weighted mean belief in G_D over its visible steps."""
    truthful_fraction: float
    """Share of the team's visible steps at which G_R is its unique most probable goal."""
    last_deceptive_step: int
    """The team's last deceptive point (-1: never truthful at the end)."""
    final_true: float
    """The team's belief in G_R at its last visible step."""
    final_decoy: float
    """The team's belief in G_D at its last visible step."""
    length_ratio: float
    """L / L_0 of the plan."""


def plan_path(scenario: Scenario, planner_name: str) -> np.ndarray:
    """The plan of one planner for the scenario's strategy and decoy, shape (N, 2), [m]."""
    from dubious_sim.planning import direct, planner  # engines: imported when a job needs them

    if planner_name == "direct":
        return direct.optimise(scenario).path
    return planner.optimise(scenario, strategy=scenario.strategy,
                            decoy_goal=scenario.decoy_goal).path


def outcome(scenario: Scenario, path: np.ndarray, planner_name: str, against: str
            ) -> TeamOutcome:
    """`path` scored against the scenario's first team."""
    e = scores.evaluate(scenario, path)
    t = len(scenario.observers)
    seen = np.flatnonzero(e.visible[t])
    last = int(seen[-1]) if len(seen) else -1
    final = e.beliefs[t, last] if last >= 0 else np.full(len(scenario.goals), np.nan)
    s = e.scores
    return TeamOutcome(
        scenario=scenario.name, planner=planner_name, against=against,
        illeg_decoy=float(s.illeg_decoy[t]), truthful_fraction=float(s.truthful_fraction[t]),
        last_deceptive_step=int(s.last_deceptive_step[t]),
        final_true=float(final[scenario.true_index]),
        final_decoy=float(final[scenario.decoy_index]), length_ratio=float(e.length_ratio))


def run_teams(ids: Sequence[str] = TEAM_SCENARIOS, *,
              progress: Callable[[str], None] | None = None) -> list[TeamOutcome]:
    """Plan each team scenario with each planner against the team and against its members
    alone; score every plan against the team."""
    found = []
    for scenario_id in ids:
        s = scenario_file.load(scenario_id)
        for name in PLANNERS:
            for against in AGAINST:
                if progress is not None:
                    progress(f"{scenario_id} ({name}, against {against})")
                target = s if against == "team" else dataclasses.replace(s, teams=())
                found.append(outcome(s, plan_path(target, name), name, against))
    return found


def team_claims(found: list[TeamOutcome]) -> list[Claim]:
    """Per scenario and planner: the plan made against the team deceives the team more (a
    higher illeg_decoy, and a truthful fraction no higher) than the plan made against each
    member alone."""
    out = []
    for r in found:
        if r.against != "team":
            continue
        alone = next(a for a in found if (a.scenario, a.planner, a.against)
                     == (r.scenario, r.planner, "alone"))
        holds = r.illeg_decoy > alone.illeg_decoy and \
            r.truthful_fraction <= alone.truthful_fraction
        out.append(Claim(r.scenario, f"{r.planner}: the plan made against the team deceives "
                         "it more than the plan made against each member alone (illeg_decoy "
                         "higher, truthful fraction no higher)", holds,
                         f"illeg_decoy {r.illeg_decoy:.3f} vs {alone.illeg_decoy:.3f}, "
                         f"truthful {r.truthful_fraction:.2f} vs {alone.truthful_fraction:.2f}, "
                         f"final b[G_R] {r.final_true:.3f} vs {alone.final_true:.3f}"))
    return out


def teams_markdown(found: list[TeamOutcome], claims: list[Claim]) -> str:
    """table.md's teams table: every plan's outcomes for the team, then the claims."""
    lines = [
        "# Teams: observers who pool what they saw",
        "",
        "Each planner plans against the team (scored as one observer, its belief the pool of",
        "its members') and against each member alone (the same scenario without the team);",
        "both plans are scored against the team.",
        "",
        "| scenario | planner | planned against | team illeg_decoy | truthful fraction | "
        "last deceptive step | final b[G_R] | final b[G_D] | L/L0 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in found:
        lines.append(f"| {r.scenario} | {r.planner} | {r.against} | {r.illeg_decoy:.3f} | "
                     f"{r.truthful_fraction:.2f} | {r.last_deceptive_step} | "
                     f"{r.final_true:.3f} | {r.final_decoy:.3f} | {r.length_ratio:.2f} |")
    lines += claims_markdown("The teams' claim", claims, where="scenario")
    return "\n".join(lines) + "\n"


def teams_json(found: list[TeamOutcome], claims: list[Claim]) -> dict:
    """table.json's "teams" entry: the same rows and claims, machine-readable."""
    return {"rows": [dataclasses.asdict(r) for r in found],
            "claims": [dataclasses.asdict(c) for c in claims]}
