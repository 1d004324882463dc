"""The typed options of every command, checked when they are made."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from dubious_sim.errors import InputError
from dubious_sim.experiments import generate as generation
from dubious_sim.review.palette import FIGURE_FORMATS
from dubious_sim.world.scenario import STRATEGIES, planner_problem

if TYPE_CHECKING:  # the records only: the engines are imported when a job needs them
    pass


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
        check_figure_format(type(self).__name__, self.figure_format)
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
        check_figure_format(type(self).__name__, self.figure_format)


def check_figure_format(kind: str, value: object) -> None:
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
