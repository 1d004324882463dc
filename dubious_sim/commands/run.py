"""`run`: plan, time, simulate, record: the main job, open or closed loop."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dubious_sim import background, folders, outputs
from dubious_sim.observers import reaction, scores
from dubious_sim.planning import direct, planner
from dubious_sim.planning.problem import Problem
from dubious_sim.planning.protocol import Planner
from dubious_sim.review.palette import EXECUTED
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Scenario

if TYPE_CHECKING:  # the records only: the engines are imported when a job needs them
    from dubious_sim.execution import closed_loop as closed_loop_types
    from dubious_sim.execution.timing import TimedTrajectory
    from dubious_sim.execution.tracking import TrackingLog, TrackingSummary

from dubious_sim.commands.common import (
    SNAPSHOT_COUNT,
    STOMP_EVENTS,
    ProgressCallback,
    as_drawn,
    check_work,
    default_out,
    prepared,
    report,
    review_steps,
    title,
)
from dubious_sim.commands.options import LIVE_SPAWN, RunOptions
from dubious_sim.commands.plan import (
    comparison,
    direct_details,
    planner_progress,
    planning_stage,
    waiting_stage,
)


@dataclass(frozen=True)
class RunResult:
    """What `run` made: the plan, its execution and the files."""

    scenario: Scenario
    """The scenario as planned: options applied, the decoy goal the plan used."""
    plan: planner.Plan
    """The plan: DUBIOUS or the direct planner's."""
    baselines: dict[str, planner.Plan]
    """The baselines, by label ("straight", "max-legible", "max-decoy"); for a direct plan
    also "dubious", the DUBIOUS plan of the same strategy."""
    record: outputs.PlanRecord
    """What plan.json holds."""
    trajectory: TimedTrajectory
    """The plan timed by ruckig."""
    log: TrackingLog
    """What the simulated robot did, at the simulation rate."""
    tracking: TrackingSummary
    """What tracking.json holds."""
    out: Path
    """The output folder, as given (or the default)."""
    files: tuple[Path, ...]
    """The files written, inside `out`."""
    direct: direct.DirectResult | None = None
    """The direct planner's result; None for DUBIOUS."""
    replans: tuple[closed_loop_types.Replan, ...] = ()
    """The closed loop's replans, in order (docs/method.md section 10); empty in an open loop."""
    warnings: tuple[str, ...] = ()
    """One line each, e.g. a live viewer that could not be reached (the files are whole)."""


def engines_checked(s: Scenario, line: np.ndarray) -> tuple[Any, Any, Any]:
    """The engine modules `run` needs (execute, figures, recording), imported, and
    the checks that need them passed: Rerun not disabled, no plan slower than the simulation
    cap (on the straight line `line`, the fastest path there is).

    Imported after the planner processes forked (no engine threads get forked), while they
    plan on the other core; a Ctrl-C meanwhile stops the command right after.
    """
    with background.interrupts_deferred():
        from dubious_sim.execution import execute, timing, tracking
        from dubious_sim.review import figures, recording

    recording.check_enabled()  # before any file is written
    limit, fastest = timing.binding_limit(line, s.robot)  # no plan is faster
    tracking.check_duration(fastest, at_least=True, limit=limit)
    return execute, figures, recording



FIGURE_STRIDE = 10
"""A closed loop's figure draws the executed path at every this many simulation steps."""
RUN_FILES = ("plan.json", "trajectory.csv", "tracking.json", "recording.rrd", "figure.png")
"""What `run` writes into its folder, in order, with the figure in the default format."""


def run_files(figure_format: str = "png") -> tuple[str, ...]:
    """What `run` writes into its folder, in order, with the figure in `figure_format`."""
    return (*RUN_FILES[:-1], f"figure.{figure_format}")


def run(source: str | Path | Scenario, options: RunOptions = RunOptions(), *,
        progress: ProgressCallback | None = None) -> RunResult:
    """Plan, time, simulate, record: the main job (docs/method.md sections 6-12); with a
    replan period (`RunOptions.replan` or task.replan_period), in a closed loop (section 10)."""
    ready = prepared(source, options, replan=options.replan)
    s, problem, chosen, period = ready.scenario, ready.problem, ready.planner, ready.replan_period
    if s.moving_observers or period is not None:
        from dubious_sim.execution import schedule  # ruckig only

        if s.duration is not None and s.duration > schedule.MAX_SIM_SECONDS:
            # Was task.duration written, or is it the default (a shorter one is the fix)?
            raw = source if isinstance(source, Scenario) else scenario_file.load(source)
            schedule.check_simulated_time(s, label=problem.label,
                                          given=raw.duration is not None)
    check_work(s, problem.label, baselines=True, replan_period=period)
    out = default_out(s, options.out)
    iterations = s.planner.iterations
    snapshots = tuple(sorted({round(i * iterations / SNAPSHOT_COUNT)
                              for i in range(SNAPSHOT_COUNT + 1)} | {80, 480, 700, 1000}
                             & set(range(iterations + 1))))
    stage = planning_stage(chosen, s, here=False)
    best: dict[int, np.ndarray] = {}
    with folders.output_folder(out, force=options.force) as work:
        report(progress, stage)
        line = planner.straight_line(s.start, s.goal_position, s.planner.waypoints)
        engines: list[tuple[Any, Any, Any]] = []

        def meanwhile() -> None:
            # The engines are imported once the planner processes forked (no engine threads
            # get forked), while they plan; scoring the straight line here is how a first run
            # compiles the scoring kernels beside the planner's, not after them. A planner
            # that needs the existing paths calls this after its search, before waiting.
            if chosen.needs_existing:
                report(progress, "importing the engines")
            engines.append(engines_checked(s, line))
            scores.evaluate(s, line)
            if chosen.needs_existing:
                report(progress, waiting_stage(chosen))

        with background.planning(chosen, problem, s.planner,
                                 np.random.default_rng(s.planner.seed),
                                 progress=planner_progress(stage, progress, best),
                                 every=max(iterations // STOMP_EVENTS, 1), snapshots=snapshots,
                                 meanwhile=meanwhile) as made:
            found = made.plan()
            ((execute, figures, recording),) = engines
            progression = found.result.snapshots if found.result is not None else best
            used = planner.as_planned(s, found)
            live = None if options.live is None else recording.LiveViewer(
                as_drawn(used, found), url=None if options.live == LIVE_SPAWN else options.live)
            if live is not None:
                live.started({found.label: found.waypoints})

            replans: tuple = ()
            if period is None:
                report(progress, "timing with ruckig and simulating in MuJoCo")
                done = execute.execute(used, found.waypoints)
                trajectory, log, summary = done.trajectory, done.log, done.summary
            else:
                loop = closed_loop_run(Problem(used, problem.label, problem.world), found,
                                       chosen, period, live, progress)
                trajectory, log, summary = loop.trajectory, loop.log, loop.summary
                replans = loop.replans
            # Reactive sensors as they turned (tracking.json's observer_poses), for the
            # live beliefs and the recording.
            seen = reaction.with_poses(s, summary.observer_poses)
            # At most MAX_REVIEW_VALUES observer x goal x step values: bounded memory.
            steps = review_steps(len(log.time), len(s.observers), len(s.goals))
            live_seen = scores.live_evaluation(
                seen, log.executed[steps], log.time[steps], duration=trajectory.duration,
                n_waypoints=s.planner.waypoints,
                headings=None if log.heading is None else log.heading[steps])
            # Observers, then teams (their pooled beliefs, docs/method.md section 18).
            parties = [o.name for o in s.observers] + [t.name for t in s.teams]
            live_beliefs_by_name = {name: live_seen.beliefs[k] for k, name in enumerate(parties)}
            live_visible = {name: live_seen.visible[k] for k, name in enumerate(parties)}
            report(progress, waiting_stage(chosen))
            baselines = chosen.shown_with(problem, made.existing())
        report(progress, "writing results")
        evaluation = scores.evaluate(used, found.waypoints)
        record = outputs.plan_record(used, found, evaluation,
                                     comparison=comparison(used, found, evaluation, baselines))
        outputs.write_atomic(work / "plan.json", outputs.plan_json(record))
        outputs.write_atomic(work / "trajectory.csv", outputs.trajectory_csv(log))
        outputs.write_atomic(work / "tracking.json", outputs.tracking_json(summary))
        report(progress, "recording")
        paths = {found.label: found.waypoints} | {k: p.waypoints for k, p in baselines.items()}
        review = recording.Review(
            scenario=reaction.with_poses(as_drawn(used, found), summary.observer_poses),
            paths=paths, snapshots=progression, sim_time=log.time,
            reference=log.reference, executed=log.executed, beliefs=live_beliefs_by_name,
            tracking_error=log.error,
            belief_time=None if len(steps) == len(log.time) else log.time[steps],
            stomp_costs=None if found.result is None else found.result.costs,
            replans=() if not replans else ((0.0, found.waypoints),
                                            *((r.time, r.waypoints) for r in replans)),
            heading=log.heading)
        outputs.write_atomic(work / "recording.rrd", recording.rrd_bytes(review))
        names = run_files(options.figure_format)
        drawn = paths if not replans else paths | {
            # What the robot drove, its plan having changed at every replan (every 20 ms).
            EXECUTED: log.executed[::FIGURE_STRIDE]}
        outputs.write_atomic(work / names[-1], figures.plan_figure(
            as_drawn(used, found), drawn, live_beliefs_by_name, log.time[steps], title=title(s),
            file_format=options.figure_format, robot_poses=_poses(log), visible=live_visible))
        warnings: list[str] = []
        if live is not None:
            report(progress, "streaming to the viewer")
            live.finished(review)
            live.close()
            warnings += live.problems
    return RunResult(scenario=used, plan=found, baselines=baselines, record=record,
                     trajectory=trajectory, log=log, tracking=summary, out=out,
                     files=tuple(out / name for name in names), direct=direct_details(found),
                     replans=replans, warnings=tuple(warnings))


def closed_loop_run(problem: Problem, found: planner.Plan, chosen: Planner, period: float, live,
                    progress: ProgressCallback | None) -> closed_loop_types.ClosedLoop:
    """`closed_loop.run`, reporting each replan and streaming each chunk to `live`."""
    from dubious_sim.execution import closed_loop, schedule

    s = problem.scenario
    total = len(closed_loop.replan_steps(period, schedule.step(s), s.planner.waypoints))
    stage = f"closed loop on {s.name}: replanning every {period:g} s"
    report(progress, stage, 0, total)
    done = 0

    def event(e: closed_loop_types.LoopEvent) -> None:
        nonlocal done
        if live is not None:
            live.chunk(e.chunk.time, e.chunk.reference, e.chunk.executed)
            if e.replan is not None:
                live.replanned(e.replan.time, e.replan.waypoints)
        if e.replan is not None:
            done += 1
            report(progress, stage, min(done, total), total)

    return closed_loop.run(problem, found, planner=chosen, period=period, callback=event)


POSES_DRAWN = 12
"""The diff-drive robot is drawn in the figure at this many evenly spaced times."""


def _poses(log) -> tuple[np.ndarray, np.ndarray] | None:
    """The diff drive's positions (K, 2) [m] and headings (K,) [rad] for the figure; None for
    the point robot."""
    if log.heading is None:
        return None
    k = np.linspace(0, len(log.time) - 1, POSES_DRAWN).round().astype(int)
    return log.executed[k], log.heading[k]
