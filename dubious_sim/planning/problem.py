"""The prepared problem a planner is given: the scenario, checked and on its schedule, once.

Made by the one prepare step every entry point calls (`execution.prepare`); a planner reads the
scenario as it knows it at planning time (`known`).
"""

from __future__ import annotations

from dataclasses import dataclass

from dubious_sim.planning import planner
from dubious_sim.world.scenario import Scenario


@dataclass(frozen=True)
class Problem:
    """One scenario, prepared for planning."""

    scenario: Scenario
    """The scenario with the caller's overrides, checked, and on its schedule when an observer
    moves (`task.duration` set); its observers as they truly are (what is scored)."""
    label: str
    """How messages name it: its file, or "<id>.toml" for a shipped one."""

    def known(self, at: float) -> Scenario:
        """The scenario as the planner knows it at planning time `at` [s]
        (`planner.known_scenario`: `[task] observer_knowledge`)."""
        return planner.known_scenario(self.scenario, at)
