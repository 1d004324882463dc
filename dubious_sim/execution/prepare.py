"""The one prepare step every entry point calls (`plan`, `run`, `validate`, `evaluate`, the
sweep's jobs, `reproduce`, the Python API): a scenario made ready to plan, checked once.

The scenario on its schedule when an observer moves (`schedule.scheduled`: the default
duration, or the given one checked; docs/method.md section 10), its planner chosen by name from
the registry, and the closed loop's replan period (the caller's, else the file's) checked
against the schedule's step. Imports ruckig (through `schedule`) only for a moving world.
"""

from __future__ import annotations

from dataclasses import dataclass

from dubious_sim.errors import InputError
from dubious_sim.observers.models import registry as observer_models
from dubious_sim.planning import registry
from dubious_sim.planning.problem import Problem
from dubious_sim.planning.protocol import Planner
from dubious_sim.world import precomputed
from dubious_sim.world.scenario import Scenario


@dataclass(frozen=True)
class Prepared:
    """A scenario ready to plan: the problem, its planner and the loop it runs in."""

    problem: Problem
    """The scenario on its schedule, with the label messages name it by."""
    planner: Planner
    """The planner `planner.method` names (`registry.planner_for`)."""
    replan_period: float | None
    """The closed loop's replan period, [s], checked; None: the open loop."""

    @property
    def scenario(self) -> Scenario:
        """The prepared scenario (`problem.scenario`)."""
        return self.problem.scenario


def prepare(scenario: Scenario, *, label: str, replan: float | None = None) -> Prepared:
    """Make `scenario` ready to plan, every check before any work.

    Args:
        scenario: as read from its file (or built), with the caller's overrides.
        label: how messages name it: its file, or "<id>.toml" for a shipped one.
        replan: the caller's replan period (`--replan`), [s]; None: the file's
            `task.replan_period`, if any.

    Raises:
        ScenarioError: an observer model that is not registered or a parameter it does not
            take; a `task.duration` too short for the robot's limits.
        InputError: a replan period the closed loop cannot keep (naming `--replan` or the
            file's field; the diff-drive robot has no closed loop), or a planner that is not
            registered.
    """
    observer_models.check_scenario(scenario, label)  # every model, before any work
    if scenario.moving_observers:
        from dubious_sim.execution import schedule  # ruckig only; no engine starts threads

        scenario = schedule.scheduled(scenario, label=label)
    period = replan if replan is not None else scenario.replan_period
    if period is not None and scenario.robot.diff_drive:
        raise InputError(f"--replan {period:g}: the closed loop drives the point robot only; "
                         f'{label} has robot.model = "diff_drive"' if replan is not None else
                         f"{label}: task.replan_period = {period:g}: the closed loop drives the "
                         'point robot only; remove it or set robot.model = "point"')
    if period is not None:
        from dubious_sim.execution import schedule

        schedule.check_replan_period(scenario, period, field="--replan" if replan is not None
                                     else f"{label}: task.replan_period")
    return Prepared(problem=Problem(scenario, label, precomputed.of(scenario)),
                    planner=registry.planner_for(scenario.planner.method),
                    replan_period=period)
