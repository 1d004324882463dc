"""The closed loop's own replans: what `replan_ms` in tracking.json measures, timed where it
happens (docs/method.md section 10).

For `dubious-sim bench --loop`: each shipped scenario with a moving observer is planned at its
own settings (the paper's N = 40, 1000 iterations) and carried out in a closed loop replanning
every second, as `run --replan 1` does; every replan's wall time is collected (re-optimising
the rest, and timing it). One loop first warms up (it loads the compiled kernels); the median
and the maximum are over the replans of `repeats` loops after it.
"""

from __future__ import annotations

import statistics
import time

from dubious_sim.execution import closed_loop, schedule, tracking
from dubious_sim.planning import planner, registry
from dubious_sim.planning.problem import Problem
from dubious_sim.world import scenario_file

PERIOD = 1.0
"""The loops replan every this many seconds, [s] (`run --replan 1`)."""


def moving_scenarios() -> tuple[str, ...]:
    """The shipped scenarios with a moving observer, by id."""
    return tuple(i for i in scenario_file.shipped_ids()
                 if scenario_file.load(i).moving_observers)


def run(*, repeats: int = 1, ids: tuple[str, ...] | None = None) -> dict:
    """Times the closed loops' own replans.

    Args:
        repeats: Timed loops per scenario, after one warm-up loop.
        ids: The scenarios (default every shipped one with a moving observer).

    Returns:
        Per scenario id: `replans` (per loop), `median_ms`, `max_ms` (wall time of a replan,
        over every timed replan), `cpu_median_ms` (the process's CPU time over a replan, every
        thread: on a loaded machine nearer the idle wall time) and `plan_s` (the initial
        plan); and `all` over every scenario.
    """
    out: dict = {"scenarios": {}}
    everything: list[float] = []
    every_cpu: list[float] = []
    for scenario_id in moving_scenarios() if ids is None else ids:
        s = schedule.scheduled(scenario_file.load(scenario_id))
        began = time.perf_counter()
        found = planner.plan(s)
        plan_s = time.perf_counter() - began
        model = tracking.build_model(s)
        problem, chosen = Problem(s, f"{s.name}.toml"), registry.planner_for(found.label)
        closed_loop.run(problem, found, planner=chosen, period=PERIOD, model=model)  # warm-up
        walls: list[float] = []
        cpus: list[float] = []
        for _ in range(repeats):
            loop = closed_loop.run(problem, found, planner=chosen, period=PERIOD, model=model)
            walls += [r.wall_ms for r in loop.replans]
            cpus += [r.cpu_ms for r in loop.replans]
        everything += walls
        every_cpu += cpus
        out["scenarios"][scenario_id] = {
            "knowledge": s.observer_knowledge, "replans": len(walls) // repeats,
            "median_ms": statistics.median(walls), "max_ms": max(walls),
            "cpu_median_ms": statistics.median(cpus), "plan_s": plan_s}
    out["all"] = {"replans": len(everything), "median_ms": statistics.median(everything),
                  "max_ms": max(everything), "cpu_median_ms": statistics.median(every_cpu)}
    return out


def format_report(r: dict) -> str:
    """The figures of `run` as lines for the terminal."""
    lines = [f"closed loop replans (every {PERIOD:g} s, {closed_loop.REPLAN_SHARE:g} of the "
             "plan's iterations each; wall time of re-optimising and timing the rest)"]
    for name, s in r["scenarios"].items():
        lines.append(f"  {name:<22} {s['knowledge']:<9} {s['replans']:>3d} replans: median "
                     f"{s['median_ms']:6.1f} ms, max {s['max_ms']:6.1f} ms, CPU median "
                     f"{s['cpu_median_ms']:6.1f} ms (initial plan {s['plan_s']:.2f} s)")
    a = r["all"]
    lines.append(f"  {'all':<32} {a['replans']:>3d} replans: median {a['median_ms']:6.1f} ms, "
                 f"max {a['max_ms']:6.1f} ms, CPU median {a['cpu_median_ms']:6.1f} ms")
    return "\n".join(lines)
