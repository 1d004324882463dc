"""Forecasting moving sensors from the poses seen so far (docs/method.md section 10)."""

from __future__ import annotations

import dataclasses

import numpy as np

from dubious_sim.observers import forecast
from dubious_sim.planning import planner
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Keyframe, Sensor

BOUNDS = (-8.0, -6.0, 8.0, 6.0)


def sensor(*keys: tuple[float, float, float, float]) -> Sensor:
    path = tuple(Keyframe(t, (x, y), h) for t, x, y, h in keys)
    return Sensor(position=path[0].position, heading_deg=path[0].heading_deg, fov_deg=60.0,
                  range=5.0, path=path)


def forecast_error(truth: Sensor, at: float, until: float) -> tuple[float, float, str]:
    """The largest position [m] and heading [deg] error of the forecast made at `at` over
    [at, until], and the rule it used."""
    path, rule = forecast.forecast_path(truth, at, until, BOUNDS)
    known = dataclasses.replace(truth, path=path)
    times = np.linspace(at, until, 200)
    xy, heading = truth.poses(times)
    fxy, fheading = known.poses(times)
    return (float(np.abs(xy - fxy).max()),
            float(np.degrees(np.abs(heading - fheading)).max()), rule.kind)


def test_a_constant_velocity_walker_is_forecast_along_its_line() -> None:
    walker = sensor((0.0, -6.0, -4.5, 60.0), (14.0, 4.0, -5.5, 120.0))
    position, heading, kind = forecast_error(walker, 5.0, 14.0)
    assert kind == "constant"
    assert position < 1e-6 and heading < 1e-6


def test_a_periodic_sweep_is_forecast_once_it_has_turned_back() -> None:
    # Still, turning -30 -> -150 -> -30 ... every 4 s.
    sweep = sensor(*[(4.0 * k, 0.0, 5.5, -30.0 if k % 2 == 0 else -150.0) for k in range(6)])
    position, heading, kind = forecast_error(sweep, 6.05, 20.0)
    assert kind == "sweep"
    assert position < 1e-9 and heading < 1.0
    # Before it turns back, a constant turn rate: right until the turn-around.
    position, heading, kind = forecast_error(sweep, 2.0, 4.0)
    assert kind == "constant" and heading < 1e-6
    # ... and wrong after it: the held rate overshoots the sweep's end.
    assert forecast_error(sweep, 2.0, 6.0)[1] > 30.0


def test_a_wobble_below_the_sweep_threshold_is_no_sweep() -> None:
    wobble = sensor((0.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 5.0), (2.0, 0.0, 0.0, 0.0),
                    (3.0, 0.0, 0.0, 5.0))
    assert forecast.fit(*forecast.seen_poses(wobble, 2.5)).kind == "constant"


def test_nothing_seen_at_the_start_is_held() -> None:
    walker = sensor((0.0, -6.0, -4.5, 60.0), (14.0, 4.0, -5.5, 120.0))
    path, rule = forecast.forecast_path(walker, 0.0, 14.0, BOUNDS)
    assert rule.kind == "hold"
    assert [k.position for k in path] == [(-6.0, -4.5)] * 2


def test_a_forecast_stays_inside_the_bounds() -> None:
    walker = sensor((0.0, 6.0, 0.0, 0.0), (2.0, 7.5, 0.0, 0.0))  # 0.75 m/s east, to the wall
    path, _ = forecast.forecast_path(walker, 1.0, 20.0, BOUNDS)
    assert max(k.position[0] for k in path) == BOUNDS[2]


def test_the_planner_knows_the_forecast_at_a_replan() -> None:
    s = dataclasses.replace(scenario_file.load("ally-alongside"), duration=14.0,
                            observer_knowledge="forecast")
    known = planner.known_scenario(s, 5.0)
    (truth,), (seen,) = ([o.sensor for o in x.observers] for x in (s, known))
    times = np.linspace(5.0, 14.0, 50)
    assert np.allclose(truth.poses(times)[0], seen.poses(times)[0], atol=1e-6)
    # At t = 0 it is held, as with "current".
    held = dataclasses.replace(s, observer_knowledge="current")
    assert planner.known_scenario(s, 0.0).observers == planner.known_scenario(held, 0.0).observers
