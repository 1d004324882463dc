"""A plan carried out: timed by ruckig, tracked in MuJoCo, and scored as observers saw it.

One plain function for every caller that executes a path (`run`, sweeps, the closed loop's
open-loop reference), so the tracking summary and the executed objectives (docs/method.md
section 11) are computed one way.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from dubious_sim.execution import diff_drive, timing, tracking
from dubious_sim.execution.diff_drive import DriveReference
from dubious_sim.execution.timing import TimedTrajectory
from dubious_sim.execution.tracking import TrackingLog, TrackingSummary
from dubious_sim.observers import metrics, outcomes, reaction, scores
from dubious_sim.observers.scores import Evaluation
from dubious_sim.world.scenario import Scenario


@dataclass(frozen=True)
class Execution:
    """What happened when the robot carried out a path."""

    trajectory: TimedTrajectory | DriveReference
    """The ruckig reference through the waypoints (for the diff drive with its turns)."""
    log: TrackingLog
    """The simulation, sampled at MuJoCo's timestep."""
    summary: TrackingSummary
    """tracking.json's record, the executed objectives included."""
    executed: Evaluation
    """The executed trajectory at N uniform times, scored like waypoints (docs/method.md
    section 11): what an observer watching the robot gets."""


def execute(scenario: Scenario, waypoints: np.ndarray, *,
            model: tracking.Model | None = None) -> Execution:
    """Time `waypoints` (N, 2) [m] with ruckig, track them in MuJoCo and score the result.

    Args:
        scenario: the world (limits, obstacles) and observers.
        waypoints: the plan, shape (N, 2), [m].
        model: the scene from `tracking.build_model(scenario)`, if already built.

    Raises:
        InputError: the trajectory would last longer than the simulation cap (naming the
            robot limit that binds).
        TimingError, SimulationError: ruckig or MuJoCo failed.
    """
    waypoints = np.asarray(waypoints, dtype=float)
    if scenario.robot.diff_drive:
        return _execute_diff_drive(scenario, waypoints, model)
    dt = scenario.waypoint_step
    if dt is not None:
        # On the schedule (docs/method.md section 10): waypoint j at t_j = j dt.
        trajectory = timing.time_schedule(waypoints, scenario.robot, dt)
    else:
        trajectory = timing.time_parameterize(waypoints, scenario.robot)
    tracking.check_duration(trajectory.duration,
                            limit=timing.binding_limit(waypoints, scenario.robot)[0])
    if model is None:
        model = tracking.build_model(scenario)
    log = tracking.track(model, trajectory)
    executed, poses = scored(scenario, log, len(waypoints))
    summary = tracking.tracking_summary(log, trajectory, waypoints, model=model,
                                        scenario=scenario, executed=executed.objectives)
    summary = dataclasses.replace(summary, observer_poses=poses)
    summary = with_executed_observers(summary, scenario, executed)
    return Execution(trajectory=trajectory, log=log, summary=summary, executed=executed)


def _execute_diff_drive(scenario: Scenario, waypoints: np.ndarray,
                        model: tracking.Model | None) -> Execution:
    """`execute` for the diff-drive robot (docs/method.md section 11): its reference, Kanayama's
    tracking; scored on the executed positions as the point's, the heading observer model
    given the robot's real heading (docs/method.md section 15)."""
    reference = diff_drive.time_diff_drive(scenario, waypoints)
    tracking.check_duration(reference.duration,
                            limit=timing.binding_limit(waypoints, scenario.robot)[0])
    if model is None:
        model = tracking.build_model(scenario)
    log = tracking.track_diff_drive(model, reference)
    # The heading observer reads the robot's real heading, not its direction of motion.
    executed, poses = scored(scenario, log, len(waypoints), headings=log.heading)
    summary = tracking.tracking_summary(log, reference, waypoints, model=model,
                                        scenario=scenario, executed=executed.objectives)
    summary = dataclasses.replace(summary, observer_poses=poses)
    summary = with_executed_observers(summary, scenario, executed)
    return Execution(trajectory=reference, log=log, summary=summary, executed=executed)


def scored(scenario: Scenario, log: TrackingLog, n_waypoints: int, *,
           headings: np.ndarray | None = None,
           reactive: reaction.ReactiveSensors | None = None
           ) -> tuple[Evaluation, dict[str, list[list[float]]] | None]:
    """The executed evaluation of a simulation, and tracking.json's `observer_poses`.

    Reactive sensors turn as the robot goes (docs/method.md section 10); they do not move it,
    so they are stepped from its log (`reactive`, already stepped chunk by chunk in a closed
    loop, is stepped to the end), and the executed objectives are scored with the poses they
    took.
    """
    if reactive is None:
        reactive = reaction.ReactiveSensors(scenario)
    reactive.advance(log.time, log.executed)
    seen = reactive.recorded(scenario)
    executed = scores.executed_evaluation(seen, log.time, log.executed,
                                          n_waypoints=n_waypoints, headings=headings)
    return executed, reaction.observer_poses(seen, float(log.time[-1]))


def with_executed_observers(summary: TrackingSummary, scenario: Scenario,
                            executed: Evaluation) -> TrackingSummary:
    """The tracking summary with `executed_observers` (each observer's metrics of the executed
    trajectory, as plan.json's `observers`) and `executed_outcomes` (as its `outcomes`,
    docs/method.md section 16)."""
    found = metrics.path_metrics(scenario, executed)
    return dataclasses.replace(
        summary, executed_observers=[o.to_json() for o in found.observers],
        executed_outcomes=outcomes.outcomes_json(outcomes.outcomes(
            scenario, found, teams=metrics.team_metrics(scenario, executed))))
