"""The `dubious-sim` command line: argument parsing, messages and exit codes; calls `pipeline`."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from dubious_sim.errors import DubiousError, InputError
from dubious_sim.world.scenario import MAX_ITERATIONS, STRATEGIES

DEFAULT_SCENARIO = "fig4-decoy"


class _Parser(argparse.ArgumentParser):
    """argparse with SPEC 11's one-line errors and exit status 2 (no usage dump)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise InputError(f"{self.prog}: {message} (see {self.prog} --help)")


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


def _choice(names: tuple[str, ...]):
    def parse(text: str) -> str:
        if text not in names:
            raise argparse.ArgumentTypeError(f"{text!r}: expected one of {', '.join(names)}")
        return text
    return parse


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="dubious-sim", description="DUBIOUS (il)legible motion planning for "
                     "mixed-motive, limited-observability observers.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser,
                                metavar="COMMAND")
    scenario_help = "a scenario TOML file or a shipped scenario id (see `dubious-sim scenarios`)"

    sub.add_parser("scenarios", help="list the shipped scenarios")

    p = sub.add_parser("validate", help="check a scenario file (exit 0 or 2)")
    p.add_argument("scenario", help=scenario_help)

    p = sub.add_parser("evaluate", help="score a given path; print the metrics JSON")
    p.add_argument("scenario", help=scenario_help)
    p.add_argument("--waypoints", required=True, type=Path,
                   help="a JSON list of [x, y] or a plan.json")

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
        p.add_argument("--force", action="store_true", help="replace an existing --out folder")
        p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    p = sub.add_parser("reproduce", help="the paper's experiments (SPEC 7): table.md, "
                       "table.json and figures")
    p.add_argument("--out", type=Path, default=Path("runs/reproduce"),
                   help="output folder (default runs/reproduce)")
    p.add_argument("--force", action="store_true", help="replace an existing --out folder")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    p = sub.add_parser("bench", help="time the planner on the paper's settings")
    p.add_argument("--repeats", type=_count(1, 1000, "number of repeats"), default=None,
                   help="timed repeats (default 7; not with --scale)")
    p.add_argument("--scenario", default=None,
                   help=f"{scenario_help}; default fig4-decoy (not with --scale)")
    p.add_argument("--scale", action="store_true", help="instead, one plan at the limits of "
                   "scale: 20 observers, 8 goals, 200 waypoints, 500 rollouts")
    p.add_argument("--iterations", type=iterations, default=None,
                   help="STOMP iterations, only with --scale (default 1000)")
    return parser


def one_line(message: str) -> str:
    """SPEC 11's one line: an engine's multi-line text (e.g. ruckig's input dump) joined up."""
    return "; ".join(line.strip() for line in message.splitlines() if line.strip())


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: returns the exit status (0 ok, 2 bad input, 1 internal failure)."""
    try:
        args = build_parser().parse_args(argv)
        from dubious_sim import pipeline  # imported late: `--help` stays instant

        return pipeline.dispatch(args)
    except DubiousError as exc:
        print(one_line(str(exc)), file=sys.stderr)  # the message names the file or field
        return exc.exit_status
    except KeyboardInterrupt:
        print("dubious-sim: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        print(one_line(f"dubious-sim: internal error: {type(exc).__name__}: {exc}"),
              file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
