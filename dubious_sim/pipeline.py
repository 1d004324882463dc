"""Wiring and seeding only: every job of the command line as one Python call.

Typed options in, typed results out, progress through a callback; nothing is printed here
(`cli` prints). For example, the main job on a shipped scenario:

    from dubious_sim import pipeline
    result = pipeline.run("fig4-decoy", pipeline.RunOptions(out="runs/mine", iterations=300))
    print(result.record.objective, result.tracking.max_error_m, result.files)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from dubious_sim import background, folders, outputs
from dubious_sim.errors import InputError
from dubious_sim.experiments import reproduction
from dubious_sim.observers import scores, visibility
from dubious_sim.planning import planner, stomp
from dubious_sim.review.palette import FIGURE_FORMATS
from dubious_sim.world import distances, scenario_file
from dubious_sim.world.scenario import STRATEGIES, Scenario, planner_problem

if TYPE_CHECKING:  # the records only: the engines are imported when a job needs them
    from dubious_sim.execution.timing import TimedTrajectory
    from dubious_sim.execution.tracking import TrackingLog, TrackingSummary


@dataclass(frozen=True)
class Progress:
    """What a job is doing, for a progress callback."""

    stage: str
    """What is being done, in words, e.g. "timing with ruckig"."""
    done: int = 0
    """Steps of this stage done so far (STOMP iterations, scenarios)."""
    total: int = 0
    """Steps in this stage; 0 when the stage is not counted."""


ProgressCallback = Callable[[Progress], None]
"""Called with each `Progress` event, in the calling process, in order."""

STOMP_EVENTS = 50
"""A plan reports its progress about this many times (every 2 % of its iterations)."""
MAX_PLAN_WORK = 1e10
"""Hard cap on the planning a command may do (docs/formats.md section 6): iterations x
(rollouts + 1) x waypoints x (observers + goals), summed over every plan it makes (each of
auto's candidates; `run` adds the baselines). STOMP costs 10-30 ns per unit on this 2-core
machine with today's cost kernel, so the cap is about 5 minutes; recalibrate it (with `bench
--scale`) when the kernel changes."""
MAX_REVIEW_VALUES = 4_000_000
"""Live beliefs a run records and draws: observers x goals x belief samples (docs/formats.md
section 6). At the simulation rate while that fits (every paper scenario, and most others),
at evenly thinned steps beyond (64 observers x 64 goals x 590 s: every 300th step, 1.7 Hz);
the recording then stays below about 100 MB, made in under 1 GB of memory."""
SNAPSHOT_COUNT = 50
"""STOMP snapshots kept for the recording's `stomp_iter` timeline (evenly spaced)."""


@dataclass(frozen=True)
class PlanOptions:
    """Options of `plan`; None keeps the scenario file's own value."""

    out: str | Path | None = None
    """Output folder; by default runs/<scenario>-plan. Refused if it exists, unless `force`."""
    force: bool = False
    """Replace `out` if it is a result folder this tool wrote and nobody has changed since."""
    seed: int | None = None
    """Overrides planner.seed."""
    iterations: int | None = None
    """Overrides planner.iterations."""
    strategy: str | None = None
    """Overrides task.strategy: "decoy", "ambiguous" or "auto"."""
    method: str | None = None
    """Overrides planner.method: "dubious" or "direct"."""

    def __post_init__(self) -> None:
        kind = type(self).__name__
        for name in ("seed", "iterations", "method"):
            value = getattr(self, name)
            problem = None if value is None else planner_problem(name, value)
            if problem is not None:
                raise InputError(f"{kind}.{name} = {value!r}: {problem}")
        if self.strategy is not None and self.strategy not in STRATEGIES:
            raise InputError(f"{kind}.strategy = {self.strategy!r}: expected one of "
                             f"{', '.join(STRATEGIES)}")


@dataclass(frozen=True)
class RunOptions(PlanOptions):
    """Options of `run`; as `PlanOptions`, but `out` is runs/<scenario> by default."""

    figure_format: str = "png"
    """The figure's file format, one of `FIGURE_FORMATS`: figure.png, figure.svg, figure.pdf."""

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_figure_format(type(self).__name__, self.figure_format)


@dataclass(frozen=True)
class ReproduceOptions:
    """Options of `reproduce`."""

    out: str | Path = Path("runs/reproduce")
    """Output folder, refused if it exists, unless `force`."""
    force: bool = False
    """Replace `out` if it is a result folder this tool wrote and nobody has changed since."""
    figure_format: str = "png"
    """The figures' file format, one of `FIGURE_FORMATS`: <id>.png, <id>.svg or <id>.pdf."""

    def __post_init__(self) -> None:
        _check_figure_format(type(self).__name__, self.figure_format)


def _check_figure_format(kind: str, value: object) -> None:
    if value not in FIGURE_FORMATS:
        raise InputError(f"{kind}.figure_format = {value!r}: expected one of "
                         f"{', '.join(FIGURE_FORMATS)}")


@dataclass(frozen=True)
class PlanResult:
    """What `plan` made."""

    scenario: Scenario
    """The scenario as planned: options applied, the decoy goal the plan used."""
    plan: planner.Plan
    """The DUBIOUS plan (for "auto", the best candidate)."""
    record: outputs.PlanRecord
    """What plan.json holds."""
    out: Path
    """The output folder, as given (or the default)."""
    files: tuple[Path, ...]
    """The files written, inside `out`."""


@dataclass(frozen=True)
class RunResult:
    """What `run` made: the plan, its execution and the files."""

    scenario: Scenario
    """The scenario as planned: options applied, the decoy goal the plan used."""
    plan: planner.Plan
    """The DUBIOUS plan."""
    baselines: dict[str, planner.Plan]
    """The baselines, by label ("straight", "max-legible", "max-decoy")."""
    record: outputs.PlanRecord
    """What plan.json holds."""
    trajectory: TimedTrajectory
    """The plan timed by ruckig."""
    log: TrackingLog
    """What the simulated robot did, at the simulation rate."""
    tracking: TrackingSummary
    """What tracking.json holds."""
    out: Path
    """The output folder, as given (or the default)."""
    files: tuple[Path, ...]
    """The files written, inside `out`."""


@dataclass(frozen=True)
class EvaluateResult:
    """What `evaluate` found for a given path."""

    scenario: Scenario
    """The scenario the path was scored in."""
    waypoints: np.ndarray
    """The path, shape (N, 2), [m]."""
    evaluation: scores.Evaluation
    """Beliefs, scores and J."""
    report: dict
    """The metrics JSON, with the scenario's name first (what `dubious-sim evaluate` prints)."""
    warnings: tuple[str, ...]
    """One line each, e.g. a plan.json made for another scenario."""


@dataclass(frozen=True)
class ReproduceResult:
    """What `reproduce` made."""

    experiments: list[reproduction.Experiment]
    """Every paper scenario with its plans and scores."""
    claims: list[reproduction.Claim]
    """The paper's claims and whether they hold here."""
    world: list[reproduction.Experiment]
    """Every world scenario (obstacles, sensors) with its plans and scores."""
    world_claims: list[reproduction.Claim]
    """The world scenarios' claims and whether they hold."""
    out: Path
    """The output folder, as given."""
    files: tuple[Path, ...]
    """The files written, inside `out`."""


def load(source: str | Path | Scenario, options: PlanOptions | None = None) -> Scenario:
    """A scenario (a TOML file, a shipped id, or a record) with the options' overrides."""
    s = source if isinstance(source, Scenario) else scenario_file.load(source)
    if options is None:
        return s
    settings = s.planner
    for name in ("seed", "iterations", "method"):
        value = getattr(options, name)
        if value is not None:
            settings = dataclasses.replace(settings, **{name: value})
    strategy = options.strategy if options.strategy is not None else s.strategy
    return dataclasses.replace(s, planner=settings, strategy=strategy)


def default_out(s: Scenario, out: str | Path | None, suffix: str = "") -> Path:
    """`out`, or runs/<scenario name><suffix>."""
    # Path(...).name keeps the default inside runs/ whatever the scenario's name holds.
    return Path(out) if out is not None else Path("runs") / Path(f"{s.name}{suffix}").name


def shipped() -> list[tuple[str, str]]:
    """(id, description) of every shipped scenario."""
    return [(i, scenario_file.load(i).description) for i in scenario_file.shipped_ids()]


def shipped_text(scenario_id: str) -> str:
    """The TOML text of a shipped scenario, to use as a template.

    Raises:
        InputError: no shipped scenario has that id (the message lists them).
    """
    ids = scenario_file.shipped_ids()
    if scenario_id not in ids:
        shown = scenario_file.printable_label(scenario_id)
        raise InputError(f"{shown}: no shipped scenario of that id (shipped: {', '.join(ids)})")
    return scenario_file.shipped_text(scenario_id)


def plan_work(s: Scenario, *, baselines: bool) -> tuple[float, int]:
    """The planning a command makes for `s` in `MAX_PLAN_WORK` units, and how many plans."""
    p = s.planner
    per_observer = p.iterations * (p.rollouts + 1) * p.waypoints
    plans = [len(s.observers)] * len(planner.candidates(s))
    if baselines:  # max-legible and max-decoy: one full-observability observer each
        plans += [1] * sum(planner.baseline_scenario(s, label) is not None
                           for label in planner.BASELINES if label != "straight")
    return float(sum(per_observer * (o + len(s.goals)) for o in plans)), len(plans)


def check_work(s: Scenario, label: str, *, baselines: bool) -> None:
    """Refuse, before any work, a command whose planning exceeds `MAX_PLAN_WORK`.

    Raises:
        InputError: one line naming the file and the fields to lower.
    """
    work, plans = plan_work(s, baselines=baselines)
    if work > MAX_PLAN_WORK:
        raise InputError(f"{label}: planner work iterations x (rollouts + 1) x waypoints x "
                         f"(observers + goals) = {work:.3g} over {plans} plans exceeds the hard "
                         f"cap {MAX_PLAN_WORK:.0e} (about 5 minutes); lower "
                         "planner.iterations, planner.rollouts or planner.waypoints")


def review_steps(n_steps: int, n_observers: int, n_goals: int) -> np.ndarray:
    """Indices of the simulation steps whose live beliefs a run records and draws: every step
    while observers x goals x steps fits `MAX_REVIEW_VALUES`, else evenly spaced ones (the
    first and the last included)."""
    stride = max(1, -(-n_steps * n_observers * n_goals // MAX_REVIEW_VALUES))
    steps = np.arange(0, n_steps, stride)
    return steps if steps[-1] == n_steps - 1 else np.r_[steps, n_steps - 1]


def _label(source: str | Path | Scenario) -> str:
    """How messages name a scenario: its file, or <id>.toml for a shipped one."""
    if isinstance(source, Scenario):
        return source.name
    if Path(source).is_file() or str(source) not in scenario_file.shipped_ids():
        return scenario_file.printable_label(str(source))
    return f"{source}.toml"


def evaluate(source: str | Path | Scenario, waypoints: str | Path | np.ndarray) -> EvaluateResult:
    """Score a given path: a JSON file (a list of [x, y], or a plan.json) or an (N, 2) array.

    A plan.json whose `scenario` is not this scenario's name is scored all the same, with a
    warning.
    """
    s = load(source)
    warnings: list[str] = []
    if isinstance(waypoints, np.ndarray):
        path = outputs.check_path(waypoints, s, label="waypoints")
    else:
        read = outputs.read_waypoints_file(waypoints, s)
        path = read.waypoints
        if read.scenario is not None and read.scenario != s.name:
            shown = scenario_file.printable_label(str(waypoints))
            warnings.append(f"{shown}: warning: planned for scenario {read.scenario!r}; scored "
                            f"against {s.name!r}")
    evaluation = scores.evaluate(s, path)
    report = {"scenario": s.name, **outputs.metrics(s, evaluation)}
    return EvaluateResult(scenario=s, waypoints=path, evaluation=evaluation, report=report,
                          warnings=tuple(warnings))


def _stomp_progress(stage: str, total: int, progress: ProgressCallback | None
                    ) -> tuple[int, Callable[[int], None] | None]:
    """How often a plan of `total` iterations reports, and what it calls (None: nobody asks)."""
    every = max(total // STOMP_EVENTS, 1)
    if progress is None:
        return every, None
    return every, lambda iteration: progress(Progress(stage, iteration, total))


def plan(source: str | Path | Scenario, options: PlanOptions = PlanOptions(), *,
         progress: ProgressCallback | None = None) -> PlanResult:
    """Plan a path and write DIR/plan.json (docs/formats.md section 3)."""
    s = load(source, options)
    check_work(s, _label(source), baselines=False)
    out = default_out(s, options.out, "-plan")
    stage = f"STOMP on {s.name}"
    every, advance = _stomp_progress(stage, s.planner.iterations, progress)

    def callback(log: stomp.IterLog) -> None:
        if advance is not None and (log.iteration % every == 0
                                    or log.iteration == s.planner.iterations):
            advance(log.iteration)

    with folders.output_folder(out, force=options.force) as work:
        _report(progress, stage)
        found = planner.plan(s, callback=callback)
        used = planner.as_planned(s, found)
        record = outputs.plan_record(used, found, scores.evaluate(used, found.waypoints))
        outputs.write_atomic(work / "plan.json", outputs.plan_json(record))
    return PlanResult(scenario=used, plan=found, record=record, out=out,
                      files=(out / "plan.json",))


RUN_FILES = ("plan.json", "trajectory.csv", "tracking.json", "recording.rrd", "figure.png")
"""What `run` writes into its folder, in order, with the figure in the default format."""


def run_files(figure_format: str = "png") -> tuple[str, ...]:
    """What `run` writes into its folder, in order, with the figure in `figure_format`."""
    return (*RUN_FILES[:-1], f"figure.{figure_format}")


def run(source: str | Path | Scenario, options: RunOptions = RunOptions(), *,
        progress: ProgressCallback | None = None) -> RunResult:
    """Plan, time, simulate, record: the main job (docs/method.md sections 6-12)."""
    s = load(source, options)
    check_work(s, _label(source), baselines=True)
    out = default_out(s, options.out)
    iterations = s.planner.iterations
    snapshots = sorted({round(i * iterations / SNAPSHOT_COUNT)
                        for i in range(SNAPSHOT_COUNT + 1)} | {80, 480, 700, 1000}
                       & set(range(iterations + 1)))
    stage = f"STOMP on {s.name} (a helper process; the baselines follow)"
    every, advance = _stomp_progress(stage, iterations, progress)
    with folders.output_folder(out, force=options.force) as work:
        _report(progress, stage)
        line = planner.straight_line(s.start, s.goal_position, s.planner.waypoints)
        # What the observers see of the straight line and how far it is from the goals, before
        # the helper forks: what the planner and the scoring both need is then made once, here,
        # and the helper inherits it: on a first run (a fresh numba cache) the visibility and
        # distance kernels, around obstacles the distance fields.
        visibility.masks(s, line, times=visibility.waypoint_times(s, len(line)))
        distances.goal_sq_distances(s, line)
        with background.plans_in_background(s, snapshots=snapshots, progress=advance,
                                            every=every) as helper:
            # Imported after the planner process forked (no engine threads get forked), while
            # it plans on the other core; a Ctrl-C meanwhile stops the command right after.
            with background.interrupts_deferred():
                from dubious_sim.execution import execute, timing, tracking
                from dubious_sim.review import figures, recording

            recording.check_enabled()  # before the work, not after it
            limit, fastest = timing.binding_limit(line, s.robot)  # no plan is faster
            tracking.check_duration(fastest, at_least=True, limit=limit)
            # Scoring the straight line here, while the helper plans on the other core, is how
            # a first run compiles the scoring kernels beside the planner's, not after them;
            # later runs load both from the cache.
            scores.evaluate(s, line)
            found = helper.plan()
            used = planner.as_planned(s, found)

            _report(progress, "timing with ruckig and simulating in MuJoCo")
            done = execute.execute(used, found.waypoints)
            trajectory, log, summary = done.trajectory, done.log, done.summary
            # At most MAX_REVIEW_VALUES observer x goal x step values: bounded memory.
            steps = review_steps(len(log.time), len(s.observers), len(s.goals))
            live_beliefs = scores.live_evaluation(
                s, log.executed[steps], log.time[steps], duration=trajectory.duration,
                n_waypoints=s.planner.waypoints).beliefs
            live = {o.name: live_beliefs[k] for k, o in enumerate(s.observers)}
            _report(progress, "writing results")
            record = outputs.plan_record(used, found, scores.evaluate(used, found.waypoints))
            outputs.write_atomic(work / "plan.json", outputs.plan_json(record))
            outputs.write_atomic(work / "trajectory.csv", outputs.trajectory_csv(log))
            outputs.write_atomic(work / "tracking.json", outputs.tracking_json(summary))
            _report(progress, "waiting for the baselines")
            baselines = helper.baselines()
        _report(progress, "recording")
        paths = {"dubious": found.waypoints} | {k: p.waypoints for k, p in baselines.items()}
        assert found.result is not None
        outputs.write_atomic(work / "recording.rrd", recording.rrd_bytes(recording.Review(
            scenario=used, paths=paths, snapshots=found.result.snapshots, sim_time=log.time,
            reference=log.reference, executed=log.executed, beliefs=live,
            tracking_error=log.error,
            belief_time=None if len(steps) == len(log.time) else log.time[steps],
            stomp_costs=found.result.costs)))
        names = run_files(options.figure_format)
        outputs.write_atomic(work / names[-1], figures.plan_figure(
            used, paths, live, log.time[steps], title=title(s),
            file_format=options.figure_format))
    return RunResult(scenario=used, plan=found, baselines=baselines, record=record,
                     trajectory=trajectory, log=log, tracking=summary, out=out,
                     files=tuple(out / name for name in names))


def reproduce(options: ReproduceOptions = ReproduceOptions(), *,
              progress: ProgressCallback | None = None) -> ReproduceResult:
    """The paper's experiments (docs/method.md section 13): table.md, table.json, figures."""
    with background.interrupts_deferred():  # matplotlib only where figures are drawn
        from dubious_sim.review import figures

    out = Path(options.out)
    written: list[Path] = []
    with folders.output_folder(out, force=options.force) as work:
        def write(name: str, content: str | bytes) -> None:
            outputs.write_atomic(work / name, content)
            written.append(out / name)

        total = len(reproduction.SCENARIOS) + len(reproduction.WORLD_SCENARIOS)
        done = iter(range(total))

        def planning(name: str) -> None:
            _report(progress, f"planning {name}", next(done), total)

        experiments = reproduction.run(progress=planning)
        found = reproduction.claims(experiments)
        world = reproduction.run_world(progress=planning)
        world_found = reproduction.world_claims(world)
        write("table.md", "\n".join([reproduction.table_markdown(experiments, found),
                                     reproduction.world_table_markdown(world, world_found)]))
        table = reproduction.table_json(experiments, found)
        table["world"] = reproduction.world_table_json(world, world_found)
        write("table.json", outputs.dumps(table))
        _report(progress, "drawing figures")
        for e in [*experiments, *world]:
            dubious = e.evaluations["dubious"]
            beliefs = {o.name: dubious.beliefs[i] for i, o in enumerate(e.scenario.observers)}
            steps = np.arange(e.scenario.planner.waypoints, dtype=float)
            write(f"{e.scenario.name}.{options.figure_format}", figures.plan_figure(
                e.scenario, {k: p.waypoints for k, p in e.plans.items()}, beliefs, steps,
                title=title(e.scenario), time_label="waypoint step",
                file_format=options.figure_format))
        snap_id, _ = reproduction.OVER_OPTIMISATION
        snap = next(e for e in experiments if e.scenario.name == snap_id)
        result = snap.plans["dubious"].result
        assert result is not None
        write(f"over-optimisation.{options.figure_format}", figures.snapshot_figure(
            snap.scenario, result.snapshots, title=f"STOMP over-optimisation ({snap_id})",
            file_format=options.figure_format))
    return ReproduceResult(experiments=experiments, claims=found, world=world,
                           world_claims=world_found, out=out, files=tuple(written))


def bench(scenario: str | Path | None = None, *, repeats: int | None = None,
          scale: bool = False, iterations: int | None = None) -> str:
    """The benchmark's report: the planner on a scenario (default fig4-decoy, 7 repeats), or
    with `scale` one plan at the limits of scale (default 1000 iterations).

    Raises:
        InputError: an option that does not apply (repeats or scenario with scale, iterations
            without it).
    """
    from dubious_sim.experiments import benchmark

    if scale:
        if repeats is not None or scenario is not None:
            raise InputError("dubious-sim bench: --repeats and --scenario do not apply with "
                             "--scale (see dubious-sim bench --help)")
        return benchmark.format_scale(benchmark.run_scale(
            iterations=1000 if iterations is None else iterations))
    if iterations is not None:
        raise InputError("dubious-sim bench: --iterations applies only with --scale (the "
                         "benchmark uses the scenario's own; see dubious-sim bench --help)")
    s = scenario_file.load(scenario or "fig4-decoy")
    return benchmark.format_report(benchmark.run(s, repeats=7 if repeats is None else repeats))


def title(s: Scenario) -> str:
    """A figure's title: the scenario's name and description."""
    return f"{s.name}: {s.description}" if s.description else s.name


def _report(progress: ProgressCallback | None, stage: str, done: int = 0, total: int = 0) -> None:
    if progress is not None:
        progress(Progress(stage, done, total))
