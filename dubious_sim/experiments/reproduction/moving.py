"""The moving observers' open and closed loops and their claim (docs/method.md section 10)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

from dubious_sim.execution import closed_loop, execute, prepare
from dubious_sim.experiments.reproduction.common import (
    Claim,
    claims_markdown,
    fmt,
    unmet_cell,
)
from dubious_sim.planning import planner, registry
from dubious_sim.planning.problem import Problem
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Scenario

MOVING_SCENARIOS = ("patrol-guard", "ally-alongside", "sweeping-guard", "reactive-guard")
"""The shipped scenarios with moving observers whose closed-loop claim the third table checks."""

REPLAN_PERIOD = 1.0
"""The closed loops of the third table replan every this many seconds, [s]."""

LOOPS = ("open, current", "closed, current", "open, forecast", "closed, forecast",
         "open, full", "closed, full")
"""The third table's runs: (loop, what the planner knows)."""

FORECAST_GAIN = 0.02
"""The forecast claim: the closed loop with "forecast" executes at least the open loop's J plus
this on most moving scenarios ..."""
FORECAST_LOSS = 0.01
"""... and never less than the open loop's J minus this."""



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
    executed_unmet: tuple[str, ...] = ()
    """The observers whose executed outcome fails (docs/method.md section 16)."""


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
        s = prepare.prepare(scenario_file.load(scenario_id),
                            label=f"{scenario_id}.toml").scenario
        if progress is not None:
            progress(scenario_id)
        runs = {}
        current = dataclasses.replace(s, observer_knowledge="current")
        for knowledge in ("current", "forecast", "full"):
            known = dataclasses.replace(s, observer_knowledge=knowledge)
            if knowledge == "forecast":
                # At t = 0 nothing is seen: "forecast" holds each observer, as "current"
                # does, so the open loop is the same plan, carried out the same way.
                assert planner.known_scenario(known, 0.0).observers == \
                    planner.known_scenario(current, 0.0).observers
            else:
                found = planner.plan(known)
                opened = execute.execute(known, found.waypoints).summary
            closed = closed_loop.run(Problem(known, f"{scenario_id}.toml"), found,
                                     planner=registry.planner_for("dubious"),
                                     period=period).summary
            for loop, summary in (("open", opened), ("closed", closed)):
                assert summary.executed_objective is not None
                assert summary.executed_objectives is not None
                runs[f"{loop}, {knowledge}"] = LoopRun(
                    executed_objective=summary.executed_objective,
                    executed_objectives=summary.executed_objectives,
                    duration_s=summary.duration_s, replans=summary.replans,
                    executed_unmet=tuple(k for k, o in (summary.executed_outcomes or {}).items()
                                         if not o["met"]))
        experiments.append(LoopExperiment(scenario=s, runs=runs))
    return experiments


def moving_claims(experiments: list[LoopExperiment]) -> list[Claim]:
    """docs/method.md section 10's claims, per scenario: with observer knowledge "current" the
    closed loop's executed J is at least the open loop's; with "forecast" at least the open
    loop's + `FORECAST_GAIN`, and never below it by more than `FORECAST_LOSS`; with "full" at
    least the closed loop with "forecast" (the informed reference). Then over the scenarios
    whose observers move predictably (none reacts): the forecast gain on most (more than
    half) and the loss bound on every one."""
    out = []
    gains, bounded = [], []
    for e in experiments:
        j = {k: r.executed_objective for k, r in e.runs.items()}
        detail = fmt({f"{k}": v for k, v in j.items()})
        out.append(Claim(e.scenario.name, "with observer knowledge \"current\", the closed loop's "
                         "executed J >= the open loop's (\"full\": the informed reference)",
                         bool(j["closed, current"] >= j["open, current"]), detail))
        gain = j["closed, forecast"] - j["open, forecast"]
        if not any(o.reactive for o in e.scenario.observers):  # moves predictably
            gains.append(bool(gain >= FORECAST_GAIN))
            bounded.append(bool(gain >= -FORECAST_LOSS))
        out.append(Claim(e.scenario.name, "with observer knowledge \"forecast\", the closed "
                         f"loop's executed J >= the open loop's + {FORECAST_GAIN:g}",
                         bool(gain >= FORECAST_GAIN), f"gain {gain:+.4f}; {detail}"))
        out.append(Claim(e.scenario.name, "with observer knowledge \"full\", the closed loop's "
                         "executed J >= the closed loop's with \"forecast\" (the upper "
                         "reference)", bool(j["closed, full"] >= j["closed, forecast"]), detail))
    if gains:
        out.append(Claim("predictable", f"\"forecast\": on the scenarios whose observers do not "
                         f"react, the closed loop gains >= {FORECAST_GAIN:g} on most and never "
                         f"loses more than {FORECAST_LOSS:g}",
                         bool(2 * sum(gains) > len(gains) and all(bounded)),
                         f"gains on {sum(gains)} of {len(gains)}; within the loss bound on "
                         f"{sum(bounded)} of {len(bounded)}"))
    return out


def moving_rows(experiments: list[LoopExperiment]) -> list[dict]:
    """One record per moving scenario and run."""
    return [{"scenario": e.scenario.name, "run": label,
             "loop": label.split(", ")[0], "knowledge": label.split(", ")[1],
             "executed_objective": r.executed_objective,
             "executed_objectives": r.executed_objectives,
             "duration_s": r.duration_s, "replans": r.replans,
             "executed_outcomes_unmet": list(r.executed_unmet),
             "scheduled_duration_s": e.scenario.duration}
            for e in experiments for label, r in e.runs.items()]


def moving_table_markdown(experiments: list[LoopExperiment], found: list[Claim]) -> str:
    """The third table of table.md: the moving observers' open and closed loops."""
    lines = [
        "# Moving observers: open and closed loop",
        "",
        "Each scenario planned at t = 0 and executed open loop, and in a closed loop that",
        f"replans every {REPLAN_PERIOD:g} s; the planner knowing every keyframe (\"full\"), "
        "assuming",
        "each observer holds its pose from the planning time on (\"current\"), or forecasting it",
        "from the poses seen so far (\"forecast\"; held at t = 0). Executed J: the",
        "simulated robot at N uniform times, scored against the observers as they really move.",
        "",
        "Executed outcome: whether each observer ends as the strategy promises (docs/method.md",
        "section 16), naming those that do not.",
        "",
        "| scenario | run | executed J | executed outcome | duration [s] | schedule [s] | "
        "replans |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in moving_rows(experiments):
        outcome = unmet_cell(r["executed_outcomes_unmet"])
        lines.append(f"| {r['scenario']} | {r['run']} | {r['executed_objective']:.3f} | "
                     f"{outcome} | {r['duration_s']:.2f} | {r['scheduled_duration_s']:.2f} | "
                     f"{r['replans']} |")
    lines += claims_markdown("The closed loop's claim", found, where="scenario")
    return "\n".join(lines) + "\n"


def moving_table_json(experiments: list[LoopExperiment], found: list[Claim]) -> dict:
    """table.json's "moving" entry: the same rows and claims, machine-readable."""
    return {"rows": moving_rows(experiments),
            "claims": [dataclasses.asdict(c) for c in found]}
