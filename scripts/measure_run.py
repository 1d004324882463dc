"""Peak memory and wall time of `dubious-sim run` on a scenario at the limits of the caps.

    python scripts/measure_run.py [--scenario stress|largest|FILE] [--repeats 3] [--limit-gb 6]
    python scripts/measure_run.py --command "generate {out} --count 10000 --goals 12 ..."

`stress` is issue 14's example: 64 goals x 64 observers on a 600 m x 20 m map, 1 rollout,
1 iteration, a trajectory of about 590 s. `largest` adds 1000-vertex regions, 1000 waypoints
and STOMP settings just under the planning-work cap. `polygons` is the largest obstacle the
obstacle-work cap accepts (a 270-vertex star, 945 corner nodes x 270 vertices) at 30
iterations; `moving` is 64 moving sensors over a 590 s schedule (1 rollout, 1 iteration).
Each repeat runs the command in a fresh
process; its whole process tree's resident memory is sampled every 50 ms (the planner's
helper process included), and the tree is killed if it passes --limit-gb (so that a run that
would exhaust a shared machine does not). Prints the median and the range of the repeats.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def stress_toml(*, vertices: int = 4, waypoints: int = 40, rollouts: int = 1,
                iterations: int = 1) -> str:
    """64 goals, 64 observers (boxes, or circles of `vertices` vertices), a 590 s path."""
    lines = ['name = "stress"', 'description = "64 goals x 64 observers, about 590 s"',
             "[environment]", "bounds = [0.0, -10.0, 600.0, 10.0]", "start = [1.0, 0.0]"]
    for g in range(64):
        x = 565.0 if g == 0 else 300 + 299 * g / 64
        y = 0.0 if g == 0 else -9 + 18 * ((g * 7) % 64) / 64
        lines += ["[[goals]]", f'name = "G{g}"', f"position = [{x}, {y}]"]
    lines += ["[task]", 'true_goal = "G0"', 'decoy_goal = "G1"', 'strategy = "decoy"']
    for o in range(64):
        x0 = 600 * o / 64
        lines += ["[[observers]]", f'name = "o{o}"', f"motive = {1.0 if o % 2 else -1.0}"]
        if vertices == 4:
            lines.append(f"box = [{x0}, -10.0, {x0 + 600 / 64 * 1.5}, 8.0]")
        else:
            ring = [(x0 + 5 + 4.9 * math.cos(2 * math.pi * k / vertices),
                     4.9 * math.sin(2 * math.pi * k / vertices)) for k in range(vertices)]
            lines.append("region = [" + ", ".join(f"[{x!r}, {y!r}]" for x, y in ring) + "]")
    lines += ["[planner]", f"waypoints = {waypoints}", f"iterations = {iterations}",
              f"rollouts = {rollouts}"]
    return "\n".join(lines) + "\n"


def polygon_toml(*, obstacles: int = 1, vertices: int = 1000, iterations: int = 30) -> str:
    """Obstacles of `vertices` vertices each (star-shaped rings of alternating radii, so every
    other corner is convex) between the start and three goals on a 40 m x 40 m map."""
    lines = ['name = "polygons"', f'description = "{obstacles} obstacles of {vertices} vertices"',
             "[environment]", "bounds = [0.0, 0.0, 40.0, 40.0]", "start = [1.0, 20.0]"]
    for g, y in enumerate((5.0, 20.0, 35.0)):
        lines += ["[[goals]]", f'name = "G{g + 1}"', f"position = [39.0, {y}]"]
    lines += ["[task]", 'true_goal = "G2"', 'decoy_goal = "G1"', 'strategy = "decoy"',
              "[[observers]]", 'name = "o"', "motive = 1.0", "box = [0.0, 0.0, 20.0, 40.0]"]
    for k in range(obstacles):
        cx, cy = 10.0 + 20.0 * (k % 2), 10.0 + 20.0 * (k // 2 % 2)
        ring = [(cx + (4.0 if j % 2 else 3.6) * math.cos(2 * math.pi * j / vertices),
                 cy + (4.0 if j % 2 else 3.6) * math.sin(2 * math.pi * j / vertices))
                for j in range(vertices)]
        lines += ["[[obstacles]]", f'name = "star{k}"',
                  "polygon = [" + ", ".join(f"[{x!r}, {y!r}]" for x, y in ring) + "]"]
    lines += ["[planner]", "waypoints = 40", f"iterations = {iterations}"]
    return "\n".join(lines) + "\n"


def moving_toml(*, sensors: int = 16, duration: float = 590.0, waypoints: int = 40,
                replan: float | None = None) -> str:
    """`sensors` moving sensors turning over a map about `duration` m long for `duration` s
    (at the default limits the straight path takes about 0.96 of that); with `replan`, a
    closed loop of that period."""
    length = round(duration + 10.0)
    lines = ['name = "moving"', f'description = "{sensors} moving sensors for {duration:g} s"',
             "[environment]", f"bounds = [0.0, -10.0, {length}.0, 10.0]", "start = [1.0, 0.0]"]
    for g, y in enumerate((-8.0, 0.0, 8.0)):
        lines += ["[[goals]]", f'name = "G{g + 1}"', f"position = [{0.95 * duration!r}, {y}]"]
    lines += ["[task]", 'true_goal = "G2"', 'decoy_goal = "G1"', 'strategy = "decoy"',
              f"duration = {duration!r}"]
    if replan is not None:
        lines.append(f"replan_period = {replan!r}")
    for o in range(sensors):
        x0 = length * (o + 0.5) / sensors
        lines += ["[[observers]]", f'name = "s{o}"', f"motive = {1.0 if o % 2 else -1.0}",
                  f"sensor = {{ path = [[0.0, {x0!r}, 9.0, -60.0], [{duration!r}, {x0!r}, 9.0,"
                  " -120.0]], fov_deg = 60.0, range = 25.0 }"]
    lines += ["[planner]", f"waypoints = {waypoints}", "iterations = 1", "rollouts = 1"]
    return "\n".join(lines) + "\n"


def tree_rss(pid: int) -> int:
    """Resident memory of a process and all its descendants, [bytes]."""
    total = 0
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                total += int(line.split()[1]) * 1024
        children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return total
    return total + sum(tree_rss(int(child)) for child in children)


def measure(argv: list[str], limit: float) -> tuple[int, float, float, str]:
    """One run of `dubious-sim ARGV`: exit status, wall time [s], peak tree RSS [bytes], the
    last stderr line. Stderr goes to a file (a command's progress can fill a pipe)."""
    start = time.monotonic()
    with tempfile.TemporaryFile("w+") as err_file:
        proc = subprocess.Popen([sys.executable, "-m", "dubious_sim.cli", *argv],
                                stdout=subprocess.DEVNULL, stderr=err_file, text=True)
        peak = 0
        while proc.poll() is None:
            peak = max(peak, tree_rss(proc.pid))
            if peak > limit:
                proc.kill()
                proc.wait()
                return -9, time.monotonic() - start, peak, f"killed above {limit / 2**30:g} GB"
            time.sleep(0.05)
        wall = time.monotonic() - start
        err_file.seek(0)
        err = err_file.read().replace("\r", "\n").strip()
    return proc.returncode, wall, peak, err.splitlines()[-1] if err else ""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="stress",
                        help="stress, largest, polygons, moving or a TOML file")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--limit-gb", type=float, default=6.0)
    parser.add_argument("--command", default=None,
                        help="another command line to measure; {out} is a fresh folder")
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp())
    if args.command is not None:
        argv = [word.replace("{out}", str(folder / "out")) for word in args.command.split()]
        argv += [] if "--force" in argv else ["--force"]
        report([measure(argv, args.limit_gb * 2**30) for _ in range(args.repeats)],
               args.command.split()[0])
        return
    shapes = {"polygons": lambda: polygon_toml(obstacles=1, vertices=270, iterations=30),
              "moving": lambda: moving_toml(sensors=64, duration=590.0)}
    if args.scenario in shapes:
        scenario = folder / f"{args.scenario}.toml"
        scenario.write_text(shapes[args.scenario]())
    elif args.scenario in ("stress", "largest"):
        # largest: 3 plans x iterations x (rollouts + 1) x 1000 x (64 + 64 | 1 + 64) <= 1e10
        text = stress_toml() if args.scenario == "stress" else stress_toml(
            vertices=1000, waypoints=1000, rollouts=37, iterations=1000)
        scenario = folder / f"{args.scenario}.toml"
        scenario.write_text(text)
    else:
        scenario = Path(args.scenario)
    argv = ["run", str(scenario), "--out", str(folder / "out"), "--force", "--quiet"]
    report([measure(argv, args.limit_gb * 2**30) for _ in range(args.repeats)], scenario.name)


def report(runs: list[tuple[int, float, float, str]], name: str) -> None:
    """The median and range of the repeats' times and peaks, and each failure's last line."""
    walls = [wall for _, wall, _, _ in runs]
    peaks = [peak / 2**20 for _, _, peak, _ in runs]
    print(f"{name}: exit {sorted({status for status, *_ in runs})}, wall median "
          f"{statistics.median(walls):.1f} s (range {min(walls):.1f}-{max(walls):.1f}), peak RSS "
          f"of the process tree median {statistics.median(peaks):.0f} MB (range "
          f"{min(peaks):.0f}-{max(peaks):.0f}), {len(runs)} runs, load "
          f"{os.getloadavg()[0]:.1f}")
    for status, _, _, last in runs:
        if status != 0:
            print(f"  exit {status}: {last}")


if __name__ == "__main__":
    main()
