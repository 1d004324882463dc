"""Benchmark of planning around obstacles (docs/method.md section 9): the fig4 setting with four
box obstacles, and with two sensors in place of its regions once sensors are modelled.

Run `python -m dubious_sim.experiments.world_bench [--repeats N]`; medians over repeats, wall
time (and process time, which other processes on the machine disturb less).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dubious_sim.observers import visibility
from dubious_sim.planning import collision, planner
from dubious_sim.world import distances, precomputed, scenario_file
from dubious_sim.world.scenario import Observer, Obstacle, Scenario, Sensor

BOXES = ((-4.5, -1.5, -4.0, -0.5), (-1.0, -3.0, -0.5, -2.0), (1.5, 1.0, 2.5, 1.5),
         (2.0, -2.5, 2.5, -1.5))
"""Four boxes [xmin, ymin, xmax, ymax] across fig. 4's paths, [m]."""
SENSORS = (("ally", 1.0, Sensor(position=(-1.0, -5.5), heading_deg=90.0, fov_deg=90.0,
                                range=9.0)),
           ("guard", -1.0, Sensor(position=(1.0, 5.5), heading_deg=-90.0, fov_deg=90.0,
                                  range=9.0)))
"""Two sensors in place of fig. 4's +1 and -1 regions."""


@dataclass(frozen=True)
class Timing:
    """Medians of one measurement."""

    name: str
    """What was timed."""
    wall_s: float
    """Median wall time, [s]."""
    cpu_s: float
    """Median process time, [s]."""


def world_scenario(*, sensors: bool) -> Scenario:
    """fig4-decoy with `BOXES`, and `SENSORS` as its observers if asked."""
    s = scenario_file.load("fig4-decoy")
    boxes = tuple(Obstacle(f"box{k}", ((x0, y0), (x1, y0), (x1, y1), (x0, y1)))
                  for k, (x0, y0, x1, y1) in enumerate(BOXES))
    s = dataclasses.replace(s, name="fig4-boxes", obstacles=boxes)
    if sensors:
        observers = tuple(Observer(name, motive, sensor=sensor)
                          for name, motive, sensor in SENSORS)
        s = dataclasses.replace(s, name="fig4-boxes-sensors", observers=observers)
    return s


def sensors_modelled(s: Scenario) -> bool:
    """Whether the visibility stage sees the scenario's sensors."""
    try:
        visibility.masks(s, np.array([s.start]))
    except NotImplementedError:
        return False
    return True


def measure(name: str, work: Callable[[], object], repeats: int, *,
            before: Callable[[], None] | None = None, calls: int = 1) -> Timing:
    """Median wall and process time of `work` (per call of `calls` in a row)."""
    walls, cpus = [], []
    for _ in range(repeats):
        if before is not None:
            before()
        wall, cpu = time.perf_counter(), time.process_time()
        for _ in range(calls):
            work()
        walls.append((time.perf_counter() - wall) / calls)
        cpus.append((time.process_time() - cpu) / calls)
    return Timing(name, float(np.median(walls)), float(np.median(cpus)))


def run(*, repeats: int = 5) -> list[Timing]:
    """Every measurement, warm (numba compiled; "cold world": `precomputed.clear()` first, so
    the free space, graphs, shortest paths, field and view model are made again)."""
    out = []
    for sensors in (False, True):
        s = world_scenario(sensors=sensors)
        if sensors and not sensors_modelled(s):
            continue
        planner.plan(dataclasses.replace(s, planner=dataclasses.replace(s.planner,
                                                                        iterations=2)))
        rng = np.random.default_rng(0)
        rollouts = precomputed.initial_path(s) + rng.normal(0.0, 0.2, (101, 40, 2))
        space = precomputed.of(s).space
        label = s.name
        out += [
            measure(f"{label}: free space, graph and geodesic field (cold)",
                    functools.partial(precomputed.field, s), repeats,
                    before=precomputed.clear),
            measure(f"{label}: goal_sq_distances on 101 x 40 points",
                    functools.partial(distances.goal_sq_distances, s, rollouts), repeats,
                    calls=200),
            measure(f"{label}: collision cost on 101 x 40 points",
                    functools.partial(collision.collision_cost, space, rollouts), repeats,
                    calls=200),
            measure(f"{label}: one 1000-iteration plan (world cached)",
                    functools.partial(planner.plan, s), repeats),
            measure(f"{label}: one 1000-iteration plan (cold world)",
                    functools.partial(planner.plan, s), repeats, before=precomputed.clear),
        ]
    paper = scenario_file.load("fig4-decoy")
    out.append(measure("fig4-decoy (no obstacles): one 1000-iteration plan",
                       functools.partial(planner.plan, paper), repeats))
    return out


def format_report(timings: list[Timing]) -> str:
    """One line per measurement."""
    lines = []
    for t in timings:
        scale, unit = (1e6, "us") if t.wall_s < 1e-3 else (1e3, "ms")
        lines.append(f"{t.name}: {t.wall_s * scale:.1f} {unit} wall, "
                     f"{t.cpu_s * scale:.1f} {unit} cpu (median)")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    print(format_report(run(repeats=parser.parse_args().repeats)))


if __name__ == "__main__":
    main()
