"""The `dubious-sim` command line: messages, progress and exit codes; calls `pipeline`
(the parser is `cli_parser`, re-exported here)."""

from __future__ import annotations

import argparse
import contextlib
import os
import select
import signal
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dubious_sim.background import interrupts_deferred
from dubious_sim.cli_parser import BACKENDS as BACKENDS
from dubious_sim.cli_parser import BENCH_METHODS as BENCH_METHODS
from dubious_sim.cli_parser import DEFAULT_SCENARIO as DEFAULT_SCENARIO
from dubious_sim.cli_parser import MAX_COUNT as MAX_COUNT
from dubious_sim.cli_parser import MAX_GOALS as MAX_GOALS
from dubious_sim.cli_parser import MAX_OBSERVERS as MAX_OBSERVERS
from dubious_sim.cli_parser import MAX_OBSTACLES as MAX_OBSTACLES
from dubious_sim.cli_parser import build_parser
from dubious_sim.cli_parser import version as version
from dubious_sim.errors import DubiousError, InputError

if TYPE_CHECKING:
    from dubious_sim import pipeline
    from dubious_sim.world.scenario import Scenario

MAX_MESSAGE_CHARS = 1000
"""An error line longer than this is cut short (an engine's text may be megabytes long)."""


def one_line(message: str) -> str:
    """The one error line (docs/formats.md section 5): an engine's multi-line text (e.g.
    ruckig's input dump) joined up, and cut short past `MAX_MESSAGE_CHARS`."""
    line = "; ".join(part.strip() for part in message.splitlines() if part.strip())
    return line if len(line) <= MAX_MESSAGE_CHARS else line[:MAX_MESSAGE_CHARS - 3] + "..."


class ProgressBar:
    """A progress bar and stage line on stderr, drawn only when stderr is a terminal and the
    command was not given --quiet; otherwise every call does nothing."""

    WIDTH = 30

    def __init__(self, enabled: bool, interrupts: _Interrupts | None = None) -> None:
        self.enabled = enabled
        self.drawn = False
        self.interrupts = interrupts

    def __call__(self, event: pipeline.Progress) -> None:
        """Draw the event's stage, with a bar when it counts its steps.

        Also a checkpoint: a Ctrl-C that some library swallowed stops the command here.
        """
        if self.interrupts is not None and self.interrupts.seen:
            raise KeyboardInterrupt
        if not self.enabled:
            return
        line = event.stage
        if event.total > 0:
            filled = self.WIDTH * event.done // event.total
            line = (f"[{'#' * filled}{'.' * (self.WIDTH - filled)}] {event.done}/{event.total} "
                    f"{event.stage}")
        if event.eta_s is not None:
            line += f", ETA {_duration(event.eta_s)}"
        print(f"\r\033[K{line}", end="", file=sys.stderr, flush=True)
        self.drawn = True

    def close(self) -> None:
        """Wipe the line, so that what is printed next starts at its beginning."""
        if self.enabled and self.drawn:
            print("\r\033[K", end="", file=sys.stderr, flush=True)
            self.drawn = False


def _duration(seconds: float) -> str:
    """A duration for the progress line: 42 s, 3 min 05 s, 2 h 07 min."""
    seconds = max(0, round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    return f"{seconds // 3600} h {seconds // 60 % 60:02d} min"


def _printable(text: str) -> str:
    """`text` for the standard output: each control or other unprintable character (from a
    file name, a name or a description) escaped as Python writes it, e.g. "\\x1b"."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _count_of(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _strategy_text(scenario: Scenario, found: pipeline.planner.Plan) -> str:
    """The strategy a plan used, its decoy only where the strategy uses one."""
    from dubious_sim.world.scenario import PlannerSettings  # loaded with the pipeline already

    requested = scenario.strategy
    if found.label != PlannerSettings.method:  # a planner other than the paper's names itself
        return f"{found.strategy}, {found.label} planner"
    if requested != "auto":
        return found.strategy
    negative = not all(o.positive for o in scenario.observers)
    decoy = (f", decoy {found.decoy_goal}" if found.decoy_goal is not None
             and found.strategy == "decoy" and negative else "")
    return (f"{found.strategy}{decoy}: auto's best of "
            f"{_count_of(len(found.candidates), 'candidate')}")


def _objective_text(record: pipeline.outputs.PlanRecord) -> str:
    """The objective the strategy asks for and whether the outcomes hold (docs/method.md
    section 16), e.g. "J_decoy = 0.628, outcomes NOT met: red"."""
    from dubious_sim.observers.objectives import OBJECTIVE_OF_STRATEGY

    name = OBJECTIVE_OF_STRATEGY[record.requested_strategy]
    value = record.metrics["objectives"][name]
    shown = f"{name} = {value:.3f}" if value is not None else f"{name} undefined"
    missed = [o.name for o in record.outcomes if not o.met]
    return shown + (", outcomes met" if not missed else
                    ", outcomes NOT met: " + ", ".join(missed))


def _outcome_note(name: str, record: pipeline.outputs.PlanRecord) -> str | None:
    """A direct plan whose outcomes could not be met: which observer and why."""
    d = record.direct
    if d is None or not d.require_outcomes or d.outcomes_met:
        return None
    why = []
    for o in record.outcomes:
        if o.met or o.final_belief is None:
            continue
        belief = ", ".join(f"{g} {p:.2f}" for g, p in o.final_belief.items())
        why.append(f"{o.name} ends believing {belief} (needs {o.required})")
    return (f"{name}: note: the direct planner found no path within planner.max_length_ratio "
            f"= {record.settings.max_length_ratio:g} whose outcomes hold: " + "; ".join(why)
            + "; it maximised the outcomes' margin first (plan.json: outcomes)")


def _distinct_digits(value: float, others: list[float], least: int = 3, most: int = 17) -> int:
    """Decimals enough (at least `least`) that `value` prints unlike each of `others`: "J_decoy
    1.194 is below ... 1.194" said nothing."""
    for digits in range(least, most + 1):
        if all(f"{value:.{digits}f}" != f"{other:.{digits}f}" for other in others):
            return digits
    return most


def notes(name: str, record: pipeline.outputs.PlanRecord) -> list[str]:
    """The one-line notes `plan` and `run` print on stderr about a plan (docs/method.md
    section 8): its objective is below the straight (shortest) path's or a baseline's; a
    direct plan kept an existing path whose objective does not survive execution."""
    out = []
    c = record.comparison
    if c is not None and c.below:
        digits = _distinct_digits(c.objective, [c.others[label] for label in c.below])
        others = ", ".join(f"{label} {c.others[label]:.{digits}f}" for label in c.below)
        why = ""
        d = record.direct
        if d is not None and d.require_outcomes and d.outcomes_met:
            why = ", paths whose outcomes do not all hold or that exceed the budget"
        out.append(f"{name}: note: the {record.method} plan's {c.objective_name} "
                   f"{c.objective:.{digits}f} is below that of {others}{why} "
                   "(plan.json: comparison)")
    d = record.direct
    if d is not None and d.status == "kept_existing" and d.robustness > 0.05:
        out.append(f"{name}: note: the direct planner found nothing above {d.source}'s "
                   f"{d.objective_name} {d.objective:.3f} within the length budget and kept "
                   f"it, but that objective moves by up to {d.robustness:.3f} when executed "
                   "(plan.json: direct)")
    outcome = _outcome_note(name, record)
    if outcome is not None:
        out.append(outcome)
    return out


def _options(cls: type, args: argparse.Namespace, **more: Any) -> Any:
    """PlanOptions or RunOptions from the parsed arguments, and `more` of them."""
    extra = {} if args.command != "run" else {"replan": args.replan, "live": args.live}
    return cls(out=args.out, force=args.force, seed=args.seed, iterations=args.iterations,
               strategy=args.strategy, method=args.method, **extra, **more)


def _scenarios(args: argparse.Namespace, bar: ProgressBar) -> int:
    with interrupts_deferred():  # late, so that `--help` stays instant
        from dubious_sim import pipeline

    if args.show is not None:
        sys.stdout.write(pipeline.shipped_text(args.show))
        return 0
    for scenario_id, description in pipeline.shipped():
        print(f"{scenario_id:18s} {_printable(description)}")
    return 0


def _validate(args: argparse.Namespace, bar: ProgressBar) -> int:
    with interrupts_deferred():  # late, so that `--help` stays instant
        from dubious_sim import pipeline

    s = pipeline.load(args.scenario)
    print(f"{_printable(args.scenario)}: ok ({_count_of(len(s.goals), 'goal')}, "
          f"{_count_of(len(s.observers), 'observer')}, strategy {s.strategy})")
    return 0


def _evaluate(args: argparse.Namespace, bar: ProgressBar) -> int:
    with interrupts_deferred():  # late, so that `--help` stays instant
        from dubious_sim import pipeline

    result = pipeline.evaluate(args.scenario, args.waypoints,
                               observer_model=args.observer_model)
    for warning in result.warnings:
        print(one_line(warning), file=sys.stderr)
    sys.stdout.write(pipeline.outputs.dumps(result.report))
    return 0


def _plan(args: argparse.Namespace, bar: ProgressBar) -> int:
    with interrupts_deferred():  # late, so that `--help` stays instant
        from dubious_sim import pipeline

    result = pipeline.plan(args.scenario, _options(pipeline.PlanOptions, args), progress=bar)
    bar.close()
    print(f"{_printable(str(result.out / 'plan.json'))}: J = {result.record.objective:.3f} "
          f"({_objective_text(result.record)}) with strategy "
          f"{_strategy_text(result.scenario, result.plan)} "
          f"in {result.plan.elapsed_s:.2f} s")
    for line in notes(result.scenario.name, result.record):
        print(one_line(line), file=sys.stderr)
    from dubious_sim.observers.reaction import plan_assumes_path  # loaded by the plan

    reacting = plan_assumes_path(result.scenario)
    if reacting is not None:
        print(one_line(f"{result.scenario.name}: {reacting}"), file=sys.stderr)
    return 0


def _run(args: argparse.Namespace, bar: ProgressBar) -> int:
    with interrupts_deferred():  # late, so that `--help` stays instant
        from dubious_sim import pipeline

    result = pipeline.run(args.scenario, _options(pipeline.RunOptions, args,
                                                  figure_format=args.figure_format),
                          progress=bar)
    bar.close()
    for warning in result.warnings:
        print(one_line(warning), file=sys.stderr)
    out, summary = result.out, result.tracking
    print(f"{_printable(result.scenario.name)}: J = {result.record.objective:.3f} "
          f"({_objective_text(result.record)}; strategy "
          f"{_strategy_text(result.scenario, result.plan)}), "
          f"{summary.duration_s:.2f} s trajectory, max tracking error "
          f"{summary.max_error_m * 1e3:.3f} mm")
    if summary.replans:
        assert summary.replan_ms is not None
        print(f"closed loop: {_count_of(summary.replans, 'replan')} (median "
              f"{summary.replan_ms['median']:.0f} ms, max {summary.replan_ms['max']:.0f} ms); "
              f"executed J = {summary.executed_objective:.3f}")
    print(f"results in {_printable(str(out))}/: {' '.join(p.name for p in result.files)}")
    print(f"open the recording with: rerun {_printable(str(out / 'recording.rrd'))}")
    for line in notes(result.scenario.name, result.record):
        print(one_line(line), file=sys.stderr)
    return 0


def _video(args: argparse.Namespace, bar: ProgressBar) -> int:
    with interrupts_deferred():  # late, so that `--help` stays instant
        from dubious_sim import pipeline

    result = pipeline.video(args.run_dir, out=args.out, cuts=args.cut, fps=args.fps,
                            scenario=args.scenario, force=args.force, progress=bar)
    bar.close()
    print(f"{result.out}/run.mp4: {result.frames} frames at {args.fps} per second "
          f"({result.duration_s:.2f} s)")
    print(f"results in {result.out}/: {' '.join(p.name for p in result.files)}")
    return 0


def _reproduce(args: argparse.Namespace, bar: ProgressBar) -> int:
    with interrupts_deferred():  # late, so that `--help` stays instant
        from dubious_sim import pipeline

    result = pipeline.reproduce(pipeline.ReproduceOptions(
        out=args.out, force=args.force, figure_format=args.figure_format), progress=bar)
    bar.close()
    table = result.out / "table.md"
    _print_claims(table, "the paper's", result.claims, where="fig. ")
    _print_claims(table, "the world scenarios'", result.world_claims)
    _print_claims(table, "the closed loop's", result.moving_claims)
    _print_claims(table, "the direct planner's",
                  [*result.method_claims, *result.world_method_claims], where=None)
    _print_claims(table, "robust planning's", result.robust_claims, where=None)
    _print_claims(table, "the teams'", result.team_claims)
    return 0


def _print_claims(table: Path, whose: str, claims: Sequence[Any], *,
                  where: str | None = "") -> None:
    """How many of a group of claims hold, then one line per claim that does not; `where`
    prefixes each such line's `figure` (None: no figure)."""
    held = sum(c.holds for c in claims)
    print(f"{table}: {held} of {len(claims)} of {whose} claims hold")
    for c in claims:
        if not c.holds:
            place = "" if where is None else f"{where}{c.figure}: "
            print(f"  does not hold: {place}{c.text} ({c.detail})")


def _generate(args: argparse.Namespace, bar: ProgressBar) -> int:
    with interrupts_deferred():  # late, so that `--help` stays instant
        from dubious_sim import pipeline

    options = pipeline.GenerateOptions(
        count=args.count, seed=args.seed, goals=args.goals, observers=args.observers,
        obstacles=args.obstacles, sensors=args.sensors, force=args.force)
    result = pipeline.generate(args.out, options, progress=bar)
    bar.close()
    print(f"{result.out}/: {_count_of(len(result.files), 'scenario')} "
          f"({result.files[0].name} ... {result.files[-1].name}), seed {args.seed}")
    return 0


def _sweep(args: argparse.Namespace, bar: ProgressBar) -> int:
    with interrupts_deferred():  # late, so that `--help` stays instant
        from dubious_sim import pipeline

    options = pipeline.SweepOptions(out=args.out, backend=args.backend, workers=args.workers,
                                    address=args.address, resume=args.resume)
    result = pipeline.sweep(args.sweep, options, progress=bar)
    bar.close()
    jobs = result.jobs
    reused = f", {jobs - result.ran} already done" if jobs != result.ran else ""
    print(f"{result.out}/: {_count_of(jobs, 'job')} ({result.ran} run{reused}), "
          f"{result.failed} failed; {' '.join(p.name for p in result.files)}")
    first = result.first_failure
    if first is not None:
        source = first["source"] if first["source"].isprintable() else repr(first["source"])
        print(one_line(f"  first failure: {source} {first['overrides']}: {first['error']}"))
    return 0


def _bench(args: argparse.Namespace, bar: ProgressBar) -> int:
    with interrupts_deferred():  # late, so that `--help` stays instant
        from dubious_sim import pipeline

    stage = next((name for name in pipeline.BENCH_STAGES if getattr(args, name)), None)
    if stage is not None:
        if args.scale or args.scenario is not None or args.method is not None \
                or args.iterations is not None:
            raise InputError(f"dubious-sim bench: --{stage} takes only --repeats (see "
                                      "dubious-sim bench --help)")
        print(pipeline.bench_stage(stage, repeats=args.repeats))
        return 0
    print(pipeline.bench(args.scenario, repeats=args.repeats, scale=args.scale,
                         iterations=args.iterations, method=args.method))
    return 0


def _convert(args: argparse.Namespace, bar: ProgressBar) -> int:
    with interrupts_deferred():  # late, so that `--help` stays instant
        from dubious_sim import pipeline

    result = pipeline.convert(args.source, args.out, problem=args.problem, force=args.force)
    s = result.scenario
    print(f"{result.out}: scenario {s.name} ({_count_of(len(s.goals), 'goal')}, "
          f"{_count_of(len(s.observers), 'observer')}, "
          f"{_count_of(len(s.obstacles), 'obstacle')})")
    return 0


def _dpp(args: argparse.Namespace, bar: ProgressBar) -> int:
    with interrupts_deferred():  # late, so that `--help` stays instant
        from dubious_sim import pipeline

    options = pipeline.DppOptions(methods=args.methods, problems=args.chosen, force=args.force)
    result = pipeline.dpp(args.problems, args.maps, args.out, options, progress=bar)
    bar.close()
    t = result.tally
    reached = (f"; direct reached the best pi_d's LDP and density on {t.reached} of "
               f"{t.problems}") if t.problems else ""
    problems = len({row.problem for row in result.bench.rows})
    print(f"{result.out}/: {_count_of(problems, 'problem')} x "
          f"{_count_of(len(result.methods), 'method')} in {result.bench.elapsed_s:.1f} s"
          f"{reached}; {', '.join(pipeline.DPP_FILES)}")
    return 0


def _episodes(args: argparse.Namespace, bar: ProgressBar) -> int:
    with interrupts_deferred():  # late, so that `--help` stays instant
        from dubious_sim import pipeline

    result = pipeline.episodes(args.scenario, args.out, episodes=args.episodes,
                               observer=args.observer, policy=args.policy, seed=args.seed,
                               force=args.force, progress=bar)
    bar.close()
    parts = []
    for o in result.outcomes:
        value = "" if o.value is None else f", game value {o.value:.3f}"
        parts.append(f"{o.policy}: accuracy {o.correct.mean():.2f}, last 10 "
                     f"{o.correct[-10:].mean():.2f}{value}")
    print(f"{result.out}/: {'; '.join(parts)} ({result.plans} plans); "
          f"{', '.join(pipeline.EPISODES_FILES)}")
    return 0


COMMANDS = {"scenarios": _scenarios, "validate": _validate, "evaluate": _evaluate,
            "plan": _plan, "run": _run, "reproduce": _reproduce, "generate": _generate,
            "sweep": _sweep, "bench": _bench, "video": _video, "convert": _convert,
            "dpp": _dpp, "episodes": _episodes}
"""What each command does: parse, call `pipeline`, print."""


class _Interrupts:
    """A SIGINT handler that raises KeyboardInterrupt, as Python's own, and remembers it: an
    engine's C code may print the KeyboardInterrupt and raise an unrelated ImportError, and a
    callback may swallow it ("Exception ignored in ..."), so the chain alone cannot tell."""

    def __init__(self) -> None:
        self.seen = False

    def __call__(self, signum: int, frame: object) -> None:
        self.seen = True
        raise KeyboardInterrupt

    @contextlib.contextmanager
    def watching(self) -> Iterator[None]:
        """Install the handler for the block (main thread, Python's default handler only)."""
        self.seen = False
        try:
            installed = signal.getsignal(signal.SIGINT) is signal.default_int_handler
            if installed:
                signal.signal(signal.SIGINT, self)
        except ValueError:  # not the main thread: signals are not ours to handle
            installed = False
        try:
            yield
        finally:
            if installed:
                signal.signal(signal.SIGINT, signal.default_int_handler)


def interrupted(exc: BaseException) -> bool:
    """True if Ctrl-C is anywhere in the exception's chain: an engine being imported may turn
    a KeyboardInterrupt into an error of its own (an ImportError, say)."""
    seen: set[int] = set()
    link: BaseException | None = exc
    while link is not None and id(link) not in seen:
        if isinstance(link, KeyboardInterrupt):
            return True
        seen.add(id(link))
        link = link.__cause__ or link.__context__
    return False


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: returns the exit status (0 ok, 2 bad input, 1 internal failure, 130
    interrupted, 141 nobody reads the output any more)."""
    watch = _Interrupts()
    bar = ProgressBar(False, watch)
    try:
        with watch.watching():
            try:
                args = build_parser().parse_args(argv)
            except SystemExit:  # --help, --version: printed, and a closed pipe shows here
                sys.stdout.flush()
                raise
            bar.enabled = not getattr(args, "quiet", False) and sys.stderr.isatty()
            status = COMMANDS[args.command](args, bar)
            sys.stdout.flush()  # a closed pipe shows here, not in Python's flush at exit
            if watch.seen:  # swallowed by a library after the last checkpoint
                raise KeyboardInterrupt
            return status
    except KeyboardInterrupt:
        return _fail(bar, INTERRUPTED, 130)
    except BrokenPipeError as exc:
        if not _stdout_closed():  # some other pipe: a failure like any other
            return _fail(bar, one_line(f"dubious-sim: internal error: {type(exc).__name__}: "
                                       f"{exc}"), 1)
        # The reader went away (`dubious-sim scenarios | head -1`): not our failure, nothing
        # to say. What is still buffered goes nowhere, so Python's flush at exit cannot fail.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        bar.close()
        return CLOSED_STDOUT
    except DubiousError as exc:
        if watch.seen or interrupted(exc):
            return _fail(bar, INTERRUPTED, 130)
        return _fail(bar, one_line(str(exc)), exc.exit_status)  # names the file or field
    except Exception as exc:
        if watch.seen or interrupted(exc):
            return _fail(bar, INTERRUPTED, 130)
        return _fail(bar, one_line(f"dubious-sim: internal error: {type(exc).__name__}: {exc}"),
                     1)


INTERRUPTED = "dubious-sim: interrupted"
"""The one line of a command stopped by Ctrl-C (exit status 130)."""
CLOSED_STDOUT = 141
"""The exit status when nobody reads the standard output any more: 128 + SIGPIPE, what a shell
reports for any tool stopped by a closed pipe (`set -o pipefail` scripts see the same)."""


def _stdout_closed() -> bool:
    """True if the standard output is a pipe whose reader has gone (poll reports an error on
    its write end)."""
    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(events & select.POLLERR for _, events in poller.poll(0))
    except (OSError, ValueError, AttributeError):  # no real file behind sys.stdout
        return False


def _fail(bar: ProgressBar, message: str, status: int) -> int:
    bar.close()  # the message starts its own line, not after a half-drawn bar
    print(message, file=sys.stderr)
    return status


def entry() -> None:
    """The `dubious-sim` command: `main`'s status as the process's exit status.

    After a Ctrl-C the process ends at once, without Python's finalisation: an engine whose
    import the signal cut short (numba's compiler, MuJoCo, Rerun) can leave native state that
    crashes while the interpreter shuts down (seen: SIGSEGV after the "interrupted" line).
    Nothing is left to do by then: the output folder is cleaned up and the line printed.
    """
    status = main()
    if status == 130:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    sys.exit(status)


if __name__ == "__main__":
    entry()
