"""The schedule of a world whose observers move: its duration and its step (docs/method.md
section 10).

Waypoint j is planned to be passed at t_j = j dt, dt = T / (N - 1). T is `[task] duration`,
or by default 1.3 times the fastest timing of the initial path; a replan period is checked
against dt. Imports ruckig (through `timing`), not MuJoCo, so that a scenario can be put on
its schedule before any engine starts.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from dubious_sim.errors import InputError, ScenarioError
from dubious_sim.execution import timing
from dubious_sim.world import precomputed
from dubious_sim.world.scenario import Scenario

DEFAULT_DURATION_FACTOR = 1.3
"""task.duration's default: this times the fastest timing of the initial path."""
MAX_SIM_SECONDS = 600.0
"""The cap on simulated time (docs/formats.md section 6; `tracking.MAX_SIM_SECONDS`, which
imports MuJoCo): a schedule longer than this cannot be run, and a longer replan period would
never replan."""
REPLAN_SHARE = 0.1
"""A closed loop's replan runs this share of the plan's iterations (at least one): 100 of the
paper's 1000 for STOMP, from a warm start."""
REPLAN_WORK_FACTOR = 10.0
"""Each replan's planning-work units count this many times: a replan also re-times the rest
of the path, simulates up to its time and sets up the planner again, which its iterations do
not show (98 replans of N = 200, 7.9e8 units, took 298 s on the shared 2-core machine, about
370 ns per unit against the 10-30 ns a first plan costs)."""
MAX_REPLANS = 100
"""Replans of one closed loop (docs/formats.md section 6): each also times the rest of the
path and sets up a planner over all N waypoints, work the iteration count does not show (a
replan at every step of N = 200 took over 295 s); a period giving more is refused."""


def scheduled(scenario: Scenario, *, label: str | None = None) -> Scenario:
    """The scenario with its schedule's duration: when an observer moves and `[task] duration`
    is not given, 1.3 times the duration of the fastest timing (`timing.minimum_time`) of the
    initial path (the straight line S -> G_R, or the shortest path around obstacles); a given
    duration is checked against that timing. Without moving observers, the scenario itself.

    Args:
        scenario: as read from its file.
        label: how messages name the file (default the scenario's name).

    Raises:
        ScenarioError: a duration shorter than the initial path's fastest timing (naming
            task.duration).
    """
    if not scenario.moving_observers:
        return scenario
    fastest = timing.minimum_time(unpaced_initial_path(scenario), scenario.robot)
    if scenario.duration is None:
        return dataclasses.replace(scenario, duration=DEFAULT_DURATION_FACTOR * fastest)
    if scenario.duration < fastest:
        where = label if label is not None else scenario.name
        raise ScenarioError(f"{where}: task.duration = {scenario.duration:g}: too short for "
                            f"the robot's limits: the initial path alone takes {fastest:.4g} s "
                            "at its fastest; expected at least that (without task.duration: "
                            f"{DEFAULT_DURATION_FACTOR:g} x that)")
    return scenario


def unpaced_initial_path(scenario: Scenario) -> np.ndarray:
    """The path the default duration is measured on, shape (N, 2), [m]: the straight line
    S -> G_R (the shortest path in free space around obstacles), evenly spaced."""
    if scenario.obstacles:
        return precomputed.initial_path(scenario)
    s = np.linspace(0.0, 1.0, scenario.planner.waypoints)[:, None]
    return (1.0 - s) * np.asarray(scenario.start, dtype=float) + s * scenario.goal_position


def step(scenario: Scenario) -> float:
    """dt = T / (N - 1), [s], of a scenario on its schedule (`scheduled`).

    Raises:
        ScenarioError: the scenario has no duration (it was not prepared,
            `execution.prepare.prepare`).
    """
    dt = scenario.waypoint_step
    if dt is None:
        raise ScenarioError(f"scenario {scenario.name}: no schedule (task.duration) to step on")
    return dt


def check_simulated_time(scenario: Scenario, *, label: str, given: bool) -> None:
    """Refuse, before any work, a schedule longer than the cap on simulated time: a run on
    it simulates every second of it (ruckig itself refuses a segment of about 3e5 s).

    Args:
        scenario: on its schedule (`scheduled`); without moving observers nothing is checked.
        label: how messages name the file.
        given: task.duration was written in the file (else it is the default, 1.3 x the
            fastest timing of the initial path, and the robot's limits or the map must change).

    Raises:
        InputError: one line (exit status 2) naming task.duration and what to change.
    """
    if not scenario.moving_observers or scenario.duration is None:
        return
    if scenario.duration <= MAX_SIM_SECONDS:
        return
    if given:
        raise InputError(f"{label}: task.duration = {scenario.duration:g}: longer than the "
                         f"{MAX_SIM_SECONDS:g} s cap on simulated time; expected a shorter "
                         f"task.duration (at most {MAX_SIM_SECONDS:g} s)")
    raise InputError(f"{label}: task.duration (by default {DEFAULT_DURATION_FACTOR:g} x the "
                     f"initial path's fastest timing) = {scenario.duration:.6g} s: longer than "
                     f"the {MAX_SIM_SECONDS:g} s cap on simulated time; give a shorter "
                     "task.duration, raise the robot's limits or use a smaller map")


def replan_steps(period: float, dt: float, n_waypoints: int) -> list[int]:
    """The waypoints m at which the closed loop replans: the first waypoint time m dt at or
    after each multiple of the period, while a waypoint is left to move (m <= N - 3)."""
    steps: list[int] = []
    k = 1
    while k * period / dt - 1e-9 <= n_waypoints:  # also ends for a period of 1e308
        m = max(math.ceil(k * period / dt - 1e-9), 1)
        if m > n_waypoints - 3:
            break
        if not steps or m > steps[-1]:
            steps.append(m)
        k += 1
    return steps


def replan_work(scenario: Scenario, period: float) -> float:
    """The planning of a closed loop's replans, in the planning-work units of docs/formats.md
    section 6: each replan runs `REPLAN_SHARE` of the iterations over the (rollouts + 1) x N
    waypoints and the observers and goals, as the first plan does, counted
    `REPLAN_WORK_FACTOR` times.

    Args:
        scenario: on its schedule (`scheduled`).
        period: the replan period, [s], checked (`check_replan_period`).
    """
    p = scenario.planner
    replans = len(replan_steps(period, step(scenario), p.waypoints))
    iterations = max(1, round(REPLAN_SHARE * p.iterations))
    return float(REPLAN_WORK_FACTOR * replans * iterations * (p.rollouts + 1) * p.waypoints
                 * (len(scenario.observers) + len(scenario.goals)))


def check_replan_period(scenario: Scenario, period: float, *, field: str) -> None:
    """Refuse a replan period the closed loop cannot keep, naming `field` (`task.replan_period`
    with its file, or `--replan`): not a finite number > 0, longer than the cap on simulated
    time (it would never replan), a scenario with no moving observer (no schedule to replan
    on), shorter than one waypoint step dt, or so short that the loop would replan more than
    `MAX_REPLANS` times.

    Args:
        scenario: on its schedule (`scheduled`).
        period: the replan period, [s].
        field: how the message names the value.

    Raises:
        InputError: one line (exit status 2).
    """
    if isinstance(period, bool) or not (isinstance(period, float | int)
                                         and math.isfinite(period) and period > 0):
        raise InputError(f"{field} = {period!r}: must be a finite number of seconds > 0")
    if period > MAX_SIM_SECONDS:
        raise InputError(f"{field} = {period:g}: must be at most {MAX_SIM_SECONDS:g} s, the "
                         "cap on simulated time (a longer period never replans)")
    if not scenario.moving_observers:
        raise InputError(f"{field} = {period:g}: scenario {scenario.name} has no moving "
                         "observer: the closed loop replans on the schedule of moving "
                         "observers (docs/method.md section 10); with none, run it open loop")
    dt = step(scenario)
    if period < dt * (1 - 1e-12):
        raise InputError(f"{field} = {period:g}: must be at least one waypoint step, "
                         f"task.duration / (planner.waypoints - 1) = {dt:.6g} s")
    replans = len(replan_steps(period, dt, scenario.planner.waypoints))
    if replans > MAX_REPLANS:
        least = dt * math.ceil((scenario.planner.waypoints - 2) / (MAX_REPLANS + 1))
        raise InputError(f"{field} = {period:g}: {replans} replans; at most {MAX_REPLANS} "
                         f"(hard cap): expected a period of at least {least:.6g} s")
