"""Wiring and seeding only: each command of the CLI as a function over the stage modules."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dubious_sim import background, folders, outputs
from dubious_sim.errors import InputError
from dubious_sim.experiments import reproduction
from dubious_sim.observers import scores
from dubious_sim.planning import planner, stomp
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Scenario


def dispatch(args: argparse.Namespace) -> int:
    """Run the parsed command; returns the exit status."""
    return COMMANDS[args.command](args)


class Progress:
    """A progress bar and stage line on stderr, drawn only when stderr is a terminal and the
    command was not given --quiet; otherwise every call does nothing."""

    WIDTH = 30

    def __init__(self, args: argparse.Namespace) -> None:
        self.enabled = not getattr(args, "quiet", False) and sys.stderr.isatty()
        self.stage = ""

    def show(self, stage: str, done: int = 0, total: int = 0) -> None:
        """Draw `stage`, with a bar when `total` > 0."""
        if not self.enabled:
            return
        self.stage = stage
        line = stage
        if total > 0:
            filled = self.WIDTH * done // total
            line = f"[{'#' * filled}{'.' * (self.WIDTH - filled)}] {done}/{total} {stage}"
        print(f"\r\033[K{line}", end="", file=sys.stderr, flush=True)

    def stomp(self, total: int) -> Callable[[stomp.IterLog], None] | None:
        """A STOMP callback that advances the bar every 2 % of `total` iterations."""
        if not self.enabled:
            return None
        stage, step = self.stage, max(total // 50, 1)

        def advance(log: stomp.IterLog) -> None:
            if log.iteration % step == 0 or log.iteration == total:
                self.show(stage, log.iteration, total)

        return advance

    def close(self) -> None:
        if self.enabled:
            print("\r\033[K", end="", file=sys.stderr, flush=True)


def load_with_overrides(args: argparse.Namespace) -> Scenario:
    """The scenario with --seed, --iterations and --strategy applied."""
    s = scenario_file.load(args.scenario)
    settings = s.planner
    if args.seed is not None:
        settings = dataclasses.replace(settings, seed=args.seed)
    if args.iterations is not None:
        settings = dataclasses.replace(settings, iterations=args.iterations)
    strategy = args.strategy if args.strategy is not None else s.strategy
    return dataclasses.replace(s, planner=settings, strategy=strategy)


def _title(s: Scenario) -> str:
    return f"{s.name}: {s.description}" if s.description else s.name


def _strategy_text(s: Scenario, found: planner.Plan) -> str:
    if s.strategy != "auto":
        return found.strategy
    decoy = f", decoy {found.decoy_goal}" if found.decoy_goal is not None else ""
    return f"{found.strategy}{decoy}: auto's best of {_count(len(found.candidates), 'candidate')}"


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def default_out(args: argparse.Namespace, s: Scenario, suffix: str = "") -> Path:
    # Path(...).name keeps the default inside runs/ whatever the scenario's name holds.
    return args.out if args.out is not None else Path("runs") / Path(f"{s.name}{suffix}").name


def list_scenarios(args: argparse.Namespace) -> int:
    for scenario_id in scenario_file.shipped_ids():
        s = scenario_file.load(scenario_id)
        print(f"{scenario_id:18s} {s.description}")
    return 0


def validate(args: argparse.Namespace) -> int:
    s = scenario_file.load(args.scenario)
    print(f"{args.scenario}: ok ({_count(len(s.goals), 'goal')}, "
          f"{_count(len(s.observers), 'observer')}, strategy {s.strategy})")
    return 0


def evaluate(args: argparse.Namespace) -> int:
    s = scenario_file.load(args.scenario)
    path = outputs.read_waypoints(args.waypoints, s)
    report = {"scenario": s.name, **outputs.metrics(s, scores.evaluate(s, path))}
    sys.stdout.write(outputs.dumps(report))
    return 0


def plan(args: argparse.Namespace) -> int:
    s = load_with_overrides(args)
    out = default_out(args, s, "-plan")
    progress = Progress(args)
    with folders.output_folder(out, force=args.force) as work:
        progress.show(f"STOMP on {s.name}")
        found = planner.plan(s, callback=progress.stomp(s.planner.iterations))
        progress.close()
        used = planner.as_planned(s, found)
        record = outputs.plan_record(used, found, scores.evaluate(used, found.waypoints))
        outputs.write_atomic(work / "plan.json", outputs.dumps(record))
    print(f"{out / 'plan.json'}: J = {record['objective']:.3f} with strategy "
          f"{_strategy_text(s, found)} "
          f"in {found.elapsed_s:.2f} s")
    return 0


SNAPSHOT_COUNT = 50
"""STOMP snapshots kept for the recording's `stomp_iter` timeline (evenly spaced)."""


def run(args: argparse.Namespace) -> int:
    """Plan, time, simulate, record: the main job (SPEC 8, 9)."""
    s = load_with_overrides(args)
    out = default_out(args, s)
    progress = Progress(args)
    show = progress.show
    with folders.output_folder(out, force=args.force) as work:
        iterations = s.planner.iterations
        snapshots = sorted({round(i * iterations / SNAPSHOT_COUNT)
                            for i in range(SNAPSHOT_COUNT + 1)} | {80, 480, 700, 1000}
                           & set(range(iterations + 1)))
        show(f"STOMP on {s.name} (a helper process; the baselines follow)")
        with background.plans_in_background(s, snapshots=snapshots,
                                         callback=progress.stomp(iterations)) as helper:
            # Imported after the planner process forked (no engine threads get forked), while
            # it plans on the other core.
            from dubious_sim.execution import timing, tracking
            from dubious_sim.observers import belief, visibility
            from dubious_sim.review import figures, recording

            recording.check_enabled()  # before the work, not after it
            tracking.check_duration(timing.duration_lower_bound(  # no plan is faster than this
                planner.straight_line(s.start, s.goal_position, s.planner.waypoints), s.robot),
                at_least=True)
            found = helper.plan()
            used = planner.as_planned(s, found)

            show("timing with ruckig")
            trajectory = timing.time_parameterize(found.waypoints, s.robot)
            show("simulating in MuJoCo")
            log = tracking.track(tracking.build_model(s), trajectory)
            seen = visibility.visibility(log.executed, s.observers)
            live = belief.live_beliefs(log.executed, log.time, seen, s.goal_positions,
                                       s.log_prior, duration=trajectory.duration,
                                       n_waypoints=s.planner.waypoints)
            show("writing results")
            record = outputs.plan_record(used, found, scores.evaluate(used, found.waypoints))
            outputs.write_atomic(work / "plan.json", outputs.dumps(record))
            outputs.write_atomic(work / "trajectory.csv", outputs.trajectory_csv(log))
            summary = tracking.tracking_summary(log, trajectory, found.waypoints)
            outputs.write_atomic(work / "tracking.json", outputs.tracking_json(summary))
            show("waiting for the baselines")
            paths = {"dubious": found.waypoints} | {k: p.waypoints
                                                    for k, p in helper.baselines().items()}
        show("recording")
        live_by_name = {o.name: live[i] for i, o in enumerate(s.observers)}
        assert found.result is not None
        outputs.write_atomic(work / "recording.rrd", recording.rrd_bytes(recording.Review(
            scenario=used, paths=paths, snapshots=found.result.snapshots, sim_time=log.time,
            reference=log.reference, executed=log.executed, beliefs=live_by_name,
            tracking_error=log.error)))
        outputs.write_atomic(work / "figure.png", figures.plan_figure(
            used, paths, live_by_name, log.time, title=_title(s)))
        progress.close()
    print(f"{s.name}: J = {record['objective']:.3f} (strategy {_strategy_text(s, found)}), "
          f"{summary.duration_s:.2f} s trajectory, max tracking error "
          f"{summary.max_error_m * 1e3:.3f} mm")
    print(f"results in {out}/: plan.json trajectory.csv tracking.json recording.rrd figure.png")
    print(f"open the recording with: rerun {out / 'recording.rrd'}")
    return 0


def reproduce(args: argparse.Namespace) -> int:
    from dubious_sim.review import figures  # matplotlib only where figures are drawn

    progress = Progress(args)
    show = progress.show
    with folders.output_folder(args.out, force=args.force) as work:
        total = len(reproduction.SCENARIOS)
        done = iter(range(total))
        experiments = reproduction.run(
            progress=lambda name: show(f"planning {name}", next(done), total))
        found = reproduction.claims(experiments)
        outputs.write_atomic(work / "table.md",
                                  reproduction.table_markdown(experiments, found))
        outputs.write_atomic(work / "table.json",
                                  outputs.dumps(reproduction.table_json(experiments, found)))
        show("drawing figures")
        for e in experiments:
            dubious = e.evaluations["dubious"]
            beliefs = {o.name: dubious.beliefs[i] for i, o in enumerate(e.scenario.observers)}
            steps = np.arange(e.scenario.planner.waypoints, dtype=float)
            outputs.write_atomic(work / f"{e.scenario.name}.png", figures.plan_figure(
                e.scenario, {k: p.waypoints for k, p in e.plans.items()}, beliefs, steps,
                title=_title(e.scenario), time_label="waypoint step"))
        snap_id, _ = reproduction.OVER_OPTIMISATION
        snap = next(e for e in experiments if e.scenario.name == snap_id)
        result = snap.plans["dubious"].result
        assert result is not None
        outputs.write_atomic(work / "over-optimisation.png", figures.snapshot_figure(
            snap.scenario, result.snapshots, title=f"STOMP over-optimisation ({snap_id})"))
        progress.close()
    held = sum(c.holds for c in found)
    print(f"{args.out / 'table.md'}: {held} of {len(found)} of the paper's claims hold")
    for c in found:
        if not c.holds:
            print(f"  does not hold: fig. {c.figure}: {c.text} ({c.detail})")
    return 0


def bench(args: argparse.Namespace) -> int:
    from dubious_sim.experiments import benchmark

    if args.scale:
        if args.repeats is not None or args.scenario is not None:
            raise InputError("dubious-sim bench: --repeats and --scenario do not apply with "
                             "--scale (see dubious-sim bench --help)")
        iterations = 1000 if args.iterations is None else args.iterations
        print(benchmark.format_scale(benchmark.run_scale(iterations=iterations)))
        return 0
    if args.iterations is not None:
        raise InputError("dubious-sim bench: --iterations applies only with --scale (the "
                         "benchmark uses the scenario's own; see dubious-sim bench --help)")
    s = scenario_file.load(args.scenario or "fig4-decoy")
    report = benchmark.run(s, repeats=7 if args.repeats is None else args.repeats)
    print(benchmark.format_report(report))
    return 0


COMMANDS = {
    "scenarios": list_scenarios,
    "validate": validate,
    "evaluate": evaluate,
    "plan": plan,
    "run": run,
    "reproduce": reproduce,
    "bench": bench,
}
