"""The paper's experiments (docs/method.md section 13): every scenario with its baselines,
Table 1 and its claims; then the world scenarios (obstacles and sensors, docs/method.md
section 9) and their claims, a second table; then both planners, DUBIOUS and the direct one
(docs/method.md section 8), side by side on all of them, planned and executed; then the moving
observers' open and closed loops and their claim (docs/method.md section 10)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dubious_sim import outputs
from dubious_sim.execution import closed_loop, execute, schedule, tracking
from dubious_sim.observers import scores
from dubious_sim.planning import direct, planner
from dubious_sim.planning.planner import Plan
from dubious_sim.world import free_space, scenario_file
from dubious_sim.world.scenario import Scenario

SCENARIOS = ("fig1-legible", "fig1-decoy", "fig3a", "fig3b-decoy", "fig3b-ambiguous",
             "fig4-decoy", "fig4-ambiguous", "fig5-decoy", "fig6a", "fig6b")
"""The paper's scenarios (docs/method.md section 13), in the paper's order."""

LABELS = ("straight", "max-legible", "max-decoy", "dubious")
"""Paths per scenario, in table order."""

WORLD_SCENARIOS = ("hide-behind-wall", "guarded-doorway", "warehouse")
"""The shipped world scenarios whose claims the second table checks."""

MOVING_SCENARIOS = ("patrol-guard", "ally-alongside")
"""The shipped scenarios with moving observers whose closed-loop claim the third table checks."""

REPLAN_PERIOD = 1.0
"""The closed loops of the third table replan every this many seconds, [s]."""

LOOPS = ("open, current", "closed, current", "open, full", "closed, full")
"""The third table's runs: (loop, what the planner knows), the claim's two first."""

WORLD_LABELS = ("shortest", "max-legible", "max-decoy", "dubious")
"""Paths per world scenario, in table order: the shortest path replaces the straight line."""

OVER_OPTIMISATION = ("fig1-legible", (80, 480, 700, 1000))
"""The paper's STOMP over-optimisation figure: scenario and snapshot iterations."""

MARK = "▼"
"""Marks a plan whose objective is below the straight (shortest) path's or a baseline's."""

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


@dataclass(frozen=True)
class Experiment:
    """One scenario with its DUBIOUS plan and baselines, all scored on its observers."""

    scenario: Scenario
    """The scenario as planned."""
    plans: dict[str, Plan]
    """Path label -> plan (labels of `LABELS` that are defined for the scenario)."""
    evaluations: dict[str, scores.Evaluation]
    """Path label -> scores on the scenario's own observers."""

    def value(self, label: str, observer: str, field: str) -> float:
        """One score of one path for one observer."""
        o = [obs.name for obs in self.scenario.observers].index(observer)
        data = getattr(self.evaluations[label].scores, field)
        return float(data[o])


@dataclass(frozen=True)
class Claim:
    """A relation the paper claims (docs/method.md section 13) and whether our reproduction shows
    it."""

    figure: str
    """Which figure it is about."""
    text: str
    """The relation, in words."""
    holds: bool
    """Whether it holds here."""
    detail: str
    """The numbers behind it."""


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


_Add = Callable[[str, str, bool, str], None]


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


def _claims_fig3a(by_id: dict[str, Experiment], claim: _Add) -> None:
    if "fig3a" in by_id:
        e = by_id["fig3a"]
        leg = {k: e.value(k, "green", "legibility") for k in ("dubious", "straight",
                                                              "max-legible")}
        seen = {k: int(e.value(k, "green", "visible_steps")) for k in leg}
        claim("3a", "DUBIOUS legibility > straight > max-legible (green)",
              leg["dubious"] > leg["straight"] > leg["max-legible"], _fmt(leg))
        claim("3a", "max-legible grazes the region: one visible waypoint, legibility 1/3",
              seen["max-legible"] == 1 and abs(leg["max-legible"] - 1 / 3) < 1e-9,
              f"visible {seen['max-legible']}, legibility {leg['max-legible']:.3f}")
        claim("3a", "DUBIOUS stays longer in view than straight",
              seen["dubious"] > seen["straight"],
              f"visible steps dubious {seen['dubious']}, straight {seen['straight']}")


def _claims_fig3b_decoy(by_id: dict[str, Experiment], claim: _Add) -> None:
    if "fig3b-decoy" in by_id:
        e = by_id["fig3b-decoy"]
        dec = {k: e.value(k, "red", "illeg_decoy") for k in ("dubious", "max-decoy", "straight")}
        claim("3b", "DUBIOUS-decoy illeg_decoy > max-decoy > straight (red)",
              dec["dubious"] > dec["max-decoy"] > dec["straight"], _fmt(dec))
        leg = {k: e.value(k, "red", "legibility") for k in ("dubious", "straight")}
        claim("3b", "DUBIOUS-decoy legibility < straight (red)",
              leg["dubious"] < leg["straight"], _fmt(leg))


def _claims_fig3b_ambiguous(by_id: dict[str, Experiment], claim: _Add) -> None:
    if "fig3b-ambiguous" in by_id:
        e = by_id["fig3b-ambiguous"]
        seen = int(e.value("dubious", "red", "visible_steps"))
        leg, amb = e.value("dubious", "red", "legibility"), e.value("dubious", "red",
                                                                    "illeg_ambiguous")
        claim("3b", "DUBIOUS-ambiguous never enters the region (legibility 0, illeg_ambiguous 1)",
              seen == 0 and leg == 0.0 and amb == 1.0,
              f"visible {seen}, legibility {leg:.3f}, illeg_ambiguous {amb:.3f}")


def _claims_fig4(by_id: dict[str, Experiment], claim: _Add) -> None:
    if "fig4-decoy" in by_id and "fig4-ambiguous" in by_id:
        dec, amb = by_id["fig4-decoy"], by_id["fig4-ambiguous"]
        straight = dec.value("straight", "green", "legibility")
        legs = {"decoy": dec.value("dubious", "green", "legibility"),
                "ambiguous": amb.value("dubious", "green", "legibility"), "straight": straight}
        claim("4", "both strategies raise the +1 observer's legibility above straight's",
              legs["decoy"] > straight and legs["ambiguous"] > straight, _fmt(legs))
        seen = int(amb.value("dubious", "red", "visible_steps"))
        claim("4", "the ambiguous path never enters the -1 region", seen == 0,
              f"visible steps {seen}")
        rivals = {f"{k}": dec.value(k, "green", "legibility") for k in dec.plans}
        rivals["dubious-decoy"] = rivals.pop("dubious")
        claim("4", "the ambiguous path is the best of all for the +1 observer",
              all(legs["ambiguous"] > v for v in rivals.values()),
              _fmt({"dubious-ambiguous": legs["ambiguous"], **rivals}))


def _claims_fig5(by_id: dict[str, Experiment], claim: _Add) -> None:
    if "fig5-decoy" in by_id:
        e = by_id["fig5-decoy"]
        leg = {k: e.value(k, "all", "legibility") for k in ("dubious", "straight")}
        dec = {k: e.value(k, "all", "illeg_decoy") for k in ("dubious", "straight")}
        claim("5", "DUBIOUS-decoy legibility far below straight's (less than half)",
              leg["dubious"] < 0.5 * leg["straight"], _fmt(leg))
        claim("5", "DUBIOUS-decoy illeg_decoy above straight's", dec["dubious"] > dec["straight"],
              _fmt(dec))


def _claims_fig6(by_id: dict[str, Experiment], claim: _Add) -> None:
    for fig, rise in (("fig6a", 0.02), ("fig6b", 0.0)):
        if fig not in by_id:
            continue
        e = by_id[fig]
        names = [o.name for o in e.scenario.observers]
        legs = {f"{k} {o}": e.value(k, o, "legibility") for o in names
                for k in ("dubious", "straight")}
        claim(fig[3:], "both observers' legibility drops below straight's",
              all(legs[f"dubious {o}"] < legs[f"straight {o}"] for o in names), _fmt(legs))
        neg = next(o.name for o in e.scenario.observers if not o.positive)
        dec = {k: e.value(k, neg, "illeg_decoy") for k in ("dubious", "straight")}
        text = ("the negative observer's illeg_decoy rises clearly (by > 0.02) over straight's"
                if rise else "the negative observer's illeg_decoy does not fall below straight's")
        claim(fig[3:], text, dec["dubious"] - dec["straight"] > rise if rise
              else dec["dubious"] >= dec["straight"], _fmt(dec))


def _fmt(values: dict[str, float]) -> str:
    return ", ".join(f"{k} {v:.3f}" for k, v in values.items())


def _path_cell(row: dict) -> str:
    """A path's label, marked when it is below the straight path or a baseline."""
    return f"{row['path']} {MARK} (below {', '.join(row['below'])})" if row["below"] \
        else row["path"]


def _cell(value: float | None) -> str:
    return "---" if value is None else f"{value:.3f}"


def below(e: Experiment) -> tuple[str, ...]:
    """The paths whose objective (the one the scenario's strategy names) is higher than the
    DUBIOUS plan's: the straight (shortest) path and the baselines, in table order."""
    others = {k: ev for k, ev in e.evaluations.items() if k != "dubious"}
    return outputs.compare(e.scenario, e.evaluations["dubious"], others).below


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


def claims_markdown(heading: str, found: list[Claim], *, where: str | None) -> list[str]:
    """table.md's lines of a group of claims: a heading with how many hold, then a table of
    each claim, whether it holds and its numbers; `where` heads a first column of each
    claim's `figure` (None: no such column)."""
    held = sum(c.holds for c in found)
    first = [] if where is None else [where]
    lines = ["", f"## {heading}: {held} of {len(found)} hold", "",
             "| " + " | ".join([*first, "claim", "holds", "numbers"]) + " |",
             "|" + "---|" * (len(first) + 3)]
    for c in found:
        cells = ([] if where is None else [c.figure]) + [
            c.text, "yes" if c.holds else "**no**", c.detail]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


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
            f"| {r['scenario']} | {_path_cell(r)} | {r['observer']} ({r['motive']:+g}) | "
            f"{r['visible_steps']} | {r['legibility']:.3f} | {_cell(r['illeg_decoy'])} | "
            f"{r['illeg_ambiguous']:.3f} | {r['objective']:.3f} | "
            f"{_cell(p.get('legibility'))} | {_cell(p.get('illeg_decoy'))} | "
            f"{_cell(p.get('illeg_ambiguous'))} |")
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


# ----------------------------------------------------------------------------------------------
# The world scenarios: obstacles and sensors


def run_world(ids: tuple[str, ...] = WORLD_SCENARIOS, *,
              progress: Callable[[str], None] | None = None) -> list[Experiment]:
    """Plan every world scenario and its baselines (shortest, max-legible, max-decoy)."""
    experiments = []
    for scenario_id in ids:
        s = scenario_file.load(scenario_id)
        if progress is not None:
            progress(scenario_id)
        plans = {label: found for label in WORLD_LABELS
                 if (found := planner.plan(s) if label == "dubious"
                     else planner.baseline(s, label)) is not None}
        used = planner.as_planned(s, plans["dubious"])
        evaluations = {label: scores.evaluate(used, p.waypoints) for label, p in plans.items()}
        experiments.append(Experiment(scenario=used, plans=plans, evaluations=evaluations))
    return experiments


def world_claims(experiments: list[Experiment]) -> list[Claim]:
    """The world scenarios' claims (docs/method.md section 13), for those that were run.

    Hiding is stated on J (strategy auto): never seen scores 1.0 against about 0.6-0.7 for a
    path in view, where J_ambiguous would barely tell hiding (1.0) from staying ambiguous in
    view (about 0.95-0.99).
    """
    by_id = {e.scenario.name: e for e in experiments}
    out: list[Claim] = []

    def claim(figure: str, text: str, holds: bool, detail: str) -> None:
        out.append(Claim(figure, text, bool(holds), detail))

    for e in experiments:
        space = free_space.free_space(e.scenario)
        room = {k: float(free_space.segment_clearances(space, p.waypoints).min()
                         - space.radius) for k, p in e.plans.items()}
        claim(e.scenario.name, f"every path keeps r + {free_space.EXECUTION_MARGIN:g} m from "
              "the obstacles (collision-free with the execution margin)",
              all(free_space.collision_free(space, p.waypoints,
                                            margin=free_space.EXECUTION_MARGIN)
                  for p in e.plans.values()),
              "clearance beyond r: " + _fmt(room))
    if "hide-behind-wall" in by_id:
        _world_claims_hide(by_id["hide-behind-wall"], claim)
    if "guarded-doorway" in by_id:
        _world_claims_doorway(by_id["guarded-doorway"], claim)
    if "warehouse" in by_id:
        _world_claims_warehouse(by_id["warehouse"], claim)
    return out


def _objectives(e: Experiment) -> dict[str, float]:
    return {k: float(ev.objective) for k, ev in e.evaluations.items()}


def _highest_j(e: Experiment, claim: _Add) -> None:
    j = _objectives(e)
    strategy = e.plans["dubious"].strategy
    claim(e.scenario.name, f"DUBIOUS ({e.scenario.strategy}, here {strategy}) has the highest "
          "J of all paths", all(j["dubious"] > v for k, v in j.items() if k != "dubious"),
          _fmt(j))


def _world_claims_hide(e: Experiment, claim: _Add) -> None:
    name = e.scenario.name
    seen = {k: int(e.value(k, "guard", "visible_steps")) for k in e.plans}
    j = _objectives(e)
    claim(name, "DUBIOUS (auto) passes behind the wall and is never seen: J = 1",
          seen["dubious"] == 0 and j["dubious"] == 1.0,
          f"visible steps {seen['dubious']}, J {j['dubious']:.3f}")
    claim(name, "the shortest path is seen by the guard: J < 1",
          seen["shortest"] > 0 and j["shortest"] < 1.0,
          f"visible steps {seen['shortest']}, J {j['shortest']:.3f}")
    _highest_j(e, claim)


def _world_claims_doorway(e: Experiment, claim: _Add) -> None:
    name = e.scenario.name
    decoy = {k: e.value(k, "guard", "illeg_decoy") for k in ("dubious", "shortest")}
    claim(name, "DUBIOUS-decoy raises the -1 guard's illeg_decoy above the shortest path's",
          decoy["dubious"] > decoy["shortest"], _fmt(decoy))
    leg = {k: e.value(k, "guard", "legibility") for k in ("dubious", "shortest")}
    claim(name, "DUBIOUS-decoy lowers the guard's legibility below the shortest path's",
          leg["dubious"] < leg["shortest"], _fmt(leg))
    _highest_j(e, claim)


def _world_claims_warehouse(e: Experiment, claim: _Add) -> None:
    name = e.scenario.name
    s = e.scenario
    # The same path with the shelves taken away: the paper's straight-line goal inference
    # (the observers here are regions, which obstacles do not occlude).
    flat = scores.evaluate(dataclasses.replace(s, obstacles=()), e.plans["shortest"].waypoints)
    ours = e.evaluations["shortest"]
    true, names = s.true_index, s.goal_names

    def final(ev: scores.Evaluation, observer: str) -> np.ndarray:
        o = [obs.name for obs in s.observers].index(observer)
        return ev.beliefs[o][np.flatnonzero(ev.visible[o])[-1]]

    by_length, by_line = final(ours, "supervisor"), final(flat, "supervisor")
    claim(name, "goal inference by path length: on the shortest path the +1 supervisor ends "
          "believing the true goal, where straight-line inference points it at another aisle",
          int(np.argmax(by_length)) == true and int(np.argmax(by_line)) != true,
          f"final P by path length {_beliefs(names, by_length)}; by straight line "
          f"{_beliefs(names, by_line)}")
    rival_length, rival_line = final(ours, "rival")[true], final(flat, "rival")[true]
    claim(name, "in the true goal's aisle the -1 rival is surer of it by path length than by "
          "straight line (shortest path)", rival_length > rival_line,
          f"final P({s.true_goal}) {rival_length:.3f} vs {rival_line:.3f}")
    _highest_j(e, claim)


def _beliefs(names: tuple[str, ...], belief: np.ndarray) -> str:
    return ", ".join(f"{n} {b:.3f}" for n, b in zip(names, belief, strict=True))


def world_rows(experiments: list[Experiment]) -> list[dict]:
    """One record per world scenario, path and observer, with the path's length and clearance."""
    out = []
    for row in rows(experiments):
        e = next(e for e in experiments if e.scenario.name == row["scenario"])
        space = free_space.free_space(e.scenario)
        path = e.plans[row["path"]].waypoints
        row = {k: v for k, v in row.items() if k != "paper"}
        row["length_m"] = float(np.hypot(*np.diff(path, axis=0).T).sum())
        row["clearance_m"] = float(free_space.segment_clearances(space, path).min()
                                   - space.radius)
        out.append(row)
    return out


def world_table_markdown(experiments: list[Experiment], found: list[Claim]) -> str:
    """The second table of table.md: the world scenarios, their paths and their claims."""
    lines = [
        "# World scenarios: obstacles and sensors",
        "",
        "Each world scenario with the shortest path in free space, the baselines planned in the",
        "same world and DUBIOUS; scores per observer as above, goal inference by path length",
        "around the obstacles; clearance is the path's smallest distance to an obstacle minus",
        "the robot's radius.",
        f"{MARK} marks a DUBIOUS plan whose objective is below the shortest path's or a "
        "baseline's.",
        "",
        "| scenario | path | observer (motive) | visible | legibility | illeg_decoy | "
        "illeg_ambiguous | J | length [m] | clearance [m] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in world_rows(experiments):
        lines.append(
            f"| {r['scenario']} | {_path_cell(r)} | {r['observer']} ({r['motive']:+g}) | "
            f"{r['visible_steps']} | {r['legibility']:.3f} | {_cell(r['illeg_decoy'])} | "
            f"{r['illeg_ambiguous']:.3f} | {r['objective']:.3f} | {r['length_m']:.2f} | "
            f"{r['clearance_m']:.3f} |")
    lines += claims_markdown("The world scenarios' claims", found, where="scenario")
    return "\n".join(lines) + "\n"


def world_table_json(experiments: list[Experiment], found: list[Claim]) -> dict:
    """table.json's "world" entry: the same rows and claims, machine-readable."""
    return {"rows": world_rows(experiments),
            "claims": [dataclasses.asdict(c) for c in found],
            "waypoints": {e.scenario.name: {k: p.waypoints.tolist() for k, p in e.plans.items()}
                          for e in experiments}}


# ----------------------------------------------------------------------------------------------
# Both planners side by side: DUBIOUS and the direct planner (docs/method.md sections 8, 13)

METHODS = ("dubious", "direct")
"""The planners compared, in table order."""

EXECUTION_TOLERANCE = direct.EXECUTION_TOLERANCE
"""Rule 3: the executed objective within this of the planned one."""

DIRECT_GAIN = 0.02
"""The gain over the best existing path that counts as strictly better."""


@dataclass(frozen=True)
class MethodResult:
    """One planner's plan for one scenario: planned and executed (docs/method.md section 8)."""

    method: str
    """"dubious" or "direct"."""
    waypoints: np.ndarray
    """The plan, shape (N, 2), [m]."""
    objective: float
    """The objective its strategy names (`Comparison.objective_name`), planned."""
    J: float
    """J (paper eq. 6), planned."""
    executed_objective: float
    """The same objective of the simulated trajectory at N uniform times."""
    executed_J: float
    """J of the simulated trajectory at N uniform times."""
    length_ratio: float
    """L / L_0."""
    contacts: int
    """Simulation steps with a robot-obstacle contact (0 without obstacles)."""
    below: tuple[str, ...]
    """The straight (shortest) path and the baselines (and for direct, DUBIOUS) whose
    objective is higher than this plan's."""


@dataclass(frozen=True)
class Methods:
    """One scenario planned by both planners."""

    scenario: Scenario
    """The scenario as planned."""
    objective_name: str
    """The objective its strategy names: "J_decoy", "J_ambiguous" or "J"."""
    results: dict[str, MethodResult]
    """Method -> its plan, in `METHODS` order."""
    direct: direct.DirectResult
    """The direct planner's result: status, robustness, every existing path compared."""

    @property
    def gain(self) -> float:
        """The direct plan's objective minus the best existing path's within the budget."""
        return self.direct.objective - best_existing(self.direct)


def best_existing(found: direct.DirectResult) -> float:
    """The highest objective of an existing path within the budget (rule 1's bar)."""
    return max((p.objective for p in found.existing if p.feasible), default=-np.inf)


def run_methods(experiments: list[Experiment], *,
                progress: Callable[[str], None] | None = None) -> list[Methods]:
    """Plan each experiment's scenario with the direct planner too and execute both plans.

    The direct planner is compared (rule 1) with every path the tool makes: the experiment's
    own DUBIOUS plan and baselines, and DUBIOUS for every other strategy and decoy, each
    planned once for scenarios that share them (fig. 3b and 4 share their map and observers).
    """
    cache: dict[tuple[Scenario, str, str | None], np.ndarray] = {}
    out = []
    for e in experiments:
        s = e.scenario
        if progress is not None:
            progress(s.name)
        found = direct.optimise(s, existing=_existing(e, cache))
        paths = {"dubious": e.plans["dubious"].waypoints, "direct": found.path}
        model = tracking.build_model(s) if s.obstacles else None
        others = {k: ev for k, ev in e.evaluations.items() if k != "dubious"}
        results = {}
        for method in METHODS:
            planned = scores.evaluate(s, paths[method])
            done = execute.execute(s, paths[method], model=model)
            compared = others | ({"dubious": e.evaluations["dubious"]} if method == "direct"
                                 else {})
            results[method] = MethodResult(
                method=method, waypoints=paths[method],
                objective=float(planned.objectives.of_strategy(s.strategy)),
                J=float(planned.objective),
                executed_objective=float(done.executed.objectives.of_strategy(s.strategy)),
                executed_J=float(done.executed.objective),
                length_ratio=float(planned.length_ratio), contacts=int(done.summary.contacts),
                below=outputs.compare(s, planned, compared).below)
        out.append(Methods(scenario=s, objective_name=found.objective_name, results=results,
                           direct=found))
    return out


def _existing(e: Experiment, cache: dict[tuple[Scenario, str, str | None], np.ndarray]
              ) -> dict[str, np.ndarray]:
    """Every path the direct planner must beat for the experiment's scenario: its DUBIOUS
    plan (bit for bit the same as that candidate's), its baselines and the other candidates."""
    s = e.scenario
    shared = dataclasses.replace(s, name="", description="", strategy="auto")
    dubious = e.plans["dubious"]
    cache[(shared, dubious.strategy, dubious.decoy_goal)] = dubious.waypoints
    paths: dict[str, np.ndarray] = {}
    for strategy, decoy in planner.candidates(shared):
        key = (shared, strategy, decoy)
        if key not in cache:
            cache[key] = planner.search(s, strategy=strategy, decoy_goal=decoy).waypoints
        paths[direct.dubious_label(strategy, decoy)] = cache[key]
    return paths | {k: p.waypoints for k, p in e.plans.items() if k != "dubious"}


def method_claims(found: list[Methods], *, paper: bool) -> list[Claim]:
    """What holds about the direct planner (docs/method.md section 13), over the scenarios
    given; `paper` adds the claims stated for the ten paper scenarios."""
    out: list[Claim] = []
    where = "paper scenarios" if paper else "world scenarios"

    def claim(text: str, holds: bool, detail: str) -> None:
        out.append(Claim("direct", text, bool(holds), detail))

    gains = {m.scenario.name: m.gain for m in found}
    claim(f"rule 1: in every {where[:-1]} the direct plan's objective is at least that of "
          "every existing path within the length budget (DUBIOUS for every strategy and "
          "decoy, the baselines)", all(g >= 0.0 for g in gains.values()),
          "gain over the best existing " + _fmt(gains))
    if paper:
        gained = [k for k, g in gains.items() if g >= DIRECT_GAIN]
        claim(f"it is higher by >= {DIRECT_GAIN:g} in at least 7 of the 10",
              len(gained) >= 7, f"{len(gained)} of {len(gains)}: {', '.join(gained)}")
    baselines = (set(LABELS) | set(WORLD_LABELS)) - {"dubious"}
    beaten = {m.scenario.name: m.results["direct"].objective
              - max(p.objective for p in m.direct.existing if p.label in baselines)
              for m in found if m.results["dubious"].below}
    claim("where DUBIOUS's objective is below the straight (shortest) path's or a baseline's, "
          "the direct plan is above all of them", all(v > 0.0 for v in beaten.values()),
          "direct minus the best of them: " + (_fmt(beaten) if beaten else "none such"))
    gaps = {m.scenario.name: m.results["direct"].executed_objective
            - m.results["direct"].objective for m in found}
    failing = [k for k, v in gaps.items() if abs(v) > EXECUTION_TOLERANCE]
    claim(f"rule 3: executed, the direct plan's objective is within {EXECUTION_TOLERANCE:g} of "
          "the planned one", not failing,
          "executed minus planned " + _fmt(gaps) + (
              "; fails where the planner kept an existing path: " + ", ".join(
                  f"{k} ({next(m for m in found if m.scenario.name == k).direct.source})"
                  for k in failing) if failing else ""))
    if not paper:
        contacts = {m.scenario.name: m.results["direct"].contacts for m in found}
        claim("around obstacles the direct plan executes without contact",
              all(v == 0 for v in contacts.values()),
              "contacts " + ", ".join(f"{k} {v}" for k, v in contacts.items()))
        hide = next((m for m in found if m.scenario.name == "hide-behind-wall"), None)
        if hide is not None:
            guard = [o.name for o in hide.scenario.observers].index("guard")
            seen = int(scores.evaluate(hide.scenario, hide.results["direct"].waypoints)
                       .scores.visible_steps[guard])
            claim("hide-behind-wall: the direct plan (auto) hides behind the wall, never seen: "
                  "J = 1", seen == 0 and hide.results["direct"].J == 1.0,
                  f"visible steps {seen}, J {hide.results['direct'].J:.3f}")
    return out


def methods_rows(found: list[Methods]) -> list[dict]:
    """One record per scenario and planner: planned and executed objectives and lengths."""
    rows = []
    for m in found:
        for method, r in m.results.items():
            rows.append({"scenario": m.scenario.name, "method": method,
                         "strategy": m.scenario.strategy, "objective_name": m.objective_name,
                         "objective": r.objective, "J": r.J,
                         "executed_objective": r.executed_objective, "executed_J": r.executed_J,
                         "length_ratio": r.length_ratio, "contacts": r.contacts,
                         "below": list(r.below),
                         "status": "dubious" if method == "dubious"
                         else m.direct.status.name.lower(),
                         "robustness": None if method == "dubious" else m.direct.robustness})
    return rows


def methods_markdown(found: list[Methods], claimed: list[Claim], *, title: str) -> str:
    """A table of both planners per scenario (a column group per method: objective, J,
    executed J, length ratio), then the claims about the direct planner."""
    lines = [
        f"# {title}: DUBIOUS and the direct planner",
        "",
        "Per scenario the objective its strategy names (decoy: J_decoy, ambiguous: J_ambiguous,",
        "auto: J), J, the executed J (the simulated trajectory at N uniform times) and the",
        f"length ratio L / L_0, for each planner. {MARK} marks a plan whose objective is below "
        "the",
        "straight (shortest) path's or a baseline's (the direct plan: or DUBIOUS's). The direct",
        "status says whether its own path won or rule 1 kept an existing one.",
        "",
        "| scenario | objective | DUBIOUS obj. | J | executed J | length ratio | direct obj. | "
        "J | executed J | length ratio | direct status |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for m in found:
        d, x = m.results["dubious"], m.results["direct"]
        cells = []
        for r in (d, x):
            mark = f" {MARK}" if r.below else ""
            cells.append(f"{r.objective:.3f}{mark} | {r.J:.3f} | {r.executed_J:.3f} | "
                         f"{r.length_ratio:.2f}")
        status = m.direct.status.name.lower()
        if m.direct.status is direct.Status.KEPT_EXISTING:
            status += f" ({m.direct.source})"
        lines.append(f"| {m.scenario.name} | {m.objective_name} | {cells[0]} | {cells[1]} | "
                     f"{status} |")
    lines += claims_markdown("The direct planner's claims", claimed, where=None)
    return "\n".join(lines) + "\n"


def methods_json(found: list[Methods], claimed: list[Claim]) -> dict:
    """table.json's entry for both planners: rows, claims and the direct plans' waypoints and
    the existing paths each was compared with."""
    return {"rows": methods_rows(found),
            "claims": [dataclasses.asdict(c) for c in claimed],
            "existing": {m.scenario.name: [{"label": p.label, "objective": p.objective,
                                            "length_ratio": p.length_ratio,
                                            "feasible": p.feasible}
                                           for p in m.direct.existing] for m in found},
            "waypoints": {m.scenario.name: m.results["direct"].waypoints.tolist()
                          for m in found}}


# ----------------------------------------------------------------------------------------------
# Moving observers: open and closed loops (docs/method.md section 10)


@dataclass(frozen=True)
class LoopRun:
    """One execution of a moving scenario, scored against the observers as they move."""

    executed_objective: float
    """J of the executed trajectory at N uniform times (docs/method.md section 11)."""
    executed_objectives: dict[str, float | None]
    """{J, J_decoy, J_ambiguous} of the executed trajectory."""
    duration_s: float
    """How long the robot took, [s] (the schedule's T unless it slipped)."""
    replans: int
    """Replans made (0 in an open loop)."""


@dataclass(frozen=True)
class LoopExperiment:
    """A moving scenario run open and closed loop, with both kinds of observer knowledge."""

    scenario: Scenario
    """The scenario on its schedule (its file's observer knowledge)."""
    runs: dict[str, LoopRun]
    """`LOOPS` label -> the run."""


def run_moving(ids: tuple[str, ...] = MOVING_SCENARIOS, *, period: float = REPLAN_PERIOD,
               progress: Callable[[str], None] | None = None) -> list[LoopExperiment]:
    """Each moving scenario planned at t = 0 and executed open loop, then in a closed loop that
    replans every `period`, once with observer knowledge "current" and once "full"."""
    experiments = []
    for scenario_id in ids:
        s = schedule.scheduled(scenario_file.load(scenario_id))
        if progress is not None:
            progress(scenario_id)
        runs = {}
        for knowledge in ("current", "full"):
            known = dataclasses.replace(s, observer_knowledge=knowledge)
            found = planner.plan(known)
            opened = execute.execute(known, found.waypoints).summary
            closed = closed_loop.run(known, found, period=period).summary
            for loop, summary in (("open", opened), ("closed", closed)):
                assert summary.executed_objective is not None
                assert summary.executed_objectives is not None
                runs[f"{loop}, {knowledge}"] = LoopRun(
                    executed_objective=summary.executed_objective,
                    executed_objectives=summary.executed_objectives,
                    duration_s=summary.duration_s, replans=summary.replans)
        experiments.append(LoopExperiment(scenario=s, runs=runs))
    return experiments


def moving_claims(experiments: list[LoopExperiment]) -> list[Claim]:
    """docs/method.md section 10's claim, per scenario: with observer knowledge "current" the
    closed loop's executed J is at least the open loop's ("full" reported beside them)."""
    out = []
    for e in experiments:
        j = {k: r.executed_objective for k, r in e.runs.items()}
        out.append(Claim(e.scenario.name, "with observer knowledge \"current\", the closed loop's "
                         "executed J >= the open loop's (\"full\": the informed reference)",
                         bool(j["closed, current"] >= j["open, current"]),
                         _fmt({f"{k}": v for k, v in j.items()})))
    return out


def moving_rows(experiments: list[LoopExperiment]) -> list[dict]:
    """One record per moving scenario and run."""
    return [{"scenario": e.scenario.name, "run": label,
             "loop": label.split(", ")[0], "knowledge": label.split(", ")[1],
             "executed_objective": r.executed_objective,
             "executed_objectives": r.executed_objectives,
             "duration_s": r.duration_s, "replans": r.replans,
             "scheduled_duration_s": e.scenario.duration}
            for e in experiments for label, r in e.runs.items()]


def moving_table_markdown(experiments: list[LoopExperiment], found: list[Claim]) -> str:
    """The third table of table.md: the moving observers' open and closed loops."""
    lines = [
        "# Moving observers: open and closed loop",
        "",
        "Each scenario planned at t = 0 and executed open loop, and in a closed loop that",
        f"replans every {REPLAN_PERIOD:g} s; the planner knowing every keyframe (\"full\") or "
        "assuming",
        "each observer holds its pose from the planning time on (\"current\"). Executed J: the",
        "simulated robot at N uniform times, scored against the observers as they really move.",
        "",
        "| scenario | run | executed J | duration [s] | schedule [s] | replans |",
        "|---|---|---|---|---|---|",
    ]
    for r in moving_rows(experiments):
        lines.append(f"| {r['scenario']} | {r['run']} | {r['executed_objective']:.3f} | "
                     f"{r['duration_s']:.2f} | {r['scheduled_duration_s']:.2f} | "
                     f"{r['replans']} |")
    lines += claims_markdown("The closed loop's claim", found, where="scenario")
    return "\n".join(lines) + "\n"


def moving_table_json(experiments: list[LoopExperiment], found: list[Claim]) -> dict:
    """table.json's "moving" entry: the same rows and claims, machine-readable."""
    return {"rows": moving_rows(experiments),
            "claims": [dataclasses.asdict(c) for c in found]}

