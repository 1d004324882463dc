"""The command line's argument parser: the subcommands, their options and the value checks."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from dubious_sim import __version__
from dubious_sim.errors import InputError

DEFAULT_SCENARIO = "decoy-fork"
# The choices and caps of `generate`, `sweep` and `bench`, as experiments/generate.py,
# experiments/sweep.py and experiments/benchmark.py define them (the tests hold the copies
# together): importing those modules here would load numba and slow `--help` down.
BACKENDS = ("serial", "process", "ray")
BENCH_METHODS = ("dubious", "direct")
MAX_COUNT, MAX_GOALS, MAX_OBSERVERS, MAX_OBSTACLES = 10_000, 12, 16, 12
MAX_REPEATS = 20
"""Hard cap on `bench --repeats` (docs/formats.md section 6): the defaults are 1 to 7, a median
over 20 is steady, and each repeat of a stage takes up to tens of seconds."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2 (docs/formats.md section 5), no usage
    dump."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise InputError(f"{self.prog}: {message} (see {self.prog} --help)")

    def _print_message(self, message: str, file: IO[str] | None = None) -> None:
        # argparse ignores a failed write of --help or --version: a closed stdout must show.
        if message:
            (file or sys.stderr).write(message)


def _count(low: int, high: int, what: str):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: expected an integer {what}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value}: expected an integer {what} in "
                                             f"[{low}, {high}]")
        return value
    return parse


def _seconds(text: str) -> float:
    """A duration on the command line: a finite number of seconds > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number of seconds") from None
    if not (value > 0 and value != float("inf")):
        raise argparse.ArgumentTypeError(f"{text}: expected a finite number of seconds > 0")
    return value


def _fractions(text: str) -> tuple[float, ...]:
    """--cut: comma-separated fractions in (0, 1]."""
    try:
        values = tuple(float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected fractions of the run's duration "
                                         "in (0, 1], e.g. 0.25,0.5,0.75") from None
    for value in values:
        if not 0.0 < value <= 1.0:
            raise argparse.ArgumentTypeError(f"{text}: {value:g} is not in (0, 1]; expected "
                                             "fractions of the run's duration, e.g. "
                                             "0.25,0.5,0.75")
    return values


def _choice(names: tuple[str, ...] | Callable[[], tuple[str, ...]]):
    """An argument type that takes one of `names` (or of what `names()` gives, asked only
    when the option is given: the plug-ins' planners are found then)."""
    def parse(text: str) -> str:
        valid = names() if callable(names) else names
        if text not in valid:
            raise argparse.ArgumentTypeError(f"{text!r}: expected one of {', '.join(valid)}")
        return text
    return parse


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every command."""
    # Imported here, not at the top: a Ctrl-C while this module loads would escape `main`.
    from dubious_sim.review.palette import FIGURE_FORMATS
    from dubious_sim.world.scenario import MAX_ITERATIONS, METHODS, STRATEGIES, method_names

    parser = _Parser(prog="dubious-sim", description="DUBIOUS (il)legible motion planning for "
                     "mixed-motive, limited-observability observers.")
    parser.add_argument("--version", action="version", version=f"dubious-sim {version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser,
                                metavar="COMMAND")
    scenario_help = "a scenario TOML file or a shipped scenario id (see `dubious-sim scenarios`)"
    figure_format: dict[str, Any] = {
        "type": _choice(FIGURE_FORMATS), "default": "png",
        "metavar": "{" + ",".join(FIGURE_FORMATS) + "}",
        "help": "file format of the figures (default png; docs/formats.md section 7)"}

    p = sub.add_parser("scenarios", help="list the shipped scenarios")
    p.add_argument("--show", metavar="ID", default=None,
                   help="print the TOML of the shipped scenario ID, to use as a template")

    p = sub.add_parser("validate", help="check a scenario file (exit 0 or 2)")
    p.add_argument("scenario", help=scenario_help)

    p = sub.add_parser("evaluate", help="score a given path; print the metrics JSON")
    p.add_argument("scenario", help=scenario_help)
    p.add_argument("--waypoints", required=True, type=Path,
                   help="a JSON list of [x, y] or a plan.json")
    p.add_argument("--observer-model", default=None, metavar="NAME[:k=v,...]",
                   help="score with every observer under this model, e.g. "
                   "cost_difference:beta=2 (dragan, cost_difference, heading, last_k; "
                   "docs/method.md section 15); default each observer's own")

    seed = _count(0, 2**63 - 1, "seed")
    iterations = _count(1, MAX_ITERATIONS, "number of iterations")
    for name, text in (("plan", "plan a path; write DIR/plan.json"),
                       ("run", "plan, time, simulate and record")):
        p = sub.add_parser(name, help=text)
        if name == "run":
            p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO,
                           help=f"{scenario_help}; default {DEFAULT_SCENARIO}")
        else:
            p.add_argument("scenario", help=scenario_help)
        default = "runs/<scenario>" + ("-plan" if name == "plan" else "")
        p.add_argument("--out", type=Path, default=None,
                       help=f"output folder (default {default}); refused if it exists")
        p.add_argument("--seed", type=seed, default=None, help="override planner.seed")
        p.add_argument("--iterations", type=iterations, default=None,
                       help="override planner.iterations")
        p.add_argument("--strategy", type=_choice(STRATEGIES), default=None,
                       metavar="{" + ",".join(STRATEGIES) + "}", help="override task.strategy")
        p.add_argument("--method", type=_choice(method_names), default=None,
                       metavar="METHOD", help="override planner.method: "
                       f"{', '.join(METHODS)} or an installed plug-in's")
        if name == "run":
            p.add_argument("--figure-format", **figure_format)
        p.add_argument("--force", action="store_true", help="replace an existing --out folder")
        p.add_argument("--quiet", action="store_true", help="no progress on stderr")
        if name == "run":
            p.add_argument("--replan", type=_seconds, default=None, metavar="SECONDS",
                           help="replan the rest of the path every SECONDS in a closed loop, "
                           "as moving observers move (overrides task.replan_period; "
                           "docs/method.md section 10)")
            p.add_argument("--live", nargs="?", const="spawn", default=None, metavar="URL",
                           help="also stream the run to a Rerun viewer while writing "
                           "recording.rrd: one Rerun spawns, or the viewer at URL "
                           "(rerun+http://HOST:PORT/proxy)")

    p = sub.add_parser("reproduce", help="the paper's experiments (docs/method.md section 13): "
                       "table.md, table.json and figures")
    p.add_argument("--out", type=Path, default=Path("runs/reproduce"),
                   help="output folder (default runs/reproduce)")
    p.add_argument("--figure-format", **figure_format)
    p.add_argument("--force", action="store_true", help="replace an existing --out folder")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    p = sub.add_parser("generate", help="write a suite of random, valid scenario files "
                       "(docs/method.md section 14)")
    p.add_argument("out", type=Path, metavar="DIR",
                   help="folder to create, one <name>.toml per scenario; refused if it exists")
    p.add_argument("--count", type=_count(1, MAX_COUNT, "number of scenarios"), required=True,
                   help="number of scenarios")
    p.add_argument("--seed", type=seed, default=0,
                   help="seed of the suite (default 0): the same seed gives the same files")
    p.add_argument("--goals", type=_count(2, MAX_GOALS, "number of goals"), default=3,
                   help=f"goals per scenario (default 3, at most {MAX_GOALS})")
    p.add_argument("--observers", type=_count(1, MAX_OBSERVERS, "number of observers"),
                   default=2, help=f"observers per scenario (default 2, at most "
                   f"{MAX_OBSERVERS}); with two or more, of both signs")
    p.add_argument("--obstacles", type=_count(0, MAX_OBSTACLES, "number of obstacles"),
                   default=0, help=f"box obstacles per scenario (default 0, at most "
                   f"{MAX_OBSTACLES})")
    p.add_argument("--sensors", action="store_true",
                   help="field-of-view sensors (occluded by obstacles) instead of box regions")
    p.add_argument("--force", action="store_true", help="replace an existing DIR folder")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    p = sub.add_parser("sweep", help="run a grid of jobs over scenarios: results.csv, "
                       "summary.md, summary.png (docs/formats.md section 8)")
    p.add_argument("sweep", type=Path, metavar="SWEEP.toml", help="the sweep file")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="the sweep folder; refused if it exists, unless --resume")
    p.add_argument("--backend", type=_choice(BACKENDS), default="serial",
                   metavar="{" + ",".join(BACKENDS) + "}",
                   help="where jobs run: here one by one (default), in local processes, or "
                   "on Ray (pip install 'dubious-sim[ray]')")
    p.add_argument("--workers", type=_count(1, 100_000, "number of workers"), default=None,
                   help="at most this many jobs at once (process, ray; default and maximum: "
                   "one per CPU, as memory allows at 512 MB each)")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="the Ray cluster to join, e.g. auto or HOST:6379 (default: start a "
                   "local Ray instance)")
    p.add_argument("--resume", action="store_true",
                   help="continue the sweep in DIR: jobs already finished there are not run "
                   "again")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    p = sub.add_parser("video", help="render a run folder's motion to OUT/run.mp4 and, with "
                       "--cut, the clips and clips.csv of a legibility study (docs/formats.md "
                       "section 9)")
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a folder of dubious-sim run")
    p.add_argument("--out", type=Path, required=True, metavar="OUT",
                   help="the video folder; refused if it exists")
    p.add_argument("--cut", type=_fractions, default=(), metavar="F[,F...]",
                   help="also a clip of the motion up to each fraction F of its duration, in "
                   "(0, 1], e.g. 0.25,0.5,0.75")
    p.add_argument("--fps", type=_count(1, 120, "number of frames per second"), default=30,
                   help="frames per second (default 30, at most 120)")
    p.add_argument("--scenario", default=None,
                   help=f"{scenario_help}: the run's (default: the shipped one its plan.json "
                   "names)")
    p.add_argument("--force", action="store_true", help="replace an existing --out folder")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    p = sub.add_parser("convert", help="write another format's scenario as a scenario TOML "
                       "file: the DUBIOUS authors' exp_*.json, or a Moving AI .map with a "
                       "problem of a .GR file (docs/formats.md sections 10, 11)")
    p.add_argument("source", type=Path, metavar="FILE", help="an exp_*.json or a .map file")
    p.add_argument("--problem", default=None, metavar="FILE.GR:K",
                   help="for a .map: problem K (1-based, after the header) of FILE.GR")
    p.add_argument("--out", type=Path, required=True, metavar="X.toml",
                   help="the scenario file to write; refused if it exists")
    p.add_argument("--force", action="store_true", help="replace an existing --out file")

    p = sub.add_parser("dpp", help="the deceptive path-planning benchmark on a .GR problem "
                       "file: results.csv, paths/, summary.md (docs/method.md section 17)")
    p.add_argument("problems", type=Path, metavar="PROBLEMS.GR", help="the problem file")
    p.add_argument("--maps", type=Path, required=True, metavar="DIR",
                   help="the folder of the .map files the problems name")
    p.add_argument("--methods", default=None, metavar="M,M,...",
                   help="any of pi_d1,pi_d2,pi_d3,pi_d4,direct,dubious (default all)")
    p.add_argument("--problems", dest="chosen", default=None, metavar="K,K-K",
                   help="only these problems, e.g. 1-24,33-40 (default every one)")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="output folder; refused if it exists")
    p.add_argument("--force", action="store_true", help="replace an existing --out folder")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    p = sub.add_parser("episodes", help="repeated episodes against an observer that learns: "
                       "episodes.csv, accuracy.png, summary.md (docs/method.md section 19)")
    p.add_argument("scenario", help=scenario_help)
    p.add_argument("--episodes", type=_count(1, 10_000, "number of episodes"), required=True,
                   help="episodes per policy (1 to 10000)")
    p.add_argument("--observer", default="learning", help="the observer kind: learning")
    p.add_argument("--policy", default="fixed", metavar="fixed|mixed|fixed,mixed",
                   help="the robot's policy, or both into one folder")
    p.add_argument("--seed", type=seed, default=0, help="seed of the episodes' draws")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="output folder; refused if it exists")
    p.add_argument("--force", action="store_true", help="replace an existing --out folder")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    p = sub.add_parser("bench", help="time the planner on the paper's settings")
    p.add_argument("--repeats", type=_count(1, MAX_REPEATS, "number of repeats"),
                   default=None, help=f"timed repeats (default 7, at most {MAX_REPEATS}; not "
                   "with --scale)")
    p.add_argument("--scenario", default=None,
                   help=f"{scenario_help}; default fig4-decoy (not with --scale)")
    p.add_argument("--scale", action="store_true", help="instead, one plan at the limits of "
                   "scale: 20 observers, 8 goals, 200 waypoints, 500 rollouts")
    p.add_argument("--iterations", type=iterations, default=None,
                   help="STOMP iterations, only with --scale (default 1000)")
    p.add_argument("--method", type=_choice(BENCH_METHODS), default=None,
                   metavar="{" + ",".join(BENCH_METHODS) + "}",
                   help="the planner to time (default: the scenario's planner.method, and "
                   "the direct planner beside it; not with --scale)")
    stage = p.add_mutually_exclusive_group()
    stage.add_argument("--world", action="store_true", help="instead, planning around "
                       "obstacles: fig4 with 4 boxes, with regions and with 2 sensors")
    stage.add_argument("--visibility", action="store_true", help="instead, the visibility "
                       "masks of 101 x 40 points for 4 sensors among 8 obstacles")
    stage.add_argument("--stomp", action="store_true", help="instead, STOMP's own overhead "
                       "per iteration and its warm replans")
    stage.add_argument("--sweep", action="store_true", help="instead, the sweep backends' "
                       "overhead per job on 100 short jobs (serial, process, Ray)")
    stage.add_argument("--loop", action="store_true", help="instead, the closed loops' own "
                       "replans on the shipped moving scenarios (run --replan 1), after one "
                       "warm-up loop (--repeats: timed loops, default 1)")
    return parser


def version() -> str:
    """The installed distribution's version (the package's own when not installed)."""
    import importlib.metadata  # not at the top: it takes a while to import

    try:
        return importlib.metadata.version("dubious-sim")
    except importlib.metadata.PackageNotFoundError:
        return __version__
