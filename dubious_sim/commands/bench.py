"""`bench`: the planners' and the stages' benchmarks, medians over repeats."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

from dubious_sim.commands import common
from dubious_sim.errors import InputError
from dubious_sim.execution.prepare import prepare
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Scenario

if TYPE_CHECKING:  # the records only: the engines are imported when a job needs them
    pass


def bench(scenario: str | Path | None = None, *, repeats: int | None = None,
          scale: bool = False, iterations: int | None = None, method: str | None = None) -> str:
    """The benchmark's report: the planners on a scenario (default fig4-decoy, 7 repeats;
    `method` "dubious" or "direct" times only that one), or with `scale` one plan at the
    limits of scale (default 1000 iterations).

    Raises:
        InputError: an option that does not apply (repeats, scenario or method with scale,
            iterations without it), or an unknown method.
    """
    from dubious_sim.experiments import benchmark

    if method is not None and method not in benchmark.METHODS:
        raise InputError(f"dubious-sim bench: method = {method!r}: expected one of "
                         f"{', '.join(benchmark.METHODS)}")
    if scale:
        if repeats is not None or scenario is not None or method is not None:
            raise InputError("dubious-sim bench: --repeats, --scenario and --method do not "
                             "apply with --scale (see dubious-sim bench --help)")
        return benchmark.format_scale(benchmark.run_scale(
            iterations=1000 if iterations is None else iterations))
    if iterations is not None:
        raise InputError("dubious-sim bench: --iterations applies only with --scale (the "
                         "benchmark uses the scenario's own; see dubious-sim bench --help)")
    label = common.label(scenario or "fig4-decoy")
    s = prepare(scenario_file.load(scenario or "fig4-decoy"), label=label).scenario
    methods = benchmark.METHODS if method is None else (method,)
    n = 7 if repeats is None else repeats
    check_bench_work(s, label, methods, n)
    return benchmark.format_report(benchmark.run(s, repeats=n, methods=methods))


PLANS_PER_REPEAT, PLANS_BESIDE = 3, 4
"""A planner's benchmark makes at most PLANS_PER_REPEAT x repeats + PLANS_BESIDE plans of the
scenario (whole, cached and alone, the warm-ups, the memory run, the existing paths)."""
MAX_BENCH_WORK = 4 * common.MAX_PLAN_WORK
"""The planning work of one `bench` on a scenario: four commands' worth (about 20 minutes)."""


def check_bench_work(s: Scenario, label: str, methods: tuple[str, ...], repeats: int) -> None:
    """Refuse, before any work, a benchmark whose plans exceed the planning cap one by one
    (`common.check_work`, as `plan` would) or `MAX_BENCH_WORK` together.

    Raises:
        InputError: one line naming the file, the work and what to lower.
    """
    total = 0.0
    for name in methods:
        one = dataclasses.replace(s, planner=dataclasses.replace(s.planner, method=name))
        common.check_work(one, label, baselines=True)
        total += common.plan_work(one, baselines=True)[0] * (PLANS_PER_REPEAT * repeats
                                                             + PLANS_BESIDE)
    if total > MAX_BENCH_WORK:
        raise InputError(f"{label}: bench work {total:.3g} (the planner work of "
                         f"{' and '.join(methods)} x ({PLANS_PER_REPEAT} x {repeats} repeats + "
                         f"{PLANS_BESIDE}) plans) exceeds "
                         f"the hard cap {MAX_BENCH_WORK:.0e} (about 20 minutes); lower --repeats "
                         "or the scenario's planner.iterations, rollouts or waypoints")


BENCH_STAGES = ("world", "visibility", "stomp", "sweep", "loop")
"""The stage benchmarks of `bench_stage`, beside the planners' (`bench`)."""


def bench_stage(stage: str, *, repeats: int | None = None) -> str:
    """One stage's benchmark report (medians over `repeats`, the benchmark's default if None):
    "world" planning around obstacles (docs/method.md section 9), "visibility" the masks
    (section 2), "stomp" STOMP's overhead and warm replans (sections 6, 10), "sweep" the
    backends' overhead per job (section 14), "loop" the closed loops' own replans on the
    shipped moving scenarios (section 10).

    Raises:
        InputError: an unknown stage.
    """
    if stage not in BENCH_STAGES:
        raise InputError(f"dubious-sim bench: stage {stage!r}: expected one of "
                         f"{', '.join(BENCH_STAGES)}")
    options = {} if repeats is None else {"repeats": repeats}
    if stage == "world":
        from dubious_sim.experiments import world_bench

        return world_bench.format_report(world_bench.run(**options))
    if stage == "visibility":
        from dubious_sim.experiments import visibility_bench

        return visibility_bench.format_report(visibility_bench.run(**options))
    if stage == "stomp":
        from dubious_sim.experiments import stomp_bench

        return stomp_bench.format_report(stomp_bench.run(**options))
    if stage == "loop":
        from dubious_sim.experiments import loop_bench

        return loop_bench.format_report(loop_bench.run(**options))
    from dubious_sim.experiments import sweep, sweep_bench

    return sweep_bench.format_report(sweep_bench.run(**options, ray=sweep.ray_available()))
