"""Both planners side by side, DUBIOUS and the direct one (docs/method.md sections 8, 13), on
the paper's and the world scenarios, planned and executed, and the direct planner's claims."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dubious_sim import outputs
from dubious_sim.execution import execute, tracking
from dubious_sim.experiments.reproduction.common import (
    MARK,
    Claim,
    Experiment,
    claims_markdown,
    fmt,
)
from dubious_sim.experiments.reproduction.paper import LABELS
from dubious_sim.experiments.reproduction.worlds import WORLD_LABELS
from dubious_sim.observers import scores
from dubious_sim.planning import direct, planner
from dubious_sim.world.scenario import Scenario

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
          "gain over the best existing " + fmt(gains))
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
          "direct minus the best of them: " + (fmt(beaten) if beaten else "none such"))
    gaps = {m.scenario.name: m.results["direct"].executed_objective
            - m.results["direct"].objective for m in found}
    failing = [k for k, v in gaps.items() if abs(v) > EXECUTION_TOLERANCE]
    claim(f"rule 3: executed, the direct plan's objective is within {EXECUTION_TOLERANCE:g} of "
          "the planned one", not failing,
          "executed minus planned " + fmt(gaps) + (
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
