"""The paper's ten scenarios (docs/method.md section 13): every scenario with its baselines,
Table 1 and its claims."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from dubious_sim.experiments.reproduction.common import (
    MARK,
    Add,
    Claim,
    Experiment,
    below,
    cell,
    claims_markdown,
    fmt,
    path_cell,
)
from dubious_sim.observers import scores
from dubious_sim.planning import planner
from dubious_sim.planning.planner import Plan
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Scenario

SCENARIOS = ("fig1-legible", "fig1-decoy", "fig3a", "fig3b-decoy", "fig3b-ambiguous",
             "fig4-decoy", "fig4-ambiguous", "fig5-decoy", "fig6a", "fig6b")
"""The paper's scenarios (docs/method.md section 13), in the paper's order."""

LABELS = ("straight", "max-legible", "max-decoy", "dubious")
"""Paths per scenario, in table order."""

OVER_OPTIMISATION = ("fig1-legible", (80, 480, 700, 1000))
"""The paper's STOMP over-optimisation figure: scenario and snapshot iterations."""

# The paper's Table 1 (legibility, illeg_decoy, illeg_ambiguous), keyed by scenario, path label
# and observer name; None where the paper prints "---". Its metric code is not public, so only
# the relations between these numbers are claims (docs/method.md section 13), not the digits.
PAPER_TABLE: dict[tuple[str, str, str], tuple[float | None, float | None, float | None]] = {
    ("fig3a", "straight", "green"): (0.440, None, None),
    ("fig3a", "max-legible", "green"): (0.333, None, None),
    ("fig3a", "dubious", "green"): (0.452, None, None),
    ("fig3b-decoy", "straight", "red"): (0.440, 0.128, 0.864),
    ("fig3b-decoy", "max-decoy", "red"): (0.349, 0.189, 0.933),
    ("fig3b-decoy", "dubious", "red"): (0.266, 0.313, None),
    ("fig3b-ambiguous", "dubious", "red"): (0.0, None, 1.0),
    ("fig4-decoy", "straight", "green"): (0.438, None, None),
    ("fig4-decoy", "straight", "red"): (0.438, 0.057, 0.958),
    ("fig4-decoy", "dubious", "green"): (0.539, None, None),
    ("fig4-decoy", "dubious", "red"): (0.294, 0.021, None),
    ("fig4-ambiguous", "dubious", "green"): (0.540, None, None),
    ("fig4-ambiguous", "dubious", "red"): (0.0, None, 1.0),
    ("fig5-decoy", "straight", "all"): (0.676, 0.069, None),
    ("fig5-decoy", "dubious", "all"): (0.234, 0.086, None),
    ("fig6a", "straight", "green"): (0.431, None, None),
    ("fig6a", "straight", "red"): (0.442, 0.190, None),
    ("fig6a", "dubious", "green"): (0.390, None, None),
    ("fig6a", "dubious", "red"): (0.400, 0.227, None),
    ("fig6b", "straight", "green"): (0.442, None, None),
    ("fig6b", "straight", "red"): (0.431, 0.051, None),
    ("fig6b", "dubious", "green"): (0.369, None, None),
    ("fig6b", "dubious", "red"): (0.368, 0.152, None),
}
# The paper prints one block per figure: the straight and max-decoy rows of figure 3b and the
# straight rows of figure 4 belong to both strategies' scenarios (the paths are the same).
PAPER_TABLE |= {("fig3b-ambiguous", label, "red"): PAPER_TABLE[("fig3b-decoy", label, "red")]
                for label in ("straight", "max-decoy")}
PAPER_TABLE |= {("fig4-ambiguous", "straight", o): PAPER_TABLE[("fig4-decoy", "straight", o)]
                for o in ("green", "red")}



def run(ids: tuple[str, ...] = SCENARIOS, *,
        progress: Callable[[str], None] | None = None) -> list[Experiment]:
    """Plan every scenario and its baselines; baselines shared by scenarios are planned once."""
    cache: dict[Scenario | None, Plan | None] = {}
    experiments = []
    for scenario_id in ids:
        s = scenario_file.load(scenario_id)
        if progress is not None:
            progress(scenario_id)
        snaps = OVER_OPTIMISATION[1] if scenario_id == OVER_OPTIMISATION[0] else ()
        plans: dict[str, Plan] = {}
        for label in LABELS:
            if label == "dubious":
                found: Plan | None = planner.plan(
                    s, snapshots=[i for i in snaps if i <= s.planner.iterations])
            elif label == "straight":
                found = planner.baseline(s, label)
            else:
                key = planner.baseline_scenario(s, label)
                key = None if key is None else dataclasses.replace(key, name="",
                                                                   description="")
                if key not in cache:
                    cache[key] = planner.baseline(s, label)
                found = cache[key]
            if found is not None:
                plans[label] = found
        evaluations = {label: scores.evaluate(s, p.waypoints) for label, p in plans.items()}
        experiments.append(Experiment(scenario=s, plans=plans, evaluations=evaluations))
    return experiments



def claims(experiments: list[Experiment]) -> list[Claim]:
    """Check the paper's relations (docs/method.md section 13) on the experiments (those whose
    scenarios were run)."""
    by_id = {e.scenario.name: e for e in experiments}
    out: list[Claim] = []

    def claim(figure: str, text: str, holds: bool, detail: str) -> None:
        out.append(Claim(figure, text, bool(holds), detail))

    for check in (_claims_fig3a, _claims_fig3b_decoy, _claims_fig3b_ambiguous, _claims_fig4,
                  _claims_fig5, _claims_fig6):
        check(by_id, claim)
    return out


def _claims_fig3a(by_id: dict[str, Experiment], claim: Add) -> None:
    if "fig3a" in by_id:
        e = by_id["fig3a"]
        leg = {k: e.value(k, "green", "legibility") for k in ("dubious", "straight",
                                                              "max-legible")}
        seen = {k: int(e.value(k, "green", "visible_steps")) for k in leg}
        claim("3a", "DUBIOUS legibility > straight > max-legible (green)",
              leg["dubious"] > leg["straight"] > leg["max-legible"], fmt(leg))
        claim("3a", "max-legible grazes the region: one visible waypoint, legibility 1/3",
              seen["max-legible"] == 1 and abs(leg["max-legible"] - 1 / 3) < 1e-9,
              f"visible {seen['max-legible']}, legibility {leg['max-legible']:.3f}")
        claim("3a", "DUBIOUS stays longer in view than straight",
              seen["dubious"] > seen["straight"],
              f"visible steps dubious {seen['dubious']}, straight {seen['straight']}")


def _claims_fig3b_decoy(by_id: dict[str, Experiment], claim: Add) -> None:
    if "fig3b-decoy" in by_id:
        e = by_id["fig3b-decoy"]
        dec = {k: e.value(k, "red", "illeg_decoy") for k in ("dubious", "max-decoy", "straight")}
        claim("3b", "DUBIOUS-decoy illeg_decoy > max-decoy > straight (red)",
              dec["dubious"] > dec["max-decoy"] > dec["straight"], fmt(dec))
        leg = {k: e.value(k, "red", "legibility") for k in ("dubious", "straight")}
        claim("3b", "DUBIOUS-decoy legibility < straight (red)",
              leg["dubious"] < leg["straight"], fmt(leg))


def _claims_fig3b_ambiguous(by_id: dict[str, Experiment], claim: Add) -> None:
    if "fig3b-ambiguous" in by_id:
        e = by_id["fig3b-ambiguous"]
        seen = int(e.value("dubious", "red", "visible_steps"))
        leg, amb = e.value("dubious", "red", "legibility"), e.value("dubious", "red",
                                                                    "illeg_ambiguous")
        claim("3b", "DUBIOUS-ambiguous never enters the region (legibility 0, illeg_ambiguous 1)",
              seen == 0 and leg == 0.0 and amb == 1.0,
              f"visible {seen}, legibility {leg:.3f}, illeg_ambiguous {amb:.3f}")


def _claims_fig4(by_id: dict[str, Experiment], claim: Add) -> None:
    if "fig4-decoy" in by_id and "fig4-ambiguous" in by_id:
        dec, amb = by_id["fig4-decoy"], by_id["fig4-ambiguous"]
        straight = dec.value("straight", "green", "legibility")
        legs = {"decoy": dec.value("dubious", "green", "legibility"),
                "ambiguous": amb.value("dubious", "green", "legibility"), "straight": straight}
        claim("4", "both strategies raise the +1 observer's legibility above straight's",
              legs["decoy"] > straight and legs["ambiguous"] > straight, fmt(legs))
        seen = int(amb.value("dubious", "red", "visible_steps"))
        claim("4", "the ambiguous path never enters the -1 region", seen == 0,
              f"visible steps {seen}")
        rivals = {f"{k}": dec.value(k, "green", "legibility") for k in dec.plans}
        rivals["dubious-decoy"] = rivals.pop("dubious")
        claim("4", "the ambiguous path is the best of all for the +1 observer",
              all(legs["ambiguous"] > v for v in rivals.values()),
              fmt({"dubious-ambiguous": legs["ambiguous"], **rivals}))


def _claims_fig5(by_id: dict[str, Experiment], claim: Add) -> None:
    if "fig5-decoy" in by_id:
        e = by_id["fig5-decoy"]
        leg = {k: e.value(k, "all", "legibility") for k in ("dubious", "straight")}
        dec = {k: e.value(k, "all", "illeg_decoy") for k in ("dubious", "straight")}
        claim("5", "DUBIOUS-decoy legibility far below straight's (less than half)",
              leg["dubious"] < 0.5 * leg["straight"], fmt(leg))
        claim("5", "DUBIOUS-decoy illeg_decoy above straight's", dec["dubious"] > dec["straight"],
              fmt(dec))


def _claims_fig6(by_id: dict[str, Experiment], claim: Add) -> None:
    for fig, rise in (("fig6a", 0.02), ("fig6b", 0.0)):
        if fig not in by_id:
            continue
        e = by_id[fig]
        names = [o.name for o in e.scenario.observers]
        legs = {f"{k} {o}": e.value(k, o, "legibility") for o in names
                for k in ("dubious", "straight")}
        claim(fig[3:], "both observers' legibility drops below straight's",
              all(legs[f"dubious {o}"] < legs[f"straight {o}"] for o in names), fmt(legs))
        neg = next(o.name for o in e.scenario.observers if not o.positive)
        dec = {k: e.value(k, neg, "illeg_decoy") for k in ("dubious", "straight")}
        text = ("the negative observer's illeg_decoy rises clearly (by > 0.02) over straight's"
                if rise else "the negative observer's illeg_decoy does not fall below straight's")
        claim(fig[3:], text, dec["dubious"] - dec["straight"] > rise if rise
              else dec["dubious"] >= dec["straight"], fmt(dec))



def rows(experiments: list[Experiment]) -> list[dict]:
    """One record per scenario, path and observer: our scores beside the paper's; `below`
    (for the DUBIOUS plan) names the paths whose objective is higher than its own."""
    out = []
    for e in experiments:
        s = e.scenario
        beaten = below(e)
        for label in e.plans:
            ev = e.evaluations[label]
            for o, obs in enumerate(s.observers):
                sc = ev.scores
                first = int(sc.first_correct_step[o])
                paper = PAPER_TABLE.get((s.name, label, obs.name))
                out.append({
                    "scenario": s.name, "path": label, "strategy": e.plans[label].strategy,
                    "observer": obs.name, "motive": obs.motive,
                    "visible_steps": int(sc.visible_steps[o]),
                    "legibility": float(sc.legibility[o]),
                    "illeg_decoy": None if sc.illeg_decoy is None else float(sc.illeg_decoy[o]),
                    "illeg_ambiguous": float(sc.illeg_ambiguous[o]),
                    "first_correct_step": None if first < 0 else first,
                    "objective": float(ev.objective),
                    "paper": None if paper is None else dict(
                        zip(("legibility", "illeg_decoy", "illeg_ambiguous"), paper,
                            strict=True)),
                    "below": list(beaten) if label == "dubious" else [],
                })
    return out


def table_markdown(experiments: list[Experiment], found: list[Claim]) -> str:
    """table.md: the analogue of the paper's Table 1, then the claims with their status."""
    lines = [
        "# Reproduction of the paper's Table 1",
        "",
        "Scores per observer over what it saw (docs/method.md section 4); J is the MMLO objective "
        "of the path on",
        "the scenario's observers. `paper` columns are the paper's Table 1 where it has the",
        "entry; its metric code is not public, so compare relations, not digits (docs/method.md "
        "section 13).",
        f"{MARK} marks a DUBIOUS plan whose objective (the one its strategy names: J_decoy for",
        "decoy, J_ambiguous for ambiguous, J for auto) is below the straight line's or a",
        "baseline's.",
        "",
        "| scenario | path | observer (motive) | visible | legibility | illeg_decoy | "
        "illeg_ambiguous | J | paper leg. | paper decoy | paper amb. |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows(experiments):
        p = r["paper"] or {}
        lines.append(
            f"| {r['scenario']} | {path_cell(r)} | {r['observer']} ({r['motive']:+g}) | "
            f"{r['visible_steps']} | {r['legibility']:.3f} | {cell(r['illeg_decoy'])} | "
            f"{r['illeg_ambiguous']:.3f} | {r['objective']:.3f} | "
            f"{cell(p.get('legibility'))} | {cell(p.get('illeg_decoy'))} | "
            f"{cell(p.get('illeg_ambiguous'))} |")
    lines += claims_markdown("The paper's claims (docs/method.md section 13)", found,
                             where="fig.")
    failing = [c for c in found if not c.holds]
    if failing:
        lines += ["", "Relations that fail with the method exactly as docs/method.md sections 5-6 "
                  "define it (not "
                  "tuned to pass):", ""]
        lines += [f"- fig. {c.figure}: {c.text} — {c.detail}" for c in failing]
    return "\n".join(lines) + "\n"


def table_json(experiments: list[Experiment], found: list[Claim]) -> dict:
    """table.json: the same rows and claims, machine-readable."""
    return {"rows": rows(experiments),
            "claims": [dataclasses.asdict(c) for c in found],
            "waypoints": {e.scenario.name: {k: p.waypoints.tolist() for k, p in e.plans.items()}
                          for e in experiments}}
