"""The observer models group of `reproduce`: plans made under Dragan's observer, scored under
every observer model, and plans made robust to several models (docs/method.md sections 13, 15).

Transfer: each method's plan (the baselines, DUBIOUS, the direct planner) of a paper or world
scenario, by its strategy's objective with every observer under each model of
`TRANSFER_MODELS`, and whether the methods' ranking under `dragan` survives. Robustness: the
direct planner with `[planner] observer_models = ROBUST_MODELS` and `robust = "worst"`, against
the dragan-only direct plan, compared (rule 1) with the same existing paths, which are not
planned again.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from dubious_sim.experiments.reproduction.common import Claim, Experiment, claims_markdown
from dubious_sim.experiments.reproduction.methods import Methods
from dubious_sim.observers.objectives import OBJECTIVE_OF_STRATEGY
from dubious_sim.planning import direct, robust
from dubious_sim.world.scenario import Scenario

TRANSFER_MODELS = ("dragan", "dragan:beta=2", "cost_difference", "heading", "last_k")
"""The models every plan is scored under; the first is the one the plans were made under."""
ROBUST_MODELS = ("dragan", "cost_difference", "heading")
"""The models the robust plans are made for (docs/method.md section 15)."""
ROBUST_GAIN = 0.02
"""The goal: the robust plan's worst case this much above the dragan-only plan's ..."""
ROBUST_SCENARIOS_NEEDED = 7
"""... on at least this many of the paper's ten scenarios ..."""
ROBUST_LOSS = 0.01
"""... and never below it by more than this."""
TIE = 1e-9
"""Objectives closer than this are a tie in a ranking."""


@dataclass(frozen=True)
class Transfer:
    """One scenario's plans under every model."""

    scenario: Scenario
    """The scenario as planned (every observer under dragan)."""
    objective_name: str
    """The objective its strategy names."""
    methods: tuple[str, ...]
    """The plans' labels, in table order."""
    models: tuple[str, ...]
    """The models, the planners' own first."""
    values: np.ndarray
    """The objective of each plan under each model, shape (methods, models)."""

    def swapped(self, model: int) -> int:
        """Pairs of methods that `dragan` orders strictly one way and `model` the other."""
        a, b = self.values[:, 0], self.values[:, model]
        da, db = a[:, None] - a[None], b[:, None] - b[None]
        return int(((da > TIE) & (db < -TIE)).sum())

    def survives(self, model: int) -> bool:
        """True when no pair of methods changes order (ties excepted)."""
        return self.swapped(model) == 0


def transfer(experiments: Sequence[Experiment], methods: Sequence[Methods], *,
             models: tuple[str, ...] = TRANSFER_MODELS) -> list[Transfer]:
    """Each experiment's plans and its direct plan, scored under every model.

    Args:
        experiments: the paper's (or the world's) experiments, with their plans.
        methods: the same scenarios' direct plans (`run_methods`), in any order.
        models: the models, "NAME" or "NAME:k=v,...".
    """
    directs = {m.scenario.name: m.results["direct"].waypoints for m in methods}
    parsed = robust.planning_models(models)
    out = []
    for e in experiments:
        s = e.scenario
        paths = {label: p.waypoints for label, p in e.plans.items()}
        if s.name in directs:
            paths["direct"] = directs[s.name]
        values, _ = robust.objectives_under_models(s, np.stack(list(paths.values())), parsed)
        out.append(Transfer(scenario=s, objective_name=OBJECTIVE_OF_STRATEGY[s.strategy],
                            methods=tuple(paths), models=models, values=values.T))
    return out


@dataclass(frozen=True)
class RobustPlan:
    """One scenario's robust plan beside its dragan-only direct plan."""

    scenario: Scenario
    """The scenario (every observer under dragan)."""
    models: tuple[str, ...]
    """The models the robust plan is made for."""
    plain: np.ndarray
    """The dragan-only direct plan's objective under each model, shape (models,)."""
    robust: np.ndarray
    """The robust plan's objective under each model, shape (models,)."""
    source: str
    """"direct", or the existing path the robust planner kept."""
    waypoints: np.ndarray
    """The robust plan, shape (N, 2), [m]."""

    @property
    def gain(self) -> float:
        """Worst case of the robust plan minus the dragan-only plan's."""
        return float(self.robust.min() - self.plain.min())

    @property
    def dragan_lost(self) -> float:
        """What robustness costs under dragan: the dragan-only plan's objective minus the
        robust plan's."""
        return float(self.plain[0] - self.robust[0])


def run_robust(methods: Sequence[Methods], *, models: tuple[str, ...] = ROBUST_MODELS,
               mode: str = "worst", progress: Callable[[str], None] | None = None
               ) -> list[RobustPlan]:
    """The direct planner made robust to `models` for each scenario of `methods`, compared
    (rule 1) with the same existing paths as its dragan-only plan."""
    parsed = robust.planning_models(models)
    out = []
    for m in methods:
        s = m.scenario
        if progress is not None:
            progress(s.name)
        settings = dataclasses.replace(s.planner, method="direct", observer_models=models,
                                       robust=mode)
        existing = {p.label: p.waypoints for p in m.direct.existing}
        found = direct.optimise(dataclasses.replace(s, planner=settings), existing=existing)
        both, _ = robust.objectives_under_models(
            s, np.stack([m.results["direct"].waypoints, found.path]), parsed)
        out.append(RobustPlan(scenario=s, models=models, plain=both[:, 0], robust=both[:, 1],
                              source=found.source, waypoints=found.path))
    return out


def robust_claims(plans: Sequence[RobustPlan]) -> list[Claim]:
    """The goal of docs/method.md section 15 as two claims: the robust plan's worst case
    higher by `ROBUST_GAIN` on `ROBUST_SCENARIOS_NEEDED` scenarios, and never lower by more
    than `ROBUST_LOSS`."""
    higher = [p.scenario.name for p in plans if p.gain >= ROBUST_GAIN]
    worst = min(plans, key=lambda p: p.gain, default=None)
    lost = [p.dragan_lost for p in plans]
    return [
        Claim("robust", f"the robust plan's worst case beats the dragan-only plan's by >= "
              f"{ROBUST_GAIN} on >= {ROBUST_SCENARIOS_NEEDED} of the paper's scenarios",
              len(higher) >= min(ROBUST_SCENARIOS_NEEDED, len(plans)),
              f"{len(higher)} of {len(plans)} ({', '.join(higher) or 'none'})"),
        Claim("robust", f"the robust plan's worst case is never below the dragan-only plan's "
              f"by more than {ROBUST_LOSS}",
              worst is None or worst.gain >= -ROBUST_LOSS,
              "none" if worst is None else f"smallest change {worst.gain:+.3f} "
              f"({worst.scenario.name}); dragan objective lost: median "
              f"{float(np.median(lost)):+.3f}, largest {max(lost):+.3f}")]


def _cell(value: float) -> str:
    return f"{value:.3f}"


def transfer_markdown(found: Sequence[Transfer], *, title: str) -> str:
    """The transfer table of one group of scenarios, for table.md."""
    if not found:
        return ""
    models = found[0].models
    lines = [f"## Plans made under dragan, scored under every model: {title}", "",
             "Each plan's objective (its strategy's) with every observer under each model "
             "(docs/method.md section 15); the last row of each scenario says whether the "
             "methods' ranking under dragan survives (pairs swapped).", "",
             "| scenario | objective | plan | " + " | ".join(models) + " |",
             "|---|---|---|" + "---|" * len(models)]
    for t in found:
        for i, label in enumerate(t.methods):
            lines.append(f"| {t.scenario.name} | {t.objective_name} | {label} | "
                         + " | ".join(_cell(v) for v in t.values[i]) + " |")
        lines.append(f"| {t.scenario.name} | | ranking survives | " + " | ".join(
            "yes" if t.survives(k) else f"no ({t.swapped(k)})" for k in range(len(models)))
            + " |")
    kept = [sum(t.survives(k) for t in found) for k in range(len(models))]
    lines += ["", "Ranking survives on " + ", ".join(
        f"{n} of {len(found)} under {m}" for n, m in zip(kept[1:], models[1:], strict=True))
        + ".", ""]
    return "\n".join(lines)


def transfer_json(found: Sequence[Transfer]) -> list[dict]:
    """The transfer table's rows, for table.json."""
    return [{"scenario": t.scenario.name, "objective": t.objective_name,
             "models": list(t.models),
             "plans": {label: dict(zip(t.models, map(float, t.values[i]), strict=True))
                       for i, label in enumerate(t.methods)},
             "ranking_survives": {m: t.survives(k) for k, m in enumerate(t.models)},
             "pairs_swapped": {m: t.swapped(k) for k, m in enumerate(t.models)}}
            for t in found]


def robust_markdown(plans: Sequence[RobustPlan], found: list[Claim]) -> str:
    """The robust-planning table and its claims, for table.md."""
    if not plans:
        return ""
    models = plans[0].models
    lines = ["## Robust direct plans (worst case over " + ", ".join(models) + ")", "",
             "The direct planner with `[planner] observer_models` and `robust = \"worst\"` "
             "beside its dragan-only plan (docs/method.md section 15): each plan's objective "
             "under each model, the worst cases, and the dragan objective robustness costs.",
             "", "| scenario | plan | " + " | ".join(models) + " | worst | gain | dragan lost |",
             "|---|---|" + "---|" * len(models) + "---|---|---|"]
    for p in plans:
        lines.append(f"| {p.scenario.name} | dragan-only | "
                     + " | ".join(_cell(v) for v in p.plain) + f" | {_cell(p.plain.min())} | | |")
        lines.append(f"| {p.scenario.name} | robust ({p.source}) | "
                     + " | ".join(_cell(v) for v in p.robust)
                     + f" | {_cell(p.robust.min())} | {p.gain:+.3f} | {p.dragan_lost:+.3f} |")
    lines += claims_markdown("Robust planning's claims", found, where=None)
    return "\n".join([*lines, ""])


def robust_json(plans: Sequence[RobustPlan], found: list[Claim]) -> dict:
    """The robust-planning table and its claims, for table.json."""
    return {"models": list(plans[0].models) if plans else [],
            "claims": [dataclasses.asdict(c) for c in found],
            "rows": [{"scenario": p.scenario.name, "source": p.source,
                      "dragan_only": dict(zip(p.models, map(float, p.plain), strict=True)),
                      "robust": dict(zip(p.models, map(float, p.robust), strict=True)),
                      "gain": p.gain, "dragan_lost": p.dragan_lost} for p in plans]}
