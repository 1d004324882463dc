"""What every command shares: progress events, the scenario as loaded with its overrides and
schedule, the output folder's default, the hard caps on work, labels and titles."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from dubious_sim.errors import InputError
from dubious_sim.execution import prepare
from dubious_sim.execution.prepare import Prepared
from dubious_sim.observers import visible_set
from dubious_sim.planning import planner, registry
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Scenario

if TYPE_CHECKING:  # the records only: the engines are imported when a job needs them
    pass

from dubious_sim.commands.options import PlanOptions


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



def prepared(source: str | Path | Scenario, options: PlanOptions | None = None, *,
             replan: float | None = None) -> Prepared:
    """A scenario (a TOML file, a shipped id, or a record) with the options' overrides,
    through the one prepare step (`prepare.prepare`: on its schedule, its planner, the replan
    period `replan` or the file's checked)."""
    s = source if isinstance(source, Scenario) else scenario_file.load(source)
    if options is not None:
        settings = s.planner
        for name in ("seed", "iterations", "method"):
            value = getattr(options, name)
            if value is not None:
                settings = dataclasses.replace(settings, **{name: value})
        strategy = options.strategy if options.strategy is not None else s.strategy
        s = dataclasses.replace(s, planner=settings, strategy=strategy)
    ready = prepare.prepare(s, label=label(source), replan=replan)
    visible_set.check_observers_see(ready.scenario, label=label(source))
    return ready


def load(source: str | Path | Scenario, options: PlanOptions | None = None) -> Scenario:
    """The scenario of `prepared`: with the options' overrides, and when an observer moves on
    its schedule (docs/method.md section 10: `[task] duration` defaulted and checked)."""
    return prepared(source, options).scenario


def default_out(s: Scenario, out: str | Path | None, suffix: str = "") -> Path:
    """`out`, or runs/<scenario name><suffix>."""
    # Path(...).name keeps the default inside runs/ whatever the scenario's name holds.
    return Path(out) if out is not None else Path("runs") / Path(f"{s.name}{suffix}").name



def plan_work(s: Scenario, *, baselines: bool, replan_period: float | None = None
              ) -> tuple[float, int]:
    """The planning a command makes for `s` in `MAX_PLAN_WORK` units, and how many plans: as
    its planner counts them (`Planner.work`), the paths it is shown with included when
    `baselines`. A closed loop of `replan_period` (checked, `schedule.check_replan_period`)
    adds its replans (`schedule.replan_work`)."""
    work, plans = registry.planner_for(s.planner.method).work(s, shown=baselines)
    if replan_period is not None:
        from dubious_sim.execution import schedule  # ruckig only

        work += schedule.replan_work(s, replan_period)
    return work, plans


def check_work(s: Scenario, label: str, *, baselines: bool,
               replan_period: float | None = None) -> None:
    """Refuse, before any work, a command whose planning exceeds `MAX_PLAN_WORK` (with a
    closed loop's replans, `replan_period`).

    Raises:
        InputError: one line naming the file and the fields to lower.
    """
    work, plans = plan_work(s, baselines=baselines, replan_period=replan_period)
    if work > MAX_PLAN_WORK:
        replans = "" if replan_period is None else (
            f" and the replans every {replan_period:g} s")
        advice = "" if replan_period is None else ", or replan less often"
        raise InputError(f"{label}: planner work iterations x (rollouts + 1) x waypoints x "
                         f"(observers + goals) = {work:.3g} over {plans} plans{replans} exceeds "
                         f"the hard cap {MAX_PLAN_WORK:.0e} (about 5 minutes); lower "
                         f"planner.iterations, planner.rollouts or planner.waypoints{advice}")


def review_steps(n_steps: int, n_observers: int, n_goals: int) -> np.ndarray:
    """Indices of the simulation steps whose live beliefs a run records and draws: every step
    while observers x goals x steps fits `MAX_REVIEW_VALUES`, else evenly spaced ones (the
    first and the last included)."""
    stride = max(1, -(-n_steps * n_observers * n_goals // MAX_REVIEW_VALUES))
    steps = np.arange(0, n_steps, stride)
    return steps if steps[-1] == n_steps - 1 else np.r_[steps, n_steps - 1]


def label(source: str | Path | Scenario) -> str:
    """How messages name a scenario: its file, or <id>.toml for a shipped one."""
    if isinstance(source, Scenario):
        return source.name
    if Path(source).is_file() or str(source) not in scenario_file.shipped_ids():
        return scenario_file.printable_label(str(source))
    return f"{source}.toml"


def as_drawn(used: Scenario, found: planner.Plan) -> Scenario:
    """The scenario as the figure, the recording and messages show it: under "auto" with
    the strategy the plan used, so that a decoy is named only where that strategy uses one
    (`Scenario.uses_decoy`)."""
    if used.strategy == "auto" and found.strategy in planner.ALPHA:
        return dataclasses.replace(used, strategy=found.strategy)
    return used


def title(s: Scenario) -> str:
    """A figure's title: the scenario's name and description."""
    return f"{s.name}: {s.description}" if s.description else s.name


def report(progress: ProgressCallback | None, stage: str, done: int = 0, total: int = 0) -> None:
    if progress is not None:
        progress(Progress(stage, done, total))
