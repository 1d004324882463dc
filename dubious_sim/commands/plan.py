"""`plan`: a plan and its comparison with the baselines, written to plan.json."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from dubious_sim import background, folders, outputs
from dubious_sim.observers import scores
from dubious_sim.planning import direct, planner, stomp
from dubious_sim.world.scenario import Scenario

if TYPE_CHECKING:  # the records only: the engines are imported when a job needs them
    pass

from dubious_sim.commands.common import (
    STOMP_EVENTS,
    Progress,
    ProgressCallback,
    check_work,
    default_out,
    label,
    load,
    report,
    stomp_progress,
)
from dubious_sim.commands.options import PlanOptions


@dataclass(frozen=True)
class PlanResult:
    """What `plan` made."""

    scenario: Scenario
    """The scenario as planned: options applied, the decoy goal the plan used."""
    plan: planner.Plan
    """The plan: DUBIOUS (for "auto", the best candidate) or the direct planner's."""
    record: outputs.PlanRecord
    """What plan.json holds (`record.comparison`: the plan against the baselines)."""
    out: Path
    """The output folder, as given (or the default)."""
    files: tuple[Path, ...]
    """The files written, inside `out`."""
    direct: direct.DirectResult | None = None
    """The direct planner's result (status, robustness, the existing paths); None for
    DUBIOUS."""


def direct_search(s: Scenario, progress: ProgressCallback | None
                   ) -> tuple[direct.Search, dict[int, np.ndarray]]:
    """The direct planner's search with progress by generation, and its best path after each
    generation (the recording's `stomp_iter` timeline shows them)."""
    stage = f"direct search on {s.name} (the paths it must beat plan in a helper process)"
    total = min(s.planner.iterations, len(direct.starting_paths(s))
                * sum(g for _, g, _ in direct.LEVELS))
    every = max(total // STOMP_EVENTS, 1)
    best: dict[int, np.ndarray] = {}

    def callback(log: direct.DirectLog) -> None:
        if log.path is not None:
            best[log.generation] = log.path
        if progress is not None and (log.generation % every == 0 or log.generation == total):
            progress(Progress(stage, log.generation, total))

    report(progress, stage)
    return direct.search(s, callback=callback), best



def direct_plan(s: Scenario, helper: background.Existing, progress: ProgressCallback | None,
                 *, meanwhile: Callable[[], object] | None = None
                 ) -> tuple[planner.Plan, direct.DirectResult, dict[str, planner.Plan],
                            dict[int, np.ndarray]]:
    """The direct plan: the search here while helper processes plan the existing paths
    (rule 1), then the decision; `meanwhile` runs between the search and the wait for them.
    Returns the plan, the result, the existing plans and the best path after each
    generation."""
    began = time.perf_counter()
    found, best = direct_search(s, progress)
    if meanwhile is not None:
        report(progress, "importing the engines")
        meanwhile()
    report(progress, "waiting for the paths the direct plan must beat")
    existing = helper.existing()
    result = direct.decide(s, found, {k: p.waypoints for k, p in existing.items()})
    return (direct.as_plan(s, result, elapsed_s=time.perf_counter() - began), result, existing,
            best)


def baselines_of(s: Scenario, existing: dict[str, planner.Plan]) -> dict[str, planner.Plan]:
    """The baselines among a direct plan's existing paths, then the DUBIOUS plan of the
    scenario's strategy ("dubious"): planned once, shared with the comparison and the
    review."""
    found = {k: existing[k] for k in planner.baseline_labels(s) if k in existing}
    return {**found, "dubious": direct.dubious_of(s, existing)}


def comparison(used: Scenario, found: planner.Plan, evaluation: scores.Evaluation,
                baselines: dict[str, planner.Plan]) -> outputs.Comparison:
    """The plan against the straight (shortest) path and the baselines, by its strategy's
    objective (docs/method.md section 8); for a direct plan against DUBIOUS too."""
    others = {k: scores.evaluate(used, p.waypoints) for k, p in baselines.items()
              if k != found.label}
    return outputs.compare(used, evaluation, others)


def plan(source: str | Path | Scenario, options: PlanOptions = PlanOptions(), *,
         progress: ProgressCallback | None = None) -> PlanResult:
    """Plan a path and write DIR/plan.json (docs/formats.md section 3).

    The baselines (and for a direct plan every path it must beat) are planned in a helper
    process meanwhile: plan.json compares the plan with them.
    """
    s = load(source, options)
    check_work(s, label(source), baselines=True)
    out = default_out(s, options.out, "-plan")
    result: direct.DirectResult | None = None
    with folders.output_folder(out, force=options.force) as work:
        if s.planner.method == "direct":
            with background.existing_in_background(s) as helpers:
                found, result, existing, _ = direct_plan(s, helpers, progress)
            baselines = baselines_of(s, existing)
        else:
            stage = f"STOMP on {s.name} (the baselines plan in a helper process)"
            every, advance = stomp_progress(stage, s.planner.iterations, progress)

            def callback(log: stomp.IterLog) -> None:
                if advance is not None and (log.iteration % every == 0
                                            or log.iteration == s.planner.iterations):
                    advance(log.iteration)

            with background.plans_in_background(s, jobs=("baselines",)) as helper:
                report(progress, stage)
                found = planner.plan(s, callback=callback)
                report(progress, "waiting for the baselines")
                baselines = helper.baselines()
        used = planner.as_planned(s, found)
        evaluation = scores.evaluate(used, found.waypoints)
        record = outputs.plan_record(used, found, evaluation, direct=result,
                                     comparison=comparison(used, found, evaluation, baselines))
        outputs.write_atomic(work / "plan.json", outputs.plan_json(record))
    return PlanResult(scenario=used, plan=found, record=record, out=out,
                      files=(out / "plan.json",), direct=result)
