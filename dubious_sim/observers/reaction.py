"""Reactive sensors simulated beside the robot, and the poses every moving observer took
(docs/method.md section 10).

A reactive sensor (`Sensor.react`) moves along its path, but its heading answers the robot:
once it has seen the robot for `after_s` seconds without a break it turns toward it at
`turn_rate_deg_s`, and when it loses it it turns back to its path's heading at the same rate.
Its pose is stepped every `REACT_DT` from the robot's executed positions, causally (the pose
at t_k from the pose and the robot at t_{k-1}), so it can be stepped chunk by chunk as the
simulation runs; the poses it took are what the executed objectives are scored with.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from dubious_sim.observers import visibility
from dubious_sim.world.scenario import Keyframe, Scenario, Sensor

REACT_DT = 0.1
"""A reactive sensor's step, and the spacing of the recorded observer poses, [s]."""


class ReactiveSensors:
    """The reactive sensors of a scenario, stepped as the robot's simulation runs."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.rows = [i for i, o in enumerate(scenario.observers) if o.reactive]
        self._views = {i: visibility.pack((scenario.observers[i],), scenario.obstacles)
                       for i in self.rows}
        self._poses: dict[int, list[tuple[float, float, float, float]]] = {}
        self._seen_for: dict[int, float | None] = {}
        for i in self.rows:
            sensor = self._sensor(i)
            xy, heading = sensor.poses(np.zeros(1))
            self._poses[i] = [(0.0, float(xy[0, 0]), float(xy[0, 1]), float(heading[0]))]
            self._seen_for[i] = None

    def __bool__(self) -> bool:
        return bool(self.rows)

    def _sensor(self, i: int) -> Sensor:
        sensor = self.scenario.observers[i].sensor
        assert sensor is not None
        return sensor

    def advance(self, times: np.ndarray, positions: np.ndarray) -> None:
        """Step every reactive sensor up to the last of the robot's samples (S,) [s] and
        (S, 2) [m] (all samples so far, times increasing from 0)."""
        if not self.rows:
            return
        end = float(times[-1])
        for i in self.rows:
            poses = self._poses[i]
            while (len(poses)) * REACT_DT <= end + 1e-9:
                k = len(poses)
                robot = np.array([np.interp((k - 1) * REACT_DT, times, positions[:, 0]),
                                  np.interp((k - 1) * REACT_DT, times, positions[:, 1])])
                poses.append(self._step(i, k, robot))

    def _step(self, i: int, k: int, robot: np.ndarray) -> tuple[float, float, float, float]:
        """Pose k of sensor row i from pose k - 1 and the robot at t_{k-1}."""
        sensor = self._sensor(i)
        react = sensor.react
        assert react is not None
        _, x, y, h = self._poses[i][-1]
        pose = np.array([[[[x, y, math.cos(h), math.sin(h)]]]])
        seen = bool(visibility.model_masks(self._views[i], robot[None, None],
                                           poses=pose)[0, 0, 0])
        before = self._seen_for[i]
        self._seen_for[i] = (0.0 if before is None else before + REACT_DT) if seen else None
        t = k * REACT_DT
        xy, path_heading = sensor.poses(np.array([(k - 1) * REACT_DT, t]))
        turn = math.radians(react.turn_rate_deg_s) * REACT_DT
        if seen and self._seen_for[i] >= react.after_s - 1e-9:
            bearing = math.atan2(robot[1] - y, robot[0] - x)
            h = h + float(np.clip(_wrapped(bearing - h), -turn, turn))
        else:  # back toward the path's heading (or on it)
            off = _wrapped(h - float(path_heading[0]))
            back = math.copysign(max(abs(off) - turn, 0.0), off)
            h = h + float(path_heading[1] - path_heading[0]) + (back - off)
        return (t, float(xy[1, 0]), float(xy[1, 1]), h)

    def recorded(self, scenario: Scenario, *, then_path: bool = False) -> Scenario:
        """The scenario with each reactive sensor following the poses it took (keyframes every
        `REACT_DT`, no reaction); with `then_path`, its own path's keyframes after them (what
        the planner assumes of its future)."""
        if not self.rows:
            return scenario
        observers = list(scenario.observers)
        for i in self.rows:
            sensor = self._sensor(i)
            keys = [Keyframe(t, (x, y), math.degrees(h)) for t, x, y, h in self._poses[i]]
            if then_path:
                keys += [k for k in sensor.path if k.t > keys[-1].t + 1e-9]
            if len(keys) < 2:
                keys.append(Keyframe(keys[0].t + REACT_DT, keys[0].position,
                                     keys[0].heading_deg))
            observers[i] = dataclasses.replace(observers[i], sensor=dataclasses.replace(
                sensor, path=tuple(keys), react=None))
        return dataclasses.replace(scenario, observers=tuple(observers))


def _wrapped(angle: float) -> float:
    """An angle in [-pi, pi), [rad]."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def observer_poses(scenario: Scenario, duration: float) -> dict[str, list[list[float]]] | None:
    """tracking.json's `observer_poses`: every moving observer's pose [t, x, y, heading_deg]
    every `REACT_DT` from 0 to `duration` [s] (reactive sensors as recorded: pass the scenario
    from `ReactiveSensors.recorded`); None when no observer moves."""
    moving = [o for o in scenario.observers if o.moving]
    if not moving:
        return None
    times = np.arange(0, math.floor(duration / REACT_DT + 1e-9) + 1) * REACT_DT
    out = {}
    for o in moving:
        assert o.sensor is not None
        xy, heading = o.sensor.poses(times)
        out[o.name] = np.column_stack([times, xy, np.degrees(heading)]).round(9).tolist()
    return out


def plan_assumes_path(scenario: Scenario) -> str | None:
    """The note `plan` prints once when a sensor reacts: planning alone, its pose is assumed
    from its path (`run` simulates its reaction); None without reactive sensors."""
    names = [o.name for o in scenario.observers if o.reactive]
    if not names:
        return None
    return (f"note: {', '.join(names)} react{'s' if len(names) == 1 else ''} to the robot "
            "(sensor.react): planning alone, the pose is assumed from the path; `run` "
            "simulates the reaction")


def with_poses(scenario: Scenario, poses: dict[str, list[list[float]]] | None) -> Scenario:
    """The scenario with each reactive sensor following recorded poses (tracking.json's
    `observer_poses`: [t, x, y, heading_deg] rows), no reaction: what the executed objectives
    are scored with, and what the recording draws."""
    if not poses:
        return scenario
    observers = list(scenario.observers)
    for i, o in enumerate(observers):
        if o.reactive and o.name in poses:
            assert o.sensor is not None
            keys = tuple(Keyframe(float(t), (float(x), float(y)), float(h))
                         for t, x, y, h in poses[o.name])
            observers[i] = dataclasses.replace(o, sensor=dataclasses.replace(
                o.sensor, path=keys, react=None))
    return dataclasses.replace(scenario, observers=tuple(observers))
