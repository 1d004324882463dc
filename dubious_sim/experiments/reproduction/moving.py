"""The moving observers' open and closed loops and their claim (docs/method.md section 10)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

from dubious_sim.execution import closed_loop, execute, schedule
from dubious_sim.experiments.reproduction.common import (
    Claim,
    claims_markdown,
    fmt,
)
from dubious_sim.planning import planner
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Scenario

MOVING_SCENARIOS = ("patrol-guard", "ally-alongside")
"""The shipped scenarios with moving observers whose closed-loop claim the third table checks."""

REPLAN_PERIOD = 1.0
"""The closed loops of the third table replan every this many seconds, [s]."""

LOOPS = ("open, current", "closed, current", "open, full", "closed, full")
"""The third table's runs: (loop, what the planner knows), the claim's two first."""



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
                         fmt({f"{k}": v for k, v in j.items()})))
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
