"""STOMP's own speed: its overhead per iteration apart from the cost, a plan, a warm replan.

For `dubious-sim bench --stomp` (docs/method.md sections 6 and 10): medians over repeats after one
warm-up (which also loads the compiled kernels), never a timed unit test. "Overhead" is what
`stomp.optimise` spends on everything but the cost call, measured with a cost that returns a
ready array of the right shape; the standard normals it draws are timed apart, because they
are its floor (numpy's generator, the only source of randomness).
"""

from __future__ import annotations

import dataclasses
import statistics
import time
from collections.abc import Callable
from functools import partial

import numpy as np

from dubious_sim.planning import planner, stomp
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Scenario

REPLAN_ITERATIONS = 100
"""Iterations of one warm replan (docs/method.md section 10)."""


def _median_s(fn: Callable[[], object], repeats: int,
              clock: Callable[[], float] = time.perf_counter) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = clock()
        fn()
        times.append(clock() - start)
    return statistics.median(times)


def run(s: Scenario | None = None, *, repeats: int = 7, fixed: tuple[int, ...] = (1, 19)) -> dict:
    """Times STOMP on the scenario's settings (default fig4-decoy, the paper's fig. 4 setting).

    Args:
        s: The scenario; its observers and strategy give the cost.
        repeats: Timed runs per figure, after one warm-up.
        fixed: Prefixes m of the warm replans timed (waypoints 0..m fixed), each started from
            the scenario's plan.

    Returns:
        Medians in seconds: `plan_s` (one full plan with `planner.plan`), `cost_call_s` (the
        cost kernel on K + 1 rollouts), `overhead_per_iteration_s` (STOMP without its cost),
        `loop_cpu_per_iteration_s` (of that, the CPU time of the calling thread: all but the
        noise, which a helper thread makes), `normals_per_iteration_s` (the standard normals
        alone), and per prefix m in `replans`:
        `replan_s` (100 iterations with the cost) and `replan_overhead_s` (without it).
    """
    s = scenario_file.load("fig4-decoy") if s is None else s
    settings = s.planner
    K, N = settings.rollouts, settings.waypoints
    strategy = "ambiguous" if s.strategy == "ambiguous" else "decoy"
    dubious = planner.dubious_cost_function(s, strategy=strategy, decoy_goal=s.decoy_goal)
    rng = np.random.default_rng(0)
    ready = rng.standard_normal((K + 1, N))  # what the toy cost returns: no work at all

    def toy(paths: np.ndarray) -> np.ndarray:
        return ready

    def optimise(initial: np.ndarray, objective: Callable[[np.ndarray], np.ndarray],
                 iterations: int, m: int = 0) -> stomp.StompResult:
        config = dataclasses.replace(settings, iterations=iterations)
        return stomp.optimise(initial, objective, config, np.random.default_rng(settings.seed),
                              bounds=s.bounds, fixed=m)

    line = planner.straight_line(s.start, s.goal_position, N)
    rollouts = line + rng.normal(0.0, 0.3, (K + 1, N, 2))
    iterations = settings.iterations
    previous = planner.plan(s).waypoints
    replans = {
        m: {"replan_s": _median_s(partial(optimise, previous, dubious, REPLAN_ITERATIONS, m),
                                  repeats),
            "replan_overhead_s": _median_s(partial(optimise, previous, toy, REPLAN_ITERATIONS, m),
                                           repeats)}
        for m in fixed
    }
    return {
        "scenario": s.name, "waypoints": N, "rollouts": K, "iterations": iterations,
        "plan_s": _median_s(lambda: planner.plan(s), repeats),
        "cost_call_s": _median_s(lambda: dubious(rollouts), 50 * repeats),
        "overhead_per_iteration_s": _median_s(lambda: optimise(line, toy, iterations), repeats)
        / iterations,
        # The loop's own share: what the calling thread computes while the helper makes the
        # noise (on an idle machine with two cores the slower of the two sets the pace).
        "loop_cpu_per_iteration_s": _median_s(lambda: optimise(line, toy, iterations), repeats,
                                              time.thread_time) / iterations,
        "normals_per_iteration_s": _median_s(
            lambda: rng.standard_normal((iterations, K, 2, N - 2)), repeats) / iterations,
        "replans": replans,
    }


def format_report(r: dict) -> str:
    """The figures of `run` as lines for the terminal."""
    us = 1e6
    lines = [
        f"stomp {r['scenario']}: N = {r['waypoints']}, K = {r['rollouts']}, "
        f"{r['iterations']} iterations (medians)",
        f"  one full plan        {r['plan_s']:.3f} s",
        f"  cost call            {r['cost_call_s'] * us:.0f} us on K + 1 rollouts",
        f"  STOMP overhead       {r['overhead_per_iteration_s'] * us:.0f} us per iteration "
        "(wall, all but the cost)",
        f"    its loop           {r['loop_cpu_per_iteration_s'] * us:.0f} us CPU in the calling "
        "thread",
        f"    standard normals   {r['normals_per_iteration_s'] * us:.0f} us, drawn by the noise "
        "helper thread",
    ]
    for m, replan in r["replans"].items():
        lines.append(
            f"  warm replan, fixed {m:<2d} {replan['replan_s'] * 1e3:.1f} ms for "
            f"{REPLAN_ITERATIONS} iterations ({replan['replan_overhead_s'] * 1e3:.1f} ms "
            f"without the cost)")
    return "\n".join(lines)
