"""Use dubious-sim from Python: the whole job in one call, then the stages one by one.

    python scripts/api_example.py [SCENARIO] [--out DIR] [--iterations N]

The first part is what `dubious-sim run SCENARIO --out DIR` does (the files go to DIR, by
default a temporary folder); the second scores the plan against the straight line and times
and tracks it again, to show the stage functions and their records.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

from dubious_sim import pipeline
from dubious_sim.execution import execute
from dubious_sim.observers import scores
from dubious_sim.planning import planner


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="fig3a")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--iterations", type=int, default=None)
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp()) / "run"

    # The whole job: plan, baselines, timing, simulation, recording, figure; typed results.
    result = pipeline.run(args.scenario, pipeline.RunOptions(out=out, iterations=args.iterations),
                          progress=lambda event: None)  # e.g. print(event.stage)
    print(f"wrote {', '.join(p.name for p in result.files)} to {result.out}")

    # The stages, on the records the job returned.
    s, plan = result.scenario, result.plan
    line = planner.baseline(s, "straight")
    assert line is not None
    for label, path in (("dubious", plan.waypoints), ("straight", line.waypoints)):
        e = scores.evaluate(s, path)
        legibility = ", ".join(f"{o.name} {e.scores.legibility[i]:.3f}"
                               for i, o in enumerate(s.observers))
        print(f"{label:9s} J = {float(e.objective):.3f}  legibility: {legibility}")
    done = execute.execute(s, plan.waypoints)  # ruckig, MuJoCo, the executed objectives
    summary = done.summary
    # The same record as the job's, but for the wall-clock time of the simulation.
    assert dataclasses.replace(summary, sim_wall_s=result.tracking.sim_wall_s) == result.tracking
    print(f"timed in {done.trajectory.duration:.2f} s; tracked with max error "
          f"{summary.max_error_m * 1e3:.3f} mm; executed J = {summary.executed_objective:.3f} "
          "(as tracking.json says)")


if __name__ == "__main__":
    main()
