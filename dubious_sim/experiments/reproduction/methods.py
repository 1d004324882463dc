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
    unmet_cell,
)
from dubious_sim.experiments.reproduction.paper import LABELS
from dubious_sim.experiments.reproduction.worlds import WORLD_LABELS
from dubious_sim.observers import outcomes, scores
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
    unmet: tuple[str, ...] = ()
    """The observers whose outcome the plan does not meet (docs/method.md section 16)."""
    executed_unmet: tuple[str, ...] = ()
    """The same, of the simulated trajectory at N uniform times."""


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
        """The direct plan's objective minus the best existing path's within the budget whose
        outcomes hold as well as its own (rule 1's bar, outcomes first)."""
        return self.direct.objective - best_existing(self.direct)

    @property
    def rank_ok(self) -> bool:
        """Rule 1, outcomes first: no existing path within the budget ranks above the
        direct plan (meeting the outcomes where it does not, or meeting them as it does with
        a higher objective, or falling shorter of them where neither meets them)."""
        d = self.direct
        for p in d.existing:
            if not p.feasible:
                continue
            if d.shortfall > 0.0 and (p.shortfall <= 0.0 or p.shortfall < d.shortfall):
                return False
            if d.shortfall <= 0.0 and p.shortfall <= 0.0 and p.objective > d.objective:
                return False
        return True

    @property
    def price(self) -> float:
        """What the outcomes cost, at least: the best objective of an existing path within
        the budget, outcomes ignored, minus the direct plan's (0 if none is higher)."""
        best = max((p.objective for p in self.direct.existing if p.feasible),
                   default=-np.inf)
        return max(best - self.direct.objective, 0.0)


def best_existing(found: direct.DirectResult) -> float:
    """The highest objective of an existing path within the budget whose outcomes hold when
    the direct plan's do (rule 1's bar, outcomes first); with none such, -inf."""
    met = found.shortfall <= 0.0
    return max((p.objective for p in found.existing
                if p.feasible and (p.shortfall <= 0.0 or not met)), default=-np.inf)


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
            used = planner.as_planned(s, e.plans["dubious"]) if method == "dubious" else s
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
                below=outputs.compare(s, planned, compared).below,
                unmet=_unmet(used, scores.evaluate(used, paths[method])),
                executed_unmet=_unmet(used, done.executed))
        out.append(Methods(scenario=s, objective_name=found.objective_name, results=results,
                           direct=found))
    return out


def _unmet(s: Scenario, evaluation: scores.Evaluation) -> tuple[str, ...]:
    """The observers whose outcome a path does not meet."""
    met = outcomes.evaluation_margins(s, evaluation).met
    parties = (*(o.name for o in s.observers), *(t.name for t in s.teams))
    return tuple(name for name, ok in zip(parties, met, strict=True) if not ok)


def outcome_cell(r: MethodResult) -> str:
    """"met / met" (planned / executed), naming the observers otherwise."""
    return f"{unmet_cell(r.unmet)} / {unmet_cell(r.executed_unmet)}"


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

    gains = {m.scenario.name: m.gain for m in found
             if m.direct.shortfall <= 0.0 and np.isfinite(m.gain)}
    nearest = {m.scenario.name: m.direct.shortfall
               - min(p.shortfall for p in m.direct.existing if p.feasible)
               for m in found if m.direct.shortfall > 0.0}
    claim(f"rule 1: in every {where[:-1]} the direct plan ranks at least as high as every "
          "existing path within the length budget (DUBIOUS for every strategy and decoy, the "
          "baselines): outcomes met first, then the objective; where none meets them, the "
          "smallest shortfall",
          all(m.rank_ok for m in found),
          "gain over the best existing path meeting the outcomes " + fmt(gains)
          + ("; shortfall minus the smallest existing one " + fmt(nearest) if nearest
             else ""))
    met = [m.scenario.name for m in found if not m.results["direct"].unmet]
    missed = {m.scenario.name: ", ".join(m.results["direct"].unmet) for m in found
              if m.results["direct"].unmet}
    wanted = 8 if paper else len(found)
    claim(f"the direct plan meets every outcome in at least {wanted} of the {len(found)} "
          f"{where}", len(met) >= wanted,
          f"{len(met)} of {len(found)}" + ("; not met: " + ", ".join(
              f"{k} ({v})" for k, v in missed.items()) if missed else ""))
    plans = [r for m in found for r in m.results.values()]
    same = sum(r.unmet == r.executed_unmet for r in plans)
    claim("executed, the outcomes are those planned for at least 90 % of the plans (both "
          "planners)", same >= 0.9 * len(plans), f"{same} of {len(plans)}")
    prices = {m.scenario.name: m.price for m in found if m.price > 0.0}
    claim("the price of the outcomes (the best existing objective, outcomes ignored, minus "
          "the direct plan's) is reported", True, fmt(prices) if prices else "none")
    if paper:
        gained = [m.scenario.name for m in found if m.direct.shortfall <= 0.0
                  and (m.gain >= DIRECT_GAIN or not np.isfinite(m.gain))]
        claim(f"it is higher by >= {DIRECT_GAIN:g} (or meets the outcomes where no existing "
              "path does) in at least 7 of the 10", len(gained) >= 7,
              f"{len(gained)} of {len(found)}: {', '.join(gained)}")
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
                         "below": list(r.below), "outcomes_unmet": list(r.unmet),
                         "executed_outcomes_unmet": list(r.executed_unmet),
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
        "Outcomes (docs/method.md section 16) are given planned / executed, naming the",
        "observers whose outcome fails.",
        "",
        "| scenario | objective | DUBIOUS obj. | J | executed J | length ratio | outcomes | "
        "direct obj. | J | executed J | length ratio | outcomes | direct status |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for m in found:
        d, x = m.results["dubious"], m.results["direct"]
        cells = []
        for r in (d, x):
            mark = f" {MARK}" if r.below else ""
            cells.append(f"{r.objective:.3f}{mark} | {r.J:.3f} | {r.executed_J:.3f} | "
                         f"{r.length_ratio:.2f} | {outcome_cell(r)}")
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
                                            "feasible": p.feasible,
                                            "outcomes_met": p.shortfall <= 0.0}
                                           for p in m.direct.existing] for m in found},
            "waypoints": {m.scenario.name: m.results["direct"].waypoints.tolist()
                          for m in found}}
