"""`dubious-sim bench`: the planners' speed and memory on the paper's settings, and what the
direct planner gains (docs/method.md sections 6, 8).

Medians over repeats after one warm-up (which also loads the compiled kernels), never a timed
unit test. `python -m dubious_sim.experiments.benchmark` prints the direct planner's table
over the paper scenarios.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import os
import resource
import statistics
import tempfile
import time
import tracemalloc
from collections.abc import Iterator

import numpy as np

from dubious_sim import background, existing_cache
from dubious_sim.execution import execute
from dubious_sim.experiments import reproduction
from dubious_sim.observers import scores, visibility
from dubious_sim.observers.models import registry
from dubious_sim.planning import cost, direct, planner
from dubious_sim.planning import registry as planners
from dubious_sim.planning.problem import Problem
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


METHODS = ("dubious", "direct")
"""What `run` times by default: both planners."""


def run(s: Scenario, *, repeats: int = 7, methods: tuple[str, ...] = METHODS) -> dict:
    """Time the planners on a scenario, medians over `repeats` after a warm-up.

    DUBIOUS: one full plan, the cost kernel alone, and scoring 100 paths for 4 observers.
    Direct (docs/method.md section 8): the whole plan as `plan` and `run` make it (the search
    here, the paths it must beat in helper processes meanwhile), the search alone, and the
    existing paths alone (planned in this process).
    """
    out: dict = {"scenario": s.name, "observers": len(s.observers),
                 "waypoints": s.planner.waypoints, "rollouts": s.planner.rollouts,
                 "iterations": s.planner.iterations, "methods": list(methods)}
    if "dubious" in methods:
        out |= _dubious(s, repeats)
    if "direct" in methods:
        out |= _direct(s, repeats)
    out["process_peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def _dubious(s: Scenario, repeats: int) -> dict:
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
    times = visibility.waypoint_times(s, settings.waypoints)  # None unless an observer moves
    # The cost as the planner calls it: the masks, the goal distances and the kernel.
    kernel = _times(lambda: cost.dubious_cost(model, visibility.model_masks(view, rollouts,
                                                                            times=times),
                                              distances.goal_sq_distances(s, rollouts)), 200)

    four = scoring_scenario(s)
    paths = line + rng.normal(0, 0.3, (100, settings.waypoints, 2))
    scoring = _times(lambda: scores.evaluate(four, paths), 200)
    # Each observer model's kernel in the same scoring (docs/method.md section 15).
    by_model = {name: _summary(_times(functools.partial(
        scores.evaluate, four, paths, observer_model=registry.make(name)), 100))
        for name in registry.BUILT_IN}
    plan_summary = _summary(plan_times)
    return {"plan": plan_summary,
            "iterations_per_s": settings.iterations / plan_summary["median_s"],
            "cost_kernel": _summary(kernel),
            "scoring_100_paths_4_observers": _summary(scoring),
            "scoring_by_model": by_model,
            "replan": replan_times(s, repeats=max(repeats, 5)),
            "plan_traced_peak_mb": traced_peak / 2**20}


@contextlib.contextmanager
def _cache(where: str) -> Iterator[None]:
    """The cache of existing paths in `where` ("off": none) for the block."""
    before = os.environ.get(existing_cache.ENV)
    os.environ[existing_cache.ENV] = where
    try:
        yield
    finally:
        if before is None:
            del os.environ[existing_cache.ENV]
        else:
            os.environ[existing_cache.ENV] = before


def _direct(s: Scenario, repeats: int) -> dict:
    walls: list[float] = []
    problem = Problem(s, s.name)
    direct_planner = planners.planner_for("direct")

    def whole() -> None:
        walls.append(background.planned(direct_planner, problem)[2])

    with _cache("off"):
        _times(whole, repeats)
        plan, existing, _ = background.planned(direct_planner, problem)
    found = plan.details
    cold, walls = walls[1:], []
    # A later run: the existing paths from the cache (the warm-up stores them).
    with tempfile.TemporaryDirectory() as folder, _cache(folder):
        _times(whole, repeats)
    search_times = _times(lambda: direct.search(s), repeats)
    existing_times = _times(lambda: direct.existing_plans(s), max(1, min(repeats, 3)))
    return {"direct_plan": _summary(cold),
            "direct_plan_cached": _summary(walls[1:]),
            "direct_search": _summary(search_times),
            "direct_existing_paths": _summary(existing_times),
            "direct_existing_count": len(existing),
            "direct_processes": background.EXISTING_PROCESSES,
            "direct_objective": found.objective,
            "direct_objective_name": found.objective_name,
            "direct_status": found.status.name.lower(),
            "direct_best_existing": _best_existing(found)}


def format_report(r: dict) -> str:
    lines = [f"plan {r['scenario']}: {r['observers']} observers, N = {r['waypoints']}, "
             f"K = {r['rollouts']}, {r['iterations']} iterations"]
    if "plan" in r:
        p, k, sc = r["plan"], r["cost_kernel"], r["scoring_100_paths_4_observers"]
        lines += [
            f"  one full plan     median {p['median_s']:.3f} s  (min {p['min_s']:.3f}, max "
            f"{p['max_s']:.3f}, IQR {p['iqr_s']:.3f}, {p['repeats']} repeats)",
            f"  iterations / s    {r['iterations_per_s']:.0f}",
            f"  cost kernel       median {k['median_s'] * 1e6:.0f} us per call on K+1 rollouts",
            f"  scoring           median {sc['median_s'] * 1e3:.2f} ms for 100 paths x "
            f"{r['waypoints']} waypoints x 4 observers",
            "  scoring by model  " + ", ".join(
                f"{name} {v['median_s'] * 1e3:.2f} ms" for name, v in
                r.get("scoring_by_model", {}).items()),
            f"  warm replan       median {r['replan']['all']['median_s'] * 1e3:.1f} ms for "
            f"{r['replan']['iterations']} iterations over replans at waypoints "
            f"{', '.join(str(m) for m in r['replan']['fixed'])} "
            f"({', '.join(f'{v * 1e3:.1f}' for v in r['replan']['medians_s'])} ms; "
            f"min {r['replan']['all']['min_s'] * 1e3:.1f} ms, "
            f"{r['replan']['all']['repeats']} runs)",
            f"  memory            planner peak {r['plan_traced_peak_mb']:.1f} MB (tracemalloc)"]
    if "direct_plan" in r:
        d, se, ex = r["direct_plan"], r["direct_search"], r["direct_existing_paths"]
        lines += [
            f"  direct plan       median {d['median_s']:.3f} s  (min {d['min_s']:.3f}, max "
            f"{d['max_s']:.3f}, {d['repeats']} repeats): the search here, the "
            f"{r['direct_existing_count']} existing paths it must beat in "
            f"{r['direct_processes']} helper processes meanwhile",
            f"    cached          median {r['direct_plan_cached']['median_s']:.3f} s  (min "
            f"{r['direct_plan_cached']['min_s']:.3f}, max "
            f"{r['direct_plan_cached']['max_s']:.3f}): a later run, the existing paths read "
            "from the cache",
            f"    search alone    median {se['median_s']:.3f} s  (min {se['min_s']:.3f}, max "
            f"{se['max_s']:.3f})",
            f"    existing alone  median {ex['median_s']:.3f} s  (min {ex['min_s']:.3f}, max "
            f"{ex['max_s']:.3f}, {ex['repeats']} repeats, in one process)",
            f"    result          {r['direct_objective_name']} {r['direct_objective']:.3f} "
            f"({r['direct_status']}; best existing {r['direct_best_existing']:.3f})"]
    lines.append(f"  process           peak RSS {r['process_peak_rss_mb']:.0f} MB")
    return "\n".join(lines)


REPLAN_FIXED = (1, 10, 20, 30)
"""Where the benchmark's warm replans fix the prefix: from almost the whole path free (m = 1)
to a quarter of it."""


def replan_times(s: Scenario, *, repeats: int = 7, fixed: tuple[int, ...] = REPLAN_FIXED
                 ) -> dict:
    """A closed loop's warm replan on the scenario's setting (docs/method.md section 10): STOMP
    for a tenth of the plan's iterations from the plan itself, waypoints 0..m fixed, timed
    after a warm-up, `repeats` times per m (medians; each replan its own seed)."""
    from dubious_sim.execution import closed_loop

    found = planner.plan(s)
    iterations = max(1, round(closed_loop.REPLAN_SHARE * s.planner.iterations))
    strategy = found.strategy if found.strategy in planner.ALPHA else "decoy"
    per_m, every = [], []
    for m in fixed:
        if m > s.planner.waypoints - 3:
            continue

        def once(m: int = m) -> None:
            planner.replan(s, found.waypoints, fixed=m, strategy=strategy,
                           decoy_goal=found.decoy_goal, iterations=iterations,
                           rng=closed_loop.replan_generator(s.planner.seed, m))

        times = _times(once, repeats)
        per_m.append(statistics.median(times))
        every += times
    return {"iterations": iterations, "fixed": [m for m in fixed
                                                 if m <= s.planner.waypoints - 3],
            "medians_s": per_m, "all": _summary(every)}




def _best_existing(found: direct.DirectResult) -> float:
    return max((p.objective for p in found.existing if p.feasible), default=float("nan"))


def direct_table(ids: tuple[str, ...] = reproduction.SCENARIOS, *, repeats: int = 3
                 ) -> list[dict]:
    """Per paper scenario: the direct plan's objective, the best existing path within the
    budget, the gain, the length ratio, the executed objective (ruckig and MuJoCo, sampled at
    N uniform times) and the search time (median over `repeats` after a warm-up)."""
    rows = []
    for scenario_id in ids:
        s = scenario_file.load(scenario_id)
        existing = direct.existing_paths(s)
        times = _times(lambda s=s: direct.search(s), repeats)
        found = direct.optimise(s, existing=existing)
        executed = execute.execute(s, found.path).executed
        best = _best_existing(found)
        rows.append({"scenario": scenario_id, "objective_name": found.objective_name,
                     "objective": found.objective, "best_existing": best,
                     "gain": found.objective - best, "length_ratio": found.length_ratio,
                     "executed_objective": float(executed.objectives.of_strategy(s.strategy)),
                     "robustness": found.robustness, "status": found.status.name.lower(),
                     "search": _summary(times)})
    return rows


def format_direct_table(rows: list[dict]) -> str:
    lines = ["| scenario | objective | direct | best existing | gain | length ratio | "
             "executed | status | search s (median) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scenario']} | {r['objective_name']} | {r['objective']:.3f} | "
                     f"{r['best_existing']:.3f} | {r['gain']:+.3f} | {r['length_ratio']:.2f} | "
                     f"{r['executed_objective']:.3f} | {r['status']} | "
                     f"{r['search']['median_s']:.2f} |")
    gained = sum(r["gain"] >= 0.02 for r in rows)
    worst = max(abs(r["executed_objective"] - r["objective"]) for r in rows)
    lines.append(f"\n{gained} of {len(rows)} gain >= 0.02; largest |executed - planned| "
                 f"{worst:.3f}")
    return "\n".join(lines)


if __name__ == "__main__":
    print(format_direct_table(direct_table()))
