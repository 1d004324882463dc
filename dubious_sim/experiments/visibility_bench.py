"""Benchmark of the visibility stage: masks for a planner's batch among obstacles.

`python -m dubious_sim.experiments.visibility_bench [--repeats N]` prints the median time of
`visibility.model_masks` on 101 x 40 points (the paper's K + 1 rollouts of N waypoints) for 4
sensors among 8 view-blocking boxes, and for the paper's two region observers; medians over
repeats after a warm-up (wall time and this thread's CPU time), never a timed unit test.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np

from dubious_sim.observers import visibility
from dubious_sim.planning import planner
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Observer, Obstacle, Scenario, Sensor

SHELVES = ((-5.0, 1.0, -4.0, 4.5), (-5.0, -4.5, -4.0, -1.0), (-2.0, 1.5, 0.0, 2.5),
           (-2.0, -2.5, 0.0, -1.5), (1.0, 3.0, 2.0, 5.0), (1.0, -5.0, 2.0, -3.0),
           (3.0, -1.0, 3.5, 1.0), (5.5, 2.0, 6.5, 3.0))
"""The 8 boxes [xmin, ymin, xmax, ymax], [m], spread over fig4's map around the route."""


def sensor_scenario() -> Scenario:
    """fig4's map with 4 sensors (fov 60 to 360 deg, range 5 to 12 m) among 8 boxes."""
    base = scenario_file.load("fig4-decoy")
    obstacles = tuple(Obstacle(f"shelf{i}", ((x0, y0), (x1, y0), (x1, y1), (x0, y1)))
                      for i, (x0, y0, x1, y1) in enumerate(SHELVES))
    sensors = (("north", -1.0, (0.0, 5.5), -90.0, 120.0, 9.0),
               ("south", 1.0, (-1.0, -5.5), 80.0, 90.0, 8.0),
               ("east", -0.5, (7.5, 0.0), 180.0, 60.0, 12.0),
               ("tower", 0.5, (-3.0, 0.0), 0.0, 360.0, 5.0))
    observers = tuple(Observer(name, motive, sensor=Sensor(position, heading, fov, reach))
                      for name, motive, position, heading, fov, reach in sensors)
    return dataclasses.replace(base, name="sensors-among-shelves", observers=observers,
                               obstacles=obstacles)


def _medians_s(fn, repeats: int, number: int) -> tuple[float, float]:
    """Median wall time and median CPU time of this thread per call, [s]. On a shared machine
    the wall time includes waiting for a core; the CPU time does not."""
    fn()  # warm-up: loads the compiled kernels
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.thread_time()
        for _ in range(number):
            fn()
        wall.append((time.perf_counter() - start) / number)
        cpu.append((time.thread_time() - start_cpu) / number)
    return statistics.median(wall), statistics.median(cpu)


def run(*, repeats: int = 21, number: int = 50) -> dict:
    """Median time per masks call, [s], for the sensor scene and for fig4's regions."""
    rng = np.random.default_rng(0)
    out = {}
    for label, s in (("sensors", sensor_scenario()),
                     ("regions", scenario_file.load("fig4-decoy"))):
        line = planner.straight_line(s.start, s.goal_position, s.planner.waypoints)
        points = line + rng.normal(0, 0.3, (s.planner.rollouts + 1, s.planner.waypoints, 2))
        model = visibility.view_model(s)
        seen = visibility.model_masks(model, points)
        wall, cpu = _medians_s(lambda m=model, p=points: visibility.model_masks(m, p), repeats,
                               number)
        out[label] = {"median_s": wall, "cpu_median_s": cpu, "observers": len(s.observers),
                      "obstacles": len(s.obstacles), "points": int(points.size // 2),
                      "visible_fraction": float(seen.mean())}
    return out


def format_report(r: dict) -> str:
    lines = []
    for label, x in r.items():
        lines.append(f"masks, {label:8s} {x['points']} points x {x['observers']} observers x "
                     f"{x['obstacles']} obstacles: median {x['median_s'] * 1e3:.3f} ms wall, "
                     f"{x['cpu_median_s'] * 1e3:.3f} ms CPU ({x['visible_fraction']:.0%} "
                     "visible)")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=21, help="timed repeats (median)")
    args = parser.parse_args()
    print(format_report(run(repeats=args.repeats)))


if __name__ == "__main__":
    main()
