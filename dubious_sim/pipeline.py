"""Wiring and seeding only: every job of the command line as one Python call.

Typed options in, typed results out, progress through a callback; nothing is printed here
(`cli` prints). For example, the main job on a shipped scenario:

    from dubious_sim import pipeline
    result = pipeline.run("fig4-decoy", pipeline.RunOptions(out="runs/mine", iterations=300))
    print(result.record.objective, result.tracking.max_error_m, result.files)
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dubious_sim import background, folders, outputs
from dubious_sim.errors import InputError
from dubious_sim.experiments import generate as generation
from dubious_sim.experiments import reproduction, sweep_file, sweep_folder, sweep_summary
from dubious_sim.observers import scores, visibility
from dubious_sim.planning import direct, planner, stomp
from dubious_sim.review.palette import EXECUTED, FIGURE_FORMATS
from dubious_sim.world import distances, scenario_file
from dubious_sim.world.scenario import STRATEGIES, Scenario, planner_problem

if TYPE_CHECKING:  # the records only: the engines are imported when a job needs them
    from dubious_sim.execution import closed_loop as closed_loop_types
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
    eta_s: float | None = None
    """Estimated time to the end of the stage, [s]; None when not estimated."""


ProgressCallback = Callable[[Progress], None]
"""Called with each `Progress` event, in the calling process, in order."""

STOMP_EVENTS = 50
"""A plan reports its progress about this many times (every 2 % of its iterations)."""
MAX_PLAN_WORK = 1e10
"""Hard cap on the planning a command may do (docs/formats.md section 6): iterations x
(rollouts + 1) x waypoints x (observers + goals), summed over every plan it makes (each of
auto's candidates; `run` adds the baselines). STOMP costs 10 to 30 ns per unit on a 2-core
machine (`bench --scale`: 2.8e9 units in 26.4 s, 9.4 ns), so the cap is at most about 5
minutes of planning."""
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

    replan: float | None = None
    """Overrides task.replan_period: replan the rest of the path every this many seconds in a
    closed loop (docs/method.md section 10), [s]; None: the file's (open loop without one)."""
    live: str | None = None
    """Also stream the run to a Rerun viewer: "spawn" (a viewer Rerun starts) or a viewer's
    address rerun+http://HOST:PORT/proxy; None: only the file."""

    figure_format: str = "png"
    """The figure's file format, one of `FIGURE_FORMATS`: figure.png, figure.svg, figure.pdf."""

    def __post_init__(self) -> None:
        super().__post_init__()
        _check_figure_format(type(self).__name__, self.figure_format)
        if self.replan is not None and (isinstance(self.replan, bool) or not (
                isinstance(self.replan, float | int) and np.isfinite(self.replan)
                and self.replan > 0)):
            raise InputError(f"--replan {self.replan!r}: expected a finite number of seconds "
                             "> 0")
        if self.live is not None and self.live != LIVE_SPAWN:
            from dubious_sim.review import recording  # Rerun, late: only to check the address

            recording.check_viewer_url(self.live)


LIVE_SPAWN = "spawn"
"""`RunOptions.live`: have Rerun spawn a viewer."""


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
class GenerateOptions:
    """Options of `generate` (docs/method.md section 14)."""

    count: int
    """Number of scenarios."""
    seed: int = 0
    """Seed of the suite: the same seed gives the same files."""
    goals: int = 3
    """Goals per scenario."""
    observers: int = 2
    """Observers per scenario."""
    obstacles: int = 0
    """Box obstacles per scenario."""
    sensors: bool = False
    """Field-of-view sensors instead of box regions."""
    force: bool = False
    """Replace `out` if it is a result folder this tool wrote and nobody has changed since."""

    def __post_init__(self) -> None:
        for name in generation.LIMITS:
            problem = generation.setting_problem(name, getattr(self, name))
            if problem is not None:
                raise InputError(f"GenerateOptions.{name} = {getattr(self, name)!r}: {problem}")


@dataclass(frozen=True)
class SweepOptions:
    """Options of `sweep` (docs/method.md section 14)."""

    out: str | Path
    """The sweep folder: refused if it exists, unless `resume`."""
    backend: str = "serial"
    """"serial", "process" or "ray"."""
    workers: int | None = None
    """At most this many jobs at once (process, ray); None: every CPU."""
    address: str | None = None
    """The Ray cluster to join (ray only); None starts a local instance."""
    resume: bool = False
    """Continue the sweep in `out`: the jobs whose records it holds are not run again."""

    def __post_init__(self) -> None:
        from dubious_sim.experiments import sweep  # names and rules only: Ray loads later

        if self.backend not in sweep.BACKENDS:
            raise InputError(f"SweepOptions.backend = {self.backend!r}: expected one of "
                             f"{', '.join(sweep.BACKENDS)}")


@dataclass(frozen=True)
class PlanResult:
    """What `plan` made."""

    scenario: Scenario
    """The scenario as planned: options applied, the decoy goal the plan used."""
    plan: planner.Plan
    """The plan: DUBIOUS (for "auto", the best candidate) or the direct planner's."""
    record: outputs.PlanRecord
    """What plan.json holds (`record.comparison`: the plan against the baselines)."""
    out: Path
    """The output folder, as given (or the default)."""
    files: tuple[Path, ...]
    """The files written, inside `out`."""
    direct: direct.DirectResult | None = None
    """The direct planner's result (status, robustness, the existing paths); None for
    DUBIOUS."""


@dataclass(frozen=True)
class RunResult:
    """What `run` made: the plan, its execution and the files."""

    scenario: Scenario
    """The scenario as planned: options applied, the decoy goal the plan used."""
    plan: planner.Plan
    """The plan: DUBIOUS or the direct planner's."""
    baselines: dict[str, planner.Plan]
    """The baselines, by label ("straight", "max-legible", "max-decoy"); for a direct plan
    also "dubious", the DUBIOUS plan of the same strategy."""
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
    direct: direct.DirectResult | None = None
    """The direct planner's result; None for DUBIOUS."""
    replans: tuple[closed_loop_types.Replan, ...] = ()
    """The closed loop's replans, in order (docs/method.md section 10); empty in an open loop."""
    warnings: tuple[str, ...] = ()
    """One line each, e.g. a live viewer that could not be reached (the files are whole)."""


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
    methods: list[reproduction.Methods]
    """Every paper scenario planned by both planners, planned and executed."""
    method_claims: list[reproduction.Claim]
    """The direct planner's claims on the paper scenarios."""
    world_methods: list[reproduction.Methods]
    """Every world scenario planned by both planners."""
    world_method_claims: list[reproduction.Claim]
    """The direct planner's claims on the world scenarios."""
    moving: list[reproduction.LoopExperiment]
    """Every moving scenario run open and closed loop (docs/method.md section 10)."""
    moving_claims: list[reproduction.Claim]
    """The closed loop's claims and whether they hold."""
    out: Path
    """The output folder, as given."""
    files: tuple[Path, ...]
    """The files written, inside `out`."""


@dataclass(frozen=True)
class GenerateResult:
    """What `generate` made."""

    scenarios: tuple[generation.GeneratedScenario, ...]
    """The scenarios, in order."""
    out: Path
    """The output folder, as given."""
    files: tuple[Path, ...]
    """The scenario files written, inside `out`, one per scenario."""


@dataclass(frozen=True)
class SweepResult:
    """What `sweep` made."""

    sweep: sweep_file.Sweep
    """The sweep file, checked, and its jobs."""
    records: tuple[dict, ...]
    """Every job's record, in job order (docs/formats.md section 8)."""
    ran: int
    """Jobs run by this call (the others' records were in the folder already)."""
    failed: int
    """Jobs whose record says "failed"."""
    out: Path
    """The sweep folder, as given."""
    files: tuple[Path, ...]
    """results.csv, summary.md and summary.png, inside `out`."""


def load(source: str | Path | Scenario, options: PlanOptions | None = None) -> Scenario:
    """A scenario (a TOML file, a shipped id, or a record) with the options' overrides, and,
    when an observer moves, on its schedule (docs/method.md section 10: `[task] duration`
    defaulted and checked)."""
    s = source if isinstance(source, Scenario) else scenario_file.load(source)
    if options is not None:
        settings = s.planner
        for name in ("seed", "iterations", "method"):
            value = getattr(options, name)
            if value is not None:
                settings = dataclasses.replace(settings, **{name: value})
        strategy = options.strategy if options.strategy is not None else s.strategy
        s = dataclasses.replace(s, planner=settings, strategy=strategy)
    if s.moving_observers:
        from dubious_sim.execution import schedule  # ruckig only; no engine starts threads

        s = schedule.scheduled(s, label=_label(source))
    return s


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
    """The planning a command makes for `s` in `MAX_PLAN_WORK` units, and how many plans.

    A direct plan counts every path it must beat (DUBIOUS for every strategy and decoy and
    the baselines) and its search: each generation scores its population under every time
    law (an upper bound), once per starting path (at most one per side of each obstacle).
    """
    p = s.planner
    per_observer = p.iterations * (p.rollouts + 1) * p.waypoints
    planned = dataclasses.replace(s, strategy="auto") if p.method == "direct" else s
    plans = [len(s.observers)] * len(planner.candidates(planned))
    if baselines or p.method == "direct":  # max-legible, max-decoy: one observer each
        plans += [1] * sum(planner.baseline_scenario(s, label) is not None
                           for label in planner.BASELINES if label != "straight")
    work = float(sum(per_observer * (o + len(s.goals)) for o in plans))
    if p.method == "direct":
        starts = 1 + 2 * len(s.obstacles)
        generations = min(p.iterations, starts * sum(g for _, g, _ in direct.LEVELS))
        laws = len(direct.TIME_LAWS) + 4  # the other time laws, constant speed, stops, sides
        work += (generations * (p.rollouts + 1) * direct.SAMPLES_PER_WAYPOINT * p.waypoints
                 * laws * (len(s.observers) + len(s.goals)))
        return work, len(plans) + 1
    return work, len(plans)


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


def _direct_search(s: Scenario, progress: ProgressCallback | None
                   ) -> tuple[direct.Search, dict[int, np.ndarray]]:
    """The direct planner's search with progress by generation, and its best path after each
    generation (the recording's `stomp_iter` timeline shows them)."""
    stage = f"direct search on {s.name} (the paths it must beat plan in a helper process)"
    total = min(s.planner.iterations, len(direct.starting_paths(s))
                * sum(g for _, g, _ in direct.LEVELS))
    every = max(total // STOMP_EVENTS, 1)
    best: dict[int, np.ndarray] = {}

    def callback(log: direct.DirectLog) -> None:
        if log.path is not None:
            best[log.generation] = log.path
        if progress is not None and (log.generation % every == 0 or log.generation == total):
            progress(Progress(stage, log.generation, total))

    _report(progress, stage)
    return direct.search(s, callback=callback), best


def _engines_checked(s: Scenario, line: np.ndarray) -> tuple[Any, Any, Any]:
    """The engine modules `run` needs (execute, figures, recording), imported, and
    the checks that need them passed: Rerun not disabled, no plan slower than the simulation
    cap (on the straight line `line`, the fastest path there is).

    Imported after the planner processes forked (no engine threads get forked), while they
    plan on the other core; a Ctrl-C meanwhile stops the command right after.
    """
    with background.interrupts_deferred():
        from dubious_sim.execution import execute, timing, tracking
        from dubious_sim.review import figures, recording

    recording.check_enabled()  # before any file is written
    limit, fastest = timing.binding_limit(line, s.robot)  # no plan is faster
    tracking.check_duration(fastest, at_least=True, limit=limit)
    return execute, figures, recording


def _direct_plan(s: Scenario, helper: background.Existing, progress: ProgressCallback | None,
                 *, meanwhile: Callable[[], object] | None = None
                 ) -> tuple[planner.Plan, direct.DirectResult, dict[str, planner.Plan],
                            dict[int, np.ndarray]]:
    """The direct plan: the search here while helper processes plan the existing paths
    (rule 1), then the decision; `meanwhile` runs between the search and the wait for them.
    Returns the plan, the result, the existing plans and the best path after each
    generation."""
    began = time.perf_counter()
    found, best = _direct_search(s, progress)
    if meanwhile is not None:
        _report(progress, "importing the engines")
        meanwhile()
    _report(progress, "waiting for the paths the direct plan must beat")
    existing = helper.existing()
    result = direct.decide(s, found, {k: p.waypoints for k, p in existing.items()})
    return (direct.as_plan(s, result, elapsed_s=time.perf_counter() - began), result, existing,
            best)


def _baselines_of(s: Scenario, existing: dict[str, planner.Plan]) -> dict[str, planner.Plan]:
    """The baselines among a direct plan's existing paths, then the DUBIOUS plan of the
    scenario's strategy ("dubious"): planned once, shared with the comparison and the
    review."""
    found = {k: existing[k] for k in planner.baseline_labels(s) if k in existing}
    return {**found, "dubious": direct.dubious_of(s, existing)}


def _comparison(used: Scenario, found: planner.Plan, evaluation: scores.Evaluation,
                baselines: dict[str, planner.Plan]) -> outputs.Comparison:
    """The plan against the straight (shortest) path and the baselines, by its strategy's
    objective (docs/method.md section 8); for a direct plan against DUBIOUS too."""
    others = {k: scores.evaluate(used, p.waypoints) for k, p in baselines.items()
              if k != found.label}
    return outputs.compare(used, evaluation, others)


def plan(source: str | Path | Scenario, options: PlanOptions = PlanOptions(), *,
         progress: ProgressCallback | None = None) -> PlanResult:
    """Plan a path and write DIR/plan.json (docs/formats.md section 3).

    The baselines (and for a direct plan every path it must beat) are planned in a helper
    process meanwhile: plan.json compares the plan with them.
    """
    s = load(source, options)
    check_work(s, _label(source), baselines=True)
    out = default_out(s, options.out, "-plan")
    result: direct.DirectResult | None = None
    with folders.output_folder(out, force=options.force) as work:
        if s.planner.method == "direct":
            with background.existing_in_background(s) as helpers:
                found, result, existing, _ = _direct_plan(s, helpers, progress)
            baselines = _baselines_of(s, existing)
        else:
            stage = f"STOMP on {s.name} (the baselines plan in a helper process)"
            every, advance = _stomp_progress(stage, s.planner.iterations, progress)

            def callback(log: stomp.IterLog) -> None:
                if advance is not None and (log.iteration % every == 0
                                            or log.iteration == s.planner.iterations):
                    advance(log.iteration)

            with background.plans_in_background(s, jobs=("baselines",)) as helper:
                _report(progress, stage)
                found = planner.plan(s, callback=callback)
                _report(progress, "waiting for the baselines")
                baselines = helper.baselines()
        used = planner.as_planned(s, found)
        evaluation = scores.evaluate(used, found.waypoints)
        record = outputs.plan_record(used, found, evaluation, direct=result,
                                     comparison=_comparison(used, found, evaluation, baselines))
        outputs.write_atomic(work / "plan.json", outputs.plan_json(record))
    return PlanResult(scenario=used, plan=found, record=record, out=out,
                      files=(out / "plan.json",), direct=result)


FIGURE_STRIDE = 10
"""A closed loop's figure draws the executed path at every this many simulation steps."""
RUN_FILES = ("plan.json", "trajectory.csv", "tracking.json", "recording.rrd", "figure.png")
"""What `run` writes into its folder, in order, with the figure in the default format."""


def run_files(figure_format: str = "png") -> tuple[str, ...]:
    """What `run` writes into its folder, in order, with the figure in `figure_format`."""
    return (*RUN_FILES[:-1], f"figure.{figure_format}")


def run(source: str | Path | Scenario, options: RunOptions = RunOptions(), *,
        progress: ProgressCallback | None = None) -> RunResult:
    """Plan, time, simulate, record: the main job (docs/method.md sections 6-12); with a
    replan period (`RunOptions.replan` or task.replan_period), in a closed loop (section 10)."""
    s = load(source, options)
    check_work(s, _label(source), baselines=True)
    period = options.replan if options.replan is not None else s.replan_period
    if period is not None:
        from dubious_sim.execution import schedule  # ruckig only

        schedule.check_replan_period(s, period, field="--replan" if options.replan is not None
                                     else f"{_label(source)}: task.replan_period")
    out = default_out(s, options.out)
    iterations = s.planner.iterations
    snapshots = sorted({round(i * iterations / SNAPSHOT_COUNT)
                        for i in range(SNAPSHOT_COUNT + 1)} | {80, 480, 700, 1000}
                       & set(range(iterations + 1)))
    is_direct = s.planner.method == "direct"
    stage = f"STOMP on {s.name} (a helper process; the baselines follow)"
    every, advance = _stomp_progress(stage, iterations, progress)
    result: direct.DirectResult | None = None
    with folders.output_folder(out, force=options.force) as work:
        _report(progress, "starting the helper processes" if is_direct else stage)
        line = planner.straight_line(s.start, s.goal_position, s.planner.waypoints)
        if not is_direct:
            # What the observers see of the straight line and how far it is from the goals,
            # before the helper forks: what the planner and the scoring both need is then made
            # once, here, and the helper inherits it: on a first run (a fresh numba cache) the
            # visibility and distance kernels, around obstacles the distance fields. (For a
            # direct plan a helper makes them meanwhile: `existing_in_background`.)
            visibility.masks(s, line, times=visibility.waypoint_times(s, len(line)))
            distances.goal_sq_distances(s, line)
        helping = background.existing_in_background(s) if is_direct else \
            background.plans_in_background(s, snapshots=snapshots, progress=advance, every=every)
        with helping as helper:
            if isinstance(helper, background.Existing):
                # The search here, the paths it must beat in the helpers (docs/method.md
                # section 8); the baselines are among them. The engines are imported after
                # the search, while the helpers finish: on a first run the search's kernels
                # compile first, and nothing waits for the imports.
                engines: list[tuple[Any, Any, Any]] = []
                found, result, existing, progression = _direct_plan(
                    s, helper, progress,
                    meanwhile=lambda: engines.append(_engines_checked(s, line)))
                baselines = _baselines_of(s, existing)
                ((execute, figures, recording),) = engines
            else:
                execute, figures, recording = _engines_checked(s, line)
                # Scoring the straight line here, while the helper plans on the other core, is
                # how a first run compiles the scoring kernels beside the planner's, not after
                # them; later runs load both from the cache.
                scores.evaluate(s, line)
                found = helper.plan()
                assert found.result is not None
                progression = found.result.snapshots
            used = planner.as_planned(s, found)
            live = None if options.live is None else recording.LiveViewer(
                used, url=None if options.live == LIVE_SPAWN else options.live)
            if live is not None:
                live.started({found.label: found.waypoints})

            replans: tuple = ()
            if period is None:
                _report(progress, "timing with ruckig and simulating in MuJoCo")
                done = execute.execute(used, found.waypoints)
                trajectory, log, summary = done.trajectory, done.log, done.summary
            else:
                loop = _closed_loop(used, found, period, live, progress)
                trajectory, log, summary = loop.trajectory, loop.log, loop.summary
                replans = loop.replans
            # At most MAX_REVIEW_VALUES observer x goal x step values: bounded memory.
            steps = review_steps(len(log.time), len(s.observers), len(s.goals))
            live_beliefs = scores.live_evaluation(
                s, log.executed[steps], log.time[steps], duration=trajectory.duration,
                n_waypoints=s.planner.waypoints).beliefs
            live_beliefs_by_name = {o.name: live_beliefs[k] for k, o in enumerate(s.observers)}
            if isinstance(helper, background.Background):
                _report(progress, "waiting for the baselines")
                baselines = helper.baselines()
        _report(progress, "writing results")
        evaluation = scores.evaluate(used, found.waypoints)
        record = outputs.plan_record(used, found, evaluation, direct=result,
                                     comparison=_comparison(used, found, evaluation, baselines))
        outputs.write_atomic(work / "plan.json", outputs.plan_json(record))
        outputs.write_atomic(work / "trajectory.csv", outputs.trajectory_csv(log))
        outputs.write_atomic(work / "tracking.json", outputs.tracking_json(summary))
        _report(progress, "recording")
        paths = {found.label: found.waypoints} | {k: p.waypoints for k, p in baselines.items()}
        review = recording.Review(
            scenario=used, paths=paths, snapshots=progression, sim_time=log.time,
            reference=log.reference, executed=log.executed, beliefs=live_beliefs_by_name,
            tracking_error=log.error,
            belief_time=None if len(steps) == len(log.time) else log.time[steps],
            stomp_costs=None if result is not None or found.result is None
            else found.result.costs,
            replans=() if not replans else ((0.0, found.waypoints),
                                            *((r.time, r.waypoints) for r in replans)))
        outputs.write_atomic(work / "recording.rrd", recording.rrd_bytes(review))
        names = run_files(options.figure_format)
        drawn = paths if not replans else paths | {
            # What the robot drove, its plan having changed at every replan (every 20 ms).
            EXECUTED: log.executed[::FIGURE_STRIDE]}
        outputs.write_atomic(work / names[-1], figures.plan_figure(
            used, drawn, live_beliefs_by_name, log.time[steps], title=title(s),
            file_format=options.figure_format))
        warnings: list[str] = []
        if live is not None:
            _report(progress, "streaming to the viewer")
            live.finished(review)
            live.close()
            warnings += live.problems
    return RunResult(scenario=used, plan=found, baselines=baselines, record=record,
                     trajectory=trajectory, log=log, tracking=summary, out=out,
                     files=tuple(out / name for name in names), direct=result,
                     replans=replans, warnings=tuple(warnings))


def _closed_loop(s: Scenario, found: planner.Plan, period: float, live, progress
                 ) -> closed_loop_types.ClosedLoop:
    """`closed_loop.run`, reporting each replan and streaming each chunk to `live`."""
    from dubious_sim.execution import closed_loop, schedule

    total = len(closed_loop.replan_steps(period, schedule.step(s), s.planner.waypoints))
    stage = f"closed loop on {s.name}: replanning every {period:g} s"
    _report(progress, stage, 0, total)
    done = 0

    def event(e: closed_loop_types.LoopEvent) -> None:
        nonlocal done
        if live is not None:
            live.chunk(e.chunk.time, e.chunk.reference, e.chunk.executed)
            if e.replan is not None:
                live.replanned(e.replan.time, e.replan.waypoints)
        if e.replan is not None:
            done += 1
            _report(progress, stage, min(done, total), total)

    return closed_loop.run(s, found, period=period, callback=event)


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

        total = (2 * (len(reproduction.SCENARIOS) + len(reproduction.WORLD_SCENARIOS))
                 + len(reproduction.MOVING_SCENARIOS))
        done = iter(range(total))

        def planning(name: str) -> None:
            _report(progress, f"planning {name}", next(done), total)

        def both(name: str) -> None:
            _report(progress, f"planning {name} with the direct planner, executing both plans",
                    next(done), total)

        experiments = reproduction.run(progress=planning)
        found = reproduction.claims(experiments)
        world = reproduction.run_world(progress=planning)
        world_found = reproduction.world_claims(world)
        methods = reproduction.run_methods(experiments, progress=both)
        method_found = reproduction.method_claims(methods, paper=True)
        world_methods = reproduction.run_methods(world, progress=both)
        world_method_found = reproduction.method_claims(world_methods, paper=False)
        moving = reproduction.run_moving(progress=planning)
        moving_found = reproduction.moving_claims(moving)
        write("table.md", "\n".join([
            reproduction.table_markdown(experiments, found),
            reproduction.world_table_markdown(world, world_found),
            reproduction.methods_markdown(methods, method_found, title="Paper scenarios"),
            reproduction.methods_markdown(world_methods, world_method_found,
                                          title="World scenarios"),
            reproduction.moving_table_markdown(moving, moving_found)]))
        table = reproduction.table_json(experiments, found)
        table["world"] = reproduction.world_table_json(world, world_found)
        table["methods"] = reproduction.methods_json(methods, method_found)
        table["world_methods"] = reproduction.methods_json(world_methods, world_method_found)
        table["moving"] = reproduction.moving_table_json(moving, moving_found)
        write("table.json", outputs.dumps(table))
        _report(progress, "drawing figures")
        directs = {m.scenario.name: m.results["direct"].waypoints
                   for m in [*methods, *world_methods]}
        for e in [*experiments, *world]:
            dubious = e.evaluations["dubious"]
            beliefs = {o.name: dubious.beliefs[i] for i, o in enumerate(e.scenario.observers)}
            steps = np.arange(e.scenario.planner.waypoints, dtype=float)
            paths = {k: p.waypoints for k, p in e.plans.items()} | {
                "direct": directs[e.scenario.name]}
            write(f"{e.scenario.name}.{options.figure_format}", figures.plan_figure(
                e.scenario, paths, beliefs, steps, title=title(e.scenario),
                time_label="waypoint step", file_format=options.figure_format))
        snap_id, _ = reproduction.OVER_OPTIMISATION
        snap = next(e for e in experiments if e.scenario.name == snap_id)
        result = snap.plans["dubious"].result
        assert result is not None
        write(f"over-optimisation.{options.figure_format}", figures.snapshot_figure(
            snap.scenario, result.snapshots, title=f"STOMP over-optimisation ({snap_id})",
            file_format=options.figure_format))
    return ReproduceResult(experiments=experiments, claims=found, world=world,
                           world_claims=world_found, methods=methods,
                           method_claims=method_found, world_methods=world_methods,
                           world_method_claims=world_method_found, moving=moving,
                           moving_claims=moving_found, out=out,
                           files=tuple(written))


def generate(out: str | Path, options: GenerateOptions, *,
             progress: ProgressCallback | None = None) -> GenerateResult:
    """Write a suite of generated scenarios into a new folder, one TOML file each
    (docs/method.md section 14): the same files for the same options."""
    settings = generation.SuiteSettings(
        count=options.count, seed=options.seed, goals=options.goals,
        observers=options.observers, obstacles=options.obstacles, sensors=options.sensors)
    out = Path(out)
    made = []
    with folders.output_folder(out, force=options.force) as work:
        for index in range(1, settings.count + 1):
            _report(progress, "generating scenarios", index - 1, settings.count)
            found = generation.scenario(settings, index)
            outputs.write_atomic(work / f"{found.name}.toml", found.text)
            made.append(found)
    return GenerateResult(scenarios=tuple(made), out=out,
                          files=tuple(out / f"{g.name}.toml" for g in made))


SWEEP_FILES = ("results.csv", "summary.md", "summary.png")
"""What `sweep` writes into its folder once every job is done (beside jobs/ and sweep.json)."""


def sweep(source: str | Path, options: SweepOptions, *,
          progress: ProgressCallback | None = None) -> SweepResult:
    """Run a sweep file's jobs and write their results (docs/formats.md section 8).

    Everything is checked before any work: the sweep file, every scenario and override, the
    planning cap of every job, the backend (Ray installed). Each finished job's record is
    written at once, so a sweep that is killed keeps its finished jobs, and `resume` runs only
    the others.
    """
    from dubious_sim.experiments import sweep as backends

    spec = sweep_file.load(source)
    label = scenario_file.printable_label(str(source))
    scenarios = dict(spec.scenarios)
    for job in spec.jobs:
        check_work(sweep_file.apply(scenarios[job.source], job.overrides),
                   f"{label}: {job.source}", baselines=False)
    with backends.session(options.backend, workers=options.workers,
                          address=options.address) as run_jobs:  # Ray reached: then files
        folder = sweep_folder.open_folder(options.out, spec, resume=options.resume)
        done = sweep_folder.finished(folder, spec.jobs) if options.resume else {}
        pending = [job for job in spec.jobs if job.id not in done]
        total, stage = len(spec.jobs), f"sweep {spec.path.name}"
        _report(progress, stage, len(done), total)
        began = time.perf_counter()
        ran = 0
        with contextlib.closing(run_jobs(pending)) as finished:
            for record in finished:
                done[record["id"]] = sweep_folder.write_record(folder, record)
                ran += 1
                rate = (time.perf_counter() - began) / ran
                if progress is not None:
                    progress(Progress(stage, len(done), total,
                                      eta_s=rate * (total - len(done))))
    # The job, not an older record, says where its scenario is now (the id is the same).
    records = tuple({**done[job.id], "source": job.source} for job in spec.jobs)
    _report(progress, "writing results.csv, summary.md and summary.png")
    title = spec.description or f"Sweep {spec.path.name}"
    outputs.write_atomic(folder / "results.csv", sweep_summary.results_csv(records))
    outputs.write_atomic(folder / "summary.md",
                         sweep_summary.summary_markdown(records, title=title))
    with background.interrupts_deferred():  # matplotlib only where the figure is drawn
        from dubious_sim.review import figures
    found = sweep_summary.groups(records)
    outputs.write_atomic(folder / "summary.png", figures.sweep_figure(
        {g.label: g.objectives for g in found}, {g.label: g.gains for g in found},
        title=title))
    return SweepResult(sweep=spec, records=records, ran=ran,
                       failed=sum(r["status"] != "ok" for r in records), out=Path(options.out),
                       files=tuple(Path(options.out) / name for name in SWEEP_FILES))


def bench(scenario: str | Path | None = None, *, repeats: int | None = None,
          scale: bool = False, iterations: int | None = None, method: str | None = None) -> str:
    """The benchmark's report: the planners on a scenario (default fig4-decoy, 7 repeats;
    `method` "dubious" or "direct" times only that one), or with `scale` one plan at the
    limits of scale (default 1000 iterations).

    Raises:
        InputError: an option that does not apply (repeats, scenario or method with scale,
            iterations without it), or an unknown method.
    """
    from dubious_sim.experiments import benchmark

    if method is not None and method not in benchmark.METHODS:
        raise InputError(f"dubious-sim bench: method = {method!r}: expected one of "
                         f"{', '.join(benchmark.METHODS)}")
    if scale:
        if repeats is not None or scenario is not None or method is not None:
            raise InputError("dubious-sim bench: --repeats, --scenario and --method do not "
                             "apply with --scale (see dubious-sim bench --help)")
        return benchmark.format_scale(benchmark.run_scale(
            iterations=1000 if iterations is None else iterations))
    if iterations is not None:
        raise InputError("dubious-sim bench: --iterations applies only with --scale (the "
                         "benchmark uses the scenario's own; see dubious-sim bench --help)")
    s = scenario_file.load(scenario or "fig4-decoy")
    methods = benchmark.METHODS if method is None else (method,)
    return benchmark.format_report(benchmark.run(s, repeats=7 if repeats is None else repeats,
                                                 methods=methods))


BENCH_STAGES = ("world", "visibility", "stomp", "sweep")
"""The stage benchmarks of `bench_stage`, beside the planners' (`bench`)."""


def bench_stage(stage: str, *, repeats: int | None = None) -> str:
    """One stage's benchmark report (medians over `repeats`, the benchmark's default if None):
    "world" planning around obstacles (docs/method.md section 9), "visibility" the masks
    (section 2), "stomp" STOMP's overhead and warm replans (sections 6, 10), "sweep" the
    backends' overhead per job (section 14).

    Raises:
        InputError: an unknown stage.
    """
    if stage not in BENCH_STAGES:
        raise InputError(f"dubious-sim bench: stage {stage!r}: expected one of "
                         f"{', '.join(BENCH_STAGES)}")
    options = {} if repeats is None else {"repeats": repeats}
    if stage == "world":
        from dubious_sim.experiments import world_bench

        return world_bench.format_report(world_bench.run(**options))
    if stage == "visibility":
        from dubious_sim.experiments import visibility_bench

        return visibility_bench.format_report(visibility_bench.run(**options))
    if stage == "stomp":
        from dubious_sim.experiments import stomp_bench

        return stomp_bench.format_report(stomp_bench.run(**options))
    from dubious_sim.experiments import sweep, sweep_bench

    return sweep_bench.format_report(sweep_bench.run(**options, ray=sweep.ray_available()))


def title(s: Scenario) -> str:
    """A figure's title: the scenario's name and description."""
    return f"{s.name}: {s.description}" if s.description else s.name


def _report(progress: ProgressCallback | None, stage: str, done: int = 0, total: int = 0) -> None:
    if progress is not None:
        progress(Progress(stage, done, total))
