"""`dubious-sim bench`: the planner's speed and memory on the paper's settings (SPEC 5, 12).

Medians over repeats after one warm-up (which also loads the compiled cost kernel), never a
timed unit test.
"""

from __future__ import annotations

import dataclasses
import resource
import statistics
import time
import tracemalloc

import numpy as np

from dubious_sim import cost, planner, scores
from dubious_sim.scenario import Scenario


def _times(fn, repeats: int) -> list[float]:
    fn()  # warm-up
    out = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        out.append(time.perf_counter() - start)
    return out


def _summary(times: list[float]) -> dict:
    q = np.percentile(times, [25, 75]) if len(times) > 1 else [times[0], times[0]]
    return {"median_s": statistics.median(times), "min_s": min(times), "max_s": max(times),
            "iqr_s": float(q[1] - q[0]), "repeats": len(times)}


def scoring_scenario(s: Scenario, n_observers: int = 4) -> Scenario:
    """The scenario with its observers repeated up to `n_observers` (issue 2's speed case)."""
    observers = [dataclasses.replace(o, name=f"{o.name}{i}")
                 for i in range(n_observers) for o in s.observers][:n_observers]
    return dataclasses.replace(s, observers=tuple(observers))


def run(s: Scenario, *, repeats: int = 7) -> dict:
    """Time one full plan, the cost kernel alone, and scoring 100 paths for 4 observers."""
    settings = s.planner
    plan_times = _times(lambda: planner.plan(s), repeats)
    tracemalloc.start()
    planner.plan(s)
    _, traced_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()

    rng = np.random.default_rng(0)
    line = scores.straight_line(s.start, s.goal_position, settings.waypoints)
    rollouts = line + rng.normal(0, 0.3, (settings.rollouts + 1, settings.waypoints, 2))
    alpha = planner.ALPHA["ambiguous" if s.strategy == "ambiguous" else "decoy"]
    model = cost.cost_model(s, alpha=alpha, normalize=settings.normalize)
    kernel = _times(lambda: cost.dubious_cost(model, rollouts), 200)

    four = scoring_scenario(s)
    paths = line + rng.normal(0, 0.3, (100, settings.waypoints, 2))
    scoring = _times(lambda: scores.evaluate(four, paths), 200)
    plan_summary = _summary(plan_times)
    return {
        "scenario": s.name,
        "observers": len(s.observers),
        "waypoints": settings.waypoints,
        "rollouts": settings.rollouts,
        "iterations": settings.iterations,
        "plan": plan_summary,
        "iterations_per_s": settings.iterations / plan_summary["median_s"],
        "cost_kernel": _summary(kernel),
        "scoring_100_paths_4_observers": _summary(scoring),
        "plan_traced_peak_mb": traced_peak / 2**20,
        "process_peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def format_report(r: dict) -> str:
    p, k, sc = r["plan"], r["cost_kernel"], r["scoring_100_paths_4_observers"]
    return "\n".join([
        f"plan {r['scenario']}: {r['observers']} observers, N = {r['waypoints']}, "
        f"K = {r['rollouts']}, {r['iterations']} iterations",
        f"  one full plan     median {p['median_s']:.3f} s  (min {p['min_s']:.3f}, max "
        f"{p['max_s']:.3f}, IQR {p['iqr_s']:.3f}, {p['repeats']} repeats)",
        f"  iterations / s    {r['iterations_per_s']:.0f}",
        f"  cost kernel       median {k['median_s'] * 1e6:.0f} us per call on K+1 rollouts",
        f"  scoring           median {sc['median_s'] * 1e3:.2f} ms for 100 paths x "
        f"{r['waypoints']} waypoints x 4 observers",
        f"  memory            planner peak {r['plan_traced_peak_mb']:.1f} MB (tracemalloc), "
        f"process peak RSS {r['process_peak_rss_mb']:.0f} MB",
    ])


