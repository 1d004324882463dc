"""`plan`: a plan and its comparison with the baselines, written to plan.json."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from dubious_sim import background, folders, outputs
from dubious_sim.observers import scores
from dubious_sim.planning import direct, planner
from dubious_sim.planning.protocol import PlanLog, Planner
from dubious_sim.world.scenario import Scenario

if TYPE_CHECKING:  # the records only: the engines are imported when a job needs them
    pass

from dubious_sim.commands.common import (
    STOMP_EVENTS,
    Progress,
    ProgressCallback,
    check_work,
    default_out,
    prepared,
    report,
)
from dubious_sim.commands.options import PlanOptions


@dataclass(frozen=True)
class PlanResult:
    """What `plan` made."""

    scenario: Scenario
    """The scenario as planned: options applied, the decoy goal the plan used."""
    plan: planner.Plan
    """The plan, by the scenario's planner (`planner.method`)."""
    record: outputs.PlanRecord
    """What plan.json holds (`record.comparison`: the plan against the baselines)."""
    out: Path
    """The output folder, as given (or the default)."""
    files: tuple[Path, ...]
    """The files written, inside `out`."""
    direct: direct.DirectResult | None = None
    """The direct planner's result (status, robustness, the existing paths); None for
    DUBIOUS."""


def planner_progress(stage: str, progress: ProgressCallback | None,
                     progression: dict[int, np.ndarray] | None = None
                     ) -> Callable[[PlanLog], None] | None:
    """A planner's progress as `Progress` events of `stage`, every 2 % of its steps and at
    the last; the best path after each step kept in `progression` where the planner gives it
    (the recording's `stomp_iter` timeline of a plan without STOMP snapshots)."""
    if progress is None and progression is None:
        return None

    def advance(log: PlanLog) -> None:
        if progression is not None and log.path is not None:
            progression[log.done] = log.path
        every = max(log.total // STOMP_EVENTS, 1)
        if progress is not None and (log.done % every == 0 or log.done == log.total):
            progress(Progress(stage, log.done, log.total))

    return advance


def planning_stage(chosen: Planner, s: Scenario, *, here: bool) -> str:
    """The progress stage of a plan, saying where its existing paths are planned."""
    if chosen.needs_existing:
        return (f"{chosen.searching} on {s.name} (the paths it must beat plan in helper "
                "processes)")
    if here:
        return (f"{chosen.searching} on {s.name} (the paths it is compared with plan in a "
                "helper process)")
    return f"{chosen.searching} on {s.name} (a helper process; the paths it is compared with "\
        "follow)"


def waiting_stage(chosen: Planner) -> str:
    """The progress stage of waiting for a plan's existing paths."""
    return ("waiting for the paths it must beat" if chosen.needs_existing
            else "waiting for the paths it is compared with")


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

    The paths the plan is compared with (for a planner that must beat them, every one) are
    planned in helper processes meanwhile (`background.planning`): plan.json compares the
    plan with them.
    """
    ready = prepared(source, options)
    s, problem, chosen = ready.scenario, ready.problem, ready.planner
    check_work(s, problem.label, baselines=True)
    out = default_out(s, options.out, "-plan")
    with folders.output_folder(out, force=options.force) as work:
        stage = planning_stage(chosen, s, here=True)
        with background.planning(chosen, problem, s.planner,
                                 np.random.default_rng(s.planner.seed),
                                 progress=planner_progress(stage, progress)) as made:
            report(progress, stage)
            found = made.plan()
            report(progress, waiting_stage(chosen))
            shown = chosen.shown_with(problem, made.existing())
        used = planner.as_planned(s, found)
        evaluation = scores.evaluate(used, found.waypoints)
        record = outputs.plan_record(used, found, evaluation,
                                     comparison=comparison(used, found, evaluation, shown))
        outputs.write_atomic(work / "plan.json", outputs.plan_json(record))
    return PlanResult(scenario=used, plan=found, record=record, out=out,
                      files=(out / "plan.json",), direct=direct_details(found))


def direct_details(found: planner.Plan) -> direct.DirectResult | None:
    """The direct planner's result of a plan it made, else None."""
    return found.details if isinstance(found.details, direct.DirectResult) else None
