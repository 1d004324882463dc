"""The schedule and the closed loop: simulate in chunks, replan the rest at each replan time
(docs/method.md section 10).

Three plain building blocks do the work: the planner's replan (a fixed prefix and a warm
start, `Planner.replan`), timing from any state (`timing.time_schedule`)
and a simulation that runs in chunks (`tracking.simulate`). This module strings them together;
it plans, so it may import planning and observers.
"""

from __future__ import annotations

import dataclasses
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dubious_sim.execution import execute, schedule, timing, tracking
from dubious_sim.execution.timing import TimedTrajectory
from dubious_sim.execution.tracking import TrackingLog, TrackingSummary
from dubious_sim.observers import reaction
from dubious_sim.observers.scores import Evaluation
from dubious_sim.planning.planner import Plan
from dubious_sim.planning.problem import Problem
from dubious_sim.planning.protocol import Planner
from dubious_sim.world import polylines
from dubious_sim.world.scenario import Scenario

REPLAN_SHARE = schedule.REPLAN_SHARE
"""A replan runs this share of the plan's iterations (at least one): 100 of the paper's 1000
for STOMP, from a warm start."""
replan_steps = schedule.replan_steps


@dataclass(frozen=True)
class Replan:
    """One replan of the closed loop."""

    time: float
    """The replan time t_p = m dt, [s] (simulation time)."""
    fixed: int
    """m: waypoints 0..m were fixed (the executed positions at t_0..t_m)."""
    waypoints: np.ndarray
    """The plan after the replan, shape (N, 2), [m]."""
    wall_ms: float
    """Wall time of the replan: re-optimising the rest and timing it, [ms]."""
    cpu_ms: float = 0.0
    """CPU time of the process over the replan (every thread), [ms]: on a loaded machine,
    nearer than the wall time to what the replan takes on an idle one."""


@dataclass(frozen=True)
class LoopEvent:
    """What the closed loop's callback receives: a chunk of the simulation, then the replan
    made at its end (None after the last chunk)."""

    chunk: TrackingLog
    """The samples simulated since the previous event."""
    replan: Replan | None
    """The replan made at the chunk's end; None for the last chunk."""


@dataclass(frozen=True)
class ClosedLoop:
    """What happened when the robot replanned as it went."""

    plan: Plan
    """The initial plan (made at t = 0 with what was known then)."""
    waypoints: np.ndarray
    """The path as finally planned, shape (N, 2), [m]: the executed positions at the replan
    times' waypoints, then the last replan's remainder."""
    replans: tuple[Replan, ...]
    """Every replan, in order."""
    trajectory: TimedTrajectory
    """The reference the robot tracked: each replan's remainder spliced in at its time."""
    log: TrackingLog
    """The simulation, sampled at MuJoCo's timestep."""
    summary: TrackingSummary
    """tracking.json's record (with `replans` and `replan_ms`)."""
    executed: Evaluation
    """The executed trajectory at N uniform times, scored against the true observers."""


def run(problem: Problem, found: Plan, *, planner: Planner, period: float,
        model: tracking.Model | None = None,
        callback: Callable[[LoopEvent], None] | None = None) -> ClosedLoop:
    """Carry out `found` in a closed loop (docs/method.md section 10).

    The simulation runs in chunks. At each replan time t_p = m dt the executed positions at
    t_0..t_m become waypoints 0..m, waypoints m+1..N-2 are re-optimised from the previous plan
    by the plan's planner (its strategy and decoy; the observers as known at t_p,
    `Problem.known`), and the new remainder is timed on the schedule from the reference's state
    at t_p (position, velocity, acceleration: no stop), then spliced into the reference. The
    simulation waits for the replan (its wall time is reported, not simulated).

    Args:
        problem: the prepared problem (on its schedule), the true observers (what is
            scored), with the decoy goal the plan used.
        found: the initial plan, made with what was known at t = 0.
        planner: the planner that made it, which replans.
        period: the replan period, [s] (checked with `schedule.check_replan_period`).
        model: the scene from `tracking.build_model(scenario)`, if already built.
        callback: called after every chunk, with the replan made at its end.

    Raises:
        InputError, TimingError, SimulationError: as `execute.execute`.
    """
    scenario = problem.scenario
    dt = schedule.step(scenario)
    n = scenario.planner.waypoints
    if model is None:
        model = tracking.build_model(scenario)
    waypoints = np.asarray(found.waypoints, dtype=float)
    reference = timing.time_schedule(waypoints, scenario.robot, dt)
    state = tracking.initial_state(model, waypoints[0])
    pieces = [(0.0, waypoints)]  # (start time, the plan that piece of the reference follows)
    logs: list[TrackingLog] = []
    replans: list[Replan] = []
    reactive = reaction.ReactiveSensors(scenario)
    for m in replan_steps(period, dt, n):
        t_p = m * dt
        if t_p >= reference.duration:
            break  # already there
        chunk, state = tracking.simulate(model, reference, state, until=t_p)
        logs.append(chunk)
        began, began_cpu = time.perf_counter(), time.process_time()
        passed = _executed_at(logs, state, model, np.arange(m + 1) * dt, scenario)
        if reactive:  # the poses reactive sensors took so far, then their paths
            reactive.advance(*_samples(logs, state, model))
        warm = _warm_start(waypoints, passed)
        # Reactive sensors as they turned so far, then their paths: what the planner knows.
        seen = Problem(reactive.recorded(scenario, then_path=True), problem.label,
                       problem.world)
        remainder = planner.replan(
            seen, found, warm, fixed=m, rng=replan_generator(scenario.planner.seed, m),
            iterations=max(1, round(REPLAN_SHARE * scenario.planner.iterations)), at=t_p)
        p, v, a = reference.sample(np.array([t_p]))
        after = timing.time_schedule(remainder[m:], scenario.robot, dt,
                                     state=np.stack([p[0], v[0], a[0]]))
        reference = timing.spliced(reference, t_p, after)
        waypoints = remainder
        replans.append(Replan(t_p, m, waypoints, 1e3 * (time.perf_counter() - began),
                              1e3 * (time.process_time() - began_cpu)))
        pieces.append((t_p, waypoints[m:]))
        if callback is not None:
            callback(LoopEvent(chunk, replans[-1]))
    chunk, _ = tracking.simulate(model, reference, state)
    logs.append(chunk)
    if callback is not None:
        callback(LoopEvent(chunk, None))
    log = tracking.joined(logs)
    executed, poses = execute.scored(scenario, log, n, reactive=reactive)
    summary = tracking.tracking_summary(log, reference, waypoints, model=model,
                                        scenario=scenario, executed=executed.objectives)
    summary = execute.with_executed_observers(summary, scenario, executed)
    wall = [r.wall_ms for r in replans]
    summary = dataclasses.replace(
        summary, observer_poses=poses, max_deviation_m=_deviation(reference, pieces),
        replans=len(replans),
        replan_ms=None if not wall else {"median": statistics.median(wall), "max": max(wall)})
    return ClosedLoop(plan=found, waypoints=waypoints, replans=tuple(replans),
                      trajectory=reference, log=log, summary=summary, executed=executed)


OFF_SCHEDULE = 0.01
"""A robot farther than this from its plan's waypoint m at t_p is off schedule, [m]."""


def _warm_start(previous: np.ndarray, executed: np.ndarray) -> np.ndarray:
    """The previous plan with the executed positions (m + 1, 2) as its waypoints 0..m.

    Where the robot is off schedule (behind, say, after the timing slipped), the rest of the
    previous path is paced again from the point of it nearest the robot: the remaining
    waypoints are placed along it with the previous remainder's relative spacing, so the warm
    start asks the robot to go on from where it is, not to catch up in one step.
    """
    m = len(executed) - 1
    warm = previous.copy()
    warm[:m + 1] = executed
    if np.linalg.norm(executed[-1] - previous[m]) <= OFF_SCHEDULE:
        return warm
    chords = np.diff(previous, axis=0)
    lengths = np.linalg.norm(chords, axis=1)
    along = np.r_[0.0, np.cumsum(lengths)]
    # The point of the previous path nearest the robot: its arc length from the start.
    rel = executed[-1] - previous[:-1]
    s = np.clip(np.einsum("ij,ij->i", rel, chords) / np.maximum(lengths**2, 1e-300), 0.0, 1.0)
    gap = np.linalg.norm(rel - s[:, None] * chords, axis=1)
    i = int(np.argmin(gap))
    here = along[i] + s[i] * lengths[i]
    # Remaining waypoints at the previous remainder's relative arc-length positions.
    share = (along[m:] - along[m]) / max(along[-1] - along[m], 1e-300)
    targets = here + share[1:] * (along[-1] - here)
    x = np.interp(targets, along, previous[:, 0])
    y = np.interp(targets, along, previous[:, 1])
    warm[m + 1:] = np.column_stack([x, y])
    warm[-1] = previous[-1]  # the goal exactly
    return warm


def replan_generator(seed: int, fixed: int) -> np.random.Generator:
    """The generator of the replan at waypoint `fixed`: seeded by the plan's seed and m (the
    same input gives the same loop). SFC64 rather than numpy's default PCG64: it draws the
    standard normals, half of a STOMP iteration, about a fifth faster (measured 64 against
    79 us per iteration at the paper's K and N), and no pinned plan depends on it."""
    return np.random.Generator(np.random.SFC64([seed, fixed]))


def _samples(logs: list[TrackingLog], state: tracking.SimulationState, model: tracking.Model
             ) -> tuple[np.ndarray, np.ndarray]:
    """The simulation's samples so far, the state after the last chunk included: times (S,)
    [s] and executed positions (S, 2) [m]."""
    t = np.concatenate([log.time for log in logs] + [[state.step * model.opt.timestep]])
    xy = np.concatenate([log.executed for log in logs] + [state.position[None]])
    return t, xy


def _executed_at(logs: list[TrackingLog], state: tracking.SimulationState,
                 model: tracking.Model, times: np.ndarray, scenario: Scenario) -> np.ndarray:
    """The executed positions at `times` (K,) [s], interpolated between the simulation's
    samples (the state after the last chunk included), kept inside E; shape (K, 2), [m]."""
    t, xy = _samples(logs, state, model)
    out = np.column_stack([np.interp(times, t, xy[:, 0]), np.interp(times, t, xy[:, 1])])
    out[0] = scenario.start  # exactly: the robot starts at rest there
    xmin, ymin, xmax, ymax = scenario.bounds
    return np.clip(out, [xmin, ymin], [xmax, ymax])


def _deviation(reference: TimedTrajectory, pieces: list[tuple[float, np.ndarray]]) -> float:
    """The largest distance of the reference from the polyline of the plan each piece of it
    follows, [m] (`max_deviation_m`)."""
    worst = 0.0
    bounds = [t for t, _ in pieces[1:]] + [reference.duration]
    for (start, polyline), end in zip(pieces, bounds, strict=True):
        times = np.arange(start, end, tracking.SUMMARY_DT)
        if len(times) == 0:
            continue
        position = reference.sample(times)[0]
        worst = max(worst, float(polylines.distance_to_polyline(position, polyline).max()))
    return worst
