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

from dubious_sim.observers import scores, visibility
from dubious_sim.planning import cost, planner
from dubious_sim.world import distances, scenario_file
from dubious_sim.world.scenario import Goal, Observer, Scenario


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


def scale_scenario(*, iterations: int = 1000) -> Scenario:
    """Issue 6's limit of scale: 20 observers, 8 goals, 200 waypoints, 500 rollouts.

    Goals on an arc, observers alternating +/- with boxes and hexagons spread over the map.
    """
    base = scenario_file.load("fig4-decoy")
    angles = np.linspace(-0.9, 0.9, 8)
    goals = tuple(Goal(f"G{i + 1}", (float(5 + 2 * np.cos(a)), float(5 * np.sin(a))))
                  for i, a in enumerate(angles))
    rng = np.random.default_rng(20)
    observers = []
    for i in range(20):
        cx, cy = float(rng.uniform(-6, 5)), float(rng.uniform(-4, 4))
        if i % 2:
            region = tuple((cx + 1.5 * np.cos(t), cy + 1.5 * np.sin(t))
                           for t in np.linspace(0, 2 * np.pi, 6, endpoint=False))
        else:
            region = ((cx - 1.5, cy - 2), (cx + 1.5, cy - 2), (cx + 1.5, cy + 2),
                      (cx - 1.5, cy + 2))
        motive = round(float(rng.uniform(0.2, 1.0)) * (1 if i % 3 else -1), 3)
        observers.append(Observer(f"o{i:02d}", motive, tuple((float(x), float(y))
                                                            for x, y in region)))
    settings = dataclasses.replace(base.planner, waypoints=200, rollouts=500,
                                   iterations=iterations)
    return dataclasses.replace(base, name="scale", goals=goals, true_goal="G3", decoy_goal="G6",
                               observers=tuple(observers), planner=settings)


def run_scale(*, iterations: int = 1000) -> dict:
    """One plan of `scale_scenario`: wall time and peak memory."""
    s = scale_scenario(iterations=iterations)
    planner.plan(dataclasses.replace(s, planner=dataclasses.replace(s.planner, iterations=1)))
    tracemalloc.start()
    start = time.perf_counter()
    found = planner.plan(s)
    elapsed = time.perf_counter() - start
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {"observers": len(s.observers), "goals": len(s.goals),
            "waypoints": s.planner.waypoints, "rollouts": s.planner.rollouts,
            "iterations": iterations, "plan_s": elapsed,
            "objective": float(scores.evaluate(s, found.waypoints).objective),
            "straight_objective": float(scores.evaluate(s, planner.straight_line(
                s.start, s.goal_position, s.planner.waypoints)).objective),
            "plan_traced_peak_mb": peak / 2**20,
            "process_peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def format_scale(r: dict) -> str:
    return (f"scale: {r['observers']} observers, {r['goals']} goals, N = {r['waypoints']}, "
            f"K = {r['rollouts']}, {r['iterations']} iterations\n"
            f"  one plan          {r['plan_s']:.2f} s, J {r['objective']:.3f} (straight line "
            f"{r['straight_objective']:.3f})\n"
            f"  memory            planner peak {r['plan_traced_peak_mb']:.1f} MB (tracemalloc), "
            f"process peak RSS {r['process_peak_rss_mb']:.0f} MB")


def run(s: Scenario, *, repeats: int = 7) -> dict:
    """Time one full plan, the cost kernel alone, and scoring 100 paths for 4 observers."""
    settings = s.planner
    plan_times = _times(lambda: planner.plan(s), repeats)
    tracemalloc.start()
    planner.plan(s)
    _, traced_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()

    rng = np.random.default_rng(0)
    line = planner.straight_line(s.start, s.goal_position, settings.waypoints)
    rollouts = line + rng.normal(0, 0.3, (settings.rollouts + 1, settings.waypoints, 2))
    alpha = planner.ALPHA["ambiguous" if s.strategy == "ambiguous" else "decoy"]
    model = cost.cost_model(s, alpha=alpha, normalize=settings.normalize)
    view = visibility.view_model(s)
    # The cost as the planner calls it: the masks, the goal distances and the kernel.
    kernel = _times(lambda: cost.dubious_cost(model, visibility.model_masks(view, rollouts),
                                              distances.goal_sq_distances(s, rollouts)), 200)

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


