"""Use dubious-sim from Python: load a scenario, plan, score, time and track (no files written).

    python scripts/api_example.py [SCENARIO] [--iterations N]
"""

from __future__ import annotations

import argparse
import dataclasses

from dubious_sim.execution import timing, tracking
from dubious_sim.observers import scores
from dubious_sim.planning import planner
from dubious_sim.world import scenario_file


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="fig3a")
    parser.add_argument("--iterations", type=int, default=None)
    args = parser.parse_args()

    s = scenario_file.load(args.scenario)
    if args.iterations is not None:
        s = dataclasses.replace(s, planner=dataclasses.replace(s.planner,
                                                               iterations=args.iterations))
    plan = planner.plan(s)
    line = planner.baseline(s, "straight")
    assert line is not None
    for label, path in (("dubious", plan.waypoints), ("straight", line.waypoints)):
        e = scores.evaluate(s, path)
        legibility = ", ".join(f"{o.name} {e.scores.legibility[i]:.3f}"
                               for i, o in enumerate(s.observers))
        print(f"{label:9s} J = {float(e.objective):.3f}  legibility: {legibility}")
    trajectory = timing.time_parameterize(plan.waypoints, s.robot)
    log = tracking.track(tracking.build_model(s), trajectory)
    print(f"timed in {trajectory.duration:.2f} s; tracked with max error "
          f"{log.error.max() * 1e3:.3f} mm")


if __name__ == "__main__":
    main()
