"""`evaluate`: score a given path."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from dubious_sim import outputs
from dubious_sim.errors import InputError
from dubious_sim.observers import scores
from dubious_sim.observers.models import registry
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Scenario

if TYPE_CHECKING:  # the records only: the engines are imported when a job needs them
    pass

from dubious_sim.commands.common import load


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


def evaluate(source: str | Path | Scenario, waypoints: str | Path | np.ndarray, *,
             observer_model: str | None = None) -> EvaluateResult:
    """Score a given path: a JSON file (a list of [x, y], or a plan.json) or an (N, 2) array.

    A plan.json whose `scenario` is not this scenario's name is scored all the same, with a
    warning.

    Args:
        source: the scenario.
        waypoints: the path.
        observer_model: "NAME" or "NAME:k=v,...": every observer scored under that model
            (docs/method.md section 15); None: each observer under its own.

    Raises:
        InputError: a bad model name or parameter (the valid ones listed).
    """
    model = None
    if observer_model is not None:
        try:
            model = registry.parse(observer_model)
        except registry.ModelError as exc:
            raise InputError(f"--observer-model {observer_model}: {exc}") from None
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
    evaluation = scores.evaluate(s, path, observer_model=model)
    report = {"scenario": s.name, **outputs.metrics(s, evaluation)}
    return EvaluateResult(scenario=s, waypoints=path, evaluation=evaluation, report=report,
                          warnings=tuple(warnings))
