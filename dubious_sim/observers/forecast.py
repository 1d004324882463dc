"""Forecasting a moving sensor from the poses seen so far (docs/method.md section 10,
`observer_knowledge = "forecast"`).

At planning time t_p the planner has watched each moving sensor at t = 0, 0.1, ..., t_p. Its
position is forecast at constant velocity, and its heading at a constant turn rate, both fitted
by least squares over the last `WINDOW_S` seconds; when the heading history shows a sweep (it
turned back at least once, each leg turning at least `SWEEP_MIN_DEG`), the heading is forecast
as that sweep going on: back and forth between the ends seen, at the last whole leg's rate.
numpy only: the planner calls it at every replan.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass

import numpy as np

from dubious_sim.world.scenario import Keyframe, Observer, Sensor

HISTORY_DT = 0.1
"""The poses seen: one every this many seconds from t = 0 up to t_p (and t_p itself), [s]."""
WINDOW_S = 2.0
"""Constant velocity and turn rate are fitted over the poses of the last this many seconds."""
SWEEP_MIN_DEG = 10.0
"""A turn of the heading counts as a leg of a sweep only if it turns at least this, [deg]."""
STILL_RAD = 1e-9
"""Heading steps smaller than this, [rad], neither turn nor end a leg."""
KEY_DT = 0.25
"""The forecast's keyframes are this far apart, [s] (and the sweep's turn-arounds exactly)."""
MAX_TURN_RATE_DEG_S = 180.0 / KEY_DT / 2.0
"""A fitted turn rate is clipped to this, [deg/s]: consecutive keyframes then differ by at most
90 degrees, so their interpolation (along the shorter arc) follows the forecast."""
TAIL_S = 5.0
"""The forecast runs this long past the horizon asked for (a robot that slips), [s]."""


@dataclass(frozen=True)
class Forecast:
    """How a sensor's motion was forecast at one planning time."""

    kind: str
    """"hold" (nothing to fit: t_p = 0), "constant" (velocity and turn rate) or "sweep"."""
    velocity: tuple[float, float]
    """Fitted velocity (2,), [m/s]."""
    turn_rate_deg_s: float
    """Fitted turn rate ("constant"), or the sweep's rate with its current sign, [deg/s]."""
    sweep_deg: tuple[float, float] | None
    """The sweep's ends (low, high) in the unwrapped heading, [deg]; None unless "sweep"."""


def seen_poses(sensor: Sensor, at: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The poses seen up to time `at`: times (T,) [s] every `HISTORY_DT` and `at` itself,
    positions (T, 2) [m] and unwrapped headings (T,) [rad]."""
    times = np.arange(0.0, at, HISTORY_DT)
    times = np.append(times[times < at - 1e-9], at)
    xy, heading = sensor.poses(times)
    return times, xy, np.unwrap(heading)


def fit(times: np.ndarray, xy: np.ndarray, heading: np.ndarray) -> Forecast:
    """The forecast rule on a history of poses (times increasing, headings unwrapped [rad])."""
    if len(times) < 2:
        return Forecast("hold", (0.0, 0.0), 0.0, None)
    window = times >= times[-1] - WINDOW_S - 1e-9
    t = times[window]
    velocity = (_slope(t, xy[window, 0]), _slope(t, xy[window, 1]))
    sweep = _sweep(times, heading)
    if sweep is not None:
        return Forecast("sweep", velocity, sweep[0], sweep[1])
    rate = math.degrees(_slope(t, heading[window]))
    rate = float(np.clip(rate, -MAX_TURN_RATE_DEG_S, MAX_TURN_RATE_DEG_S))
    return Forecast("constant", velocity, rate, None)


def forecast_path(sensor: Sensor, at: float, until: float,
                  bounds: tuple[float, float, float, float]) -> tuple[tuple[Keyframe, ...],
                                                                       Forecast]:
    """The sensor's keyframes as the planner knows them at `at`: those before `at` (it was
    watched), its pose at `at`, then the forecast every `KEY_DT` to `until` + `TAIL_S`
    (positions kept inside `bounds`).

    Returns:
        The keyframes, and the forecast they follow.
    """
    times, xy, heading = seen_poses(sensor, at)
    rule = fit(times, xy, heading)
    kept = [k for k in sensor.path if k.t < at]
    end = max(until, at) + TAIL_S
    future = np.arange(at, end + 1e-9, KEY_DT)
    if rule.kind == "hold":
        future = np.array([at, at + 1.0])  # held, two keyframes so that it still moves
    if rule.kind == "sweep":
        future = np.union1d(future, _turn_times(rule, heading[-1], at, end))
    dt = future - at
    xmin, ymin, xmax, ymax = bounds
    x = np.clip(xy[-1, 0] + rule.velocity[0] * dt, xmin, xmax)
    y = np.clip(xy[-1, 1] + rule.velocity[1] * dt, ymin, ymax)
    h = _headings(rule, heading[-1], dt)
    kept += [Keyframe(float(tk), (float(xk), float(yk)), float(math.degrees(hk)))
             for tk, xk, yk, hk in zip(future, x, y, h, strict=True)]
    return tuple(kept), rule


def forecast_observer(observer: Observer, at: float, until: float,
                      bounds: tuple[float, float, float, float]) -> Observer:
    """A moving sensor observer with its path as forecast at `at` (`forecast_path`)."""
    sensor = observer.sensor
    assert sensor is not None
    path, _ = forecast_path(sensor, at, until, bounds)
    return dataclasses.replace(observer, sensor=dataclasses.replace(sensor, path=path))


def _slope(t: np.ndarray, v: np.ndarray) -> float:
    """The least-squares slope of v over t."""
    dt = t - t.mean()
    return float(np.dot(dt, v - v.mean()) / max(float(np.dot(dt, dt)), 1e-300))


def _sweep(times: np.ndarray, heading: np.ndarray) -> tuple[float, tuple[float, float]] | None:
    """(signed rate [deg/s], (low, high) [deg]) of the sweep the heading history shows, or
    None: a sweep needs at least one turn-around, and each leg before the current one must
    turn at least `SWEEP_MIN_DEG`."""
    step = np.diff(heading)
    moving = np.abs(step) > STILL_RAD
    if moving.sum() < 2:
        return None
    sign = np.sign(step[moving])
    index = np.flatnonzero(moving)
    turns = np.flatnonzero(sign[1:] != sign[:-1])  # the leg ends after step index[turns]
    if len(turns) == 0:
        return None
    # Leg boundaries in samples: the start, each turn-around, now.
    ends = [0] + [int(index[i]) + 1 for i in turns] + [len(heading) - 1]
    legs = list(itertools.pairwise(ends))
    whole = legs[:-1]
    arcs = [abs(math.degrees(heading[b] - heading[a])) for a, b in whole]
    if min(arcs) < SWEEP_MIN_DEG:
        return None
    turned = np.degrees(heading[ends[1:-1]])
    if len(turned) >= 2:
        low, high = sorted((float(turned[-1]), float(turned[-2])))
    else:
        low, high = sorted((float(turned[0]), float(math.degrees(heading[0]))))
    a, b = whole[-1]
    rate = abs(math.degrees(heading[b] - heading[a])) / max(times[b] - times[a], 1e-300)
    rate = min(rate, MAX_TURN_RATE_DEG_S)
    return float(sign[-1]) * rate, (low, high)


def _headings(rule: Forecast, now: float, dt: np.ndarray) -> np.ndarray:
    """The forecast headings [rad] `dt` (T,) [s] after now (heading `now` [rad])."""
    if rule.kind != "sweep":
        return now + math.radians(rule.turn_rate_deg_s) * dt
    assert rule.sweep_deg is not None
    low, high = (math.radians(v) for v in rule.sweep_deg)
    width = high - low
    if width <= 0:
        return np.full_like(dt, now)
    rate = math.radians(rule.turn_rate_deg_s)
    # The triangle wave through `now` moving with `rate`: unfold it to a phase along 2 widths.
    offset = float(np.clip(now - low, 0.0, width))
    phase = offset if rate >= 0 else 2 * width - offset
    u = np.mod(phase + abs(rate) * dt, 2 * width)
    return low + np.where(u <= width, u, 2 * width - u)


def _turn_times(rule: Forecast, now: float, at: float, end: float) -> np.ndarray:
    """The times in [at, end] [s] at which the forecast sweep turns around."""
    assert rule.sweep_deg is not None
    low, high = (math.radians(v) for v in rule.sweep_deg)
    width, rate = high - low, abs(math.radians(rule.turn_rate_deg_s))
    if width <= 0 or rate == 0:
        return np.empty(0)
    offset = float(np.clip(now - low, 0.0, width))
    first = (width - offset if rule.turn_rate_deg_s >= 0 else offset) / rate
    return at + np.arange(first, end - at + 1e-9, width / rate)
