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
from dubious_sim.world import shortest_paths
from dubious_sim.world.scenario import Scenario

DEFAULT_DURATION_FACTOR = 1.3
"""task.duration's default: this times the fastest timing of the initial path."""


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
        return shortest_paths.initial_path(scenario)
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


def check_replan_period(scenario: Scenario, period: float, *, field: str) -> None:
    """Refuse a replan period the closed loop cannot keep, naming `field` (`task.replan_period`
    with its file, or `--replan`): not a finite number > 0, a scenario with no moving observer
    (no schedule to replan on), or shorter than one waypoint step dt.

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
    if not scenario.moving_observers:
        raise InputError(f"{field} = {period:g}: scenario {scenario.name} has no moving "
                         "observer: the closed loop replans on the schedule of moving "
                         "observers (docs/method.md section 10); with none, run it open loop")
    dt = step(scenario)
    if period < dt * (1 - 1e-12):
        raise InputError(f"{field} = {period:g}: must be at least one waypoint step, "
                         f"task.duration / (planner.waypoints - 1) = {dt:.6g} s")
