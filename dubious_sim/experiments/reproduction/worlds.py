"""The world scenarios (obstacles and sensors, docs/method.md section 9) and their claims."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from dubious_sim.experiments.reproduction.common import (
    MARK,
    Add,
    Claim,
    Experiment,
    cell,
    claims_markdown,
    fmt,
    path_cell,
)
from dubious_sim.experiments.reproduction.paper import outcome_text, rows
from dubious_sim.observers import scores
from dubious_sim.planning import planner
from dubious_sim.world import free_space, precomputed, scenario_file

WORLD_SCENARIOS = ("hide-behind-wall", "guarded-doorway", "warehouse")
"""The shipped world scenarios whose claims the second table checks."""

WORLD_LABELS = ("shortest", "max-legible", "max-decoy", "dubious")
"""Paths per world scenario, in table order: the shortest path replaces the straight line."""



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
        space = precomputed.of(e.scenario).space
        room = {k: float(free_space.segment_clearances(space, p.waypoints).min()
                         - space.radius) for k, p in e.plans.items()}
        claim(e.scenario.name, f"every path keeps r + {free_space.EXECUTION_MARGIN:g} m from "
              "the obstacles (collision-free with the execution margin)",
              all(free_space.collision_free(space, p.waypoints,
                                            margin=free_space.EXECUTION_MARGIN)
                  for p in e.plans.values()),
              "clearance beyond r: " + fmt(room))
    if "hide-behind-wall" in by_id:
        _world_claims_hide(by_id["hide-behind-wall"], claim)
    if "guarded-doorway" in by_id:
        _world_claims_doorway(by_id["guarded-doorway"], claim)
    if "warehouse" in by_id:
        _world_claims_warehouse(by_id["warehouse"], claim)
    return out


def _objectives(e: Experiment) -> dict[str, float]:
    return {k: float(ev.objective) for k, ev in e.evaluations.items()}


def _highest_j(e: Experiment, claim: Add) -> None:
    j = _objectives(e)
    strategy = e.plans["dubious"].strategy
    claim(e.scenario.name, f"DUBIOUS ({e.scenario.strategy}, here {strategy}) has the highest "
          "J of all paths", all(j["dubious"] > v for k, v in j.items() if k != "dubious"),
          fmt(j))


def _world_claims_hide(e: Experiment, claim: Add) -> None:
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


def _world_claims_doorway(e: Experiment, claim: Add) -> None:
    name = e.scenario.name
    decoy = {k: e.value(k, "guard", "illeg_decoy") for k in ("dubious", "shortest")}
    claim(name, "DUBIOUS-decoy raises the -1 guard's illeg_decoy above the shortest path's",
          decoy["dubious"] > decoy["shortest"], fmt(decoy))
    leg = {k: e.value(k, "guard", "legibility") for k in ("dubious", "shortest")}
    claim(name, "DUBIOUS-decoy lowers the guard's legibility below the shortest path's",
          leg["dubious"] < leg["shortest"], fmt(leg))
    _highest_j(e, claim)


def _world_claims_warehouse(e: Experiment, claim: Add) -> None:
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
        space = precomputed.of(e.scenario).space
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
        "illeg_ambiguous | J | outcome | length [m] | clearance [m] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in world_rows(experiments):
        lines.append(
            f"| {r['scenario']} | {path_cell(r)} | {r['observer']} ({r['motive']:+g}) | "
            f"{r['visible_steps']} | {r['legibility']:.3f} | {cell(r['illeg_decoy'])} | "
            f"{r['illeg_ambiguous']:.3f} | {r['objective']:.3f} | {outcome_text(r)} | "
            f"{r['length_m']:.2f} | "
            f"{r['clearance_m']:.3f} |")
    lines += claims_markdown("The world scenarios' claims", found, where="scenario")
    return "\n".join(lines) + "\n"


def world_table_json(experiments: list[Experiment], found: list[Claim]) -> dict:
    """table.json's "world" entry: the same rows and claims, machine-readable."""
    return {"rows": world_rows(experiments),
            "claims": [dataclasses.asdict(c) for c in found],
            "waypoints": {e.scenario.name: {k: p.waypoints.tolist() for k, p in e.plans.items()}
                          for e in experiments}}
