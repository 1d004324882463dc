"""The prepared problem a planner is given: the scenario, checked and on its schedule, once,
and its world's record of precomputations.

Made by the one prepare step every entry point calls (`execution.prepare`); a planner reads the
scenario as it knows it at planning time (`known`), and takes its free space, graphs, fields
and view models from `world`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from dubious_sim.planning import planner
from dubious_sim.world import precomputed
from dubious_sim.world.precomputed import WorldData
from dubious_sim.world.scenario import Scenario


@dataclass(frozen=True)
class Problem:
    """One scenario, prepared for planning."""

    scenario: Scenario
    """The scenario with the caller's overrides, checked, and on its schedule when an observer
    moves (`task.duration` set); its observers as they truly are (what is scored)."""
    label: str
    """How messages name it: its file, or "<id>.toml" for a shipped one."""
    world: WorldData = field(default=None, compare=False)  # type: ignore[assignment]
    """The record of the scenario's world (`precomputed`): the prepare step passes it; left
    out, the store's. Every scenario `known` returns shares it (only observers differ)."""

    def __post_init__(self) -> None:
        if self.world is None:
            object.__setattr__(self, "world", precomputed.of(self.scenario))
        elif self.world.key != precomputed.world_key(self.scenario):
            raise ValueError(f"problem {self.label}: its world record is not its scenario's")

    def known(self, at: float) -> Scenario:
        """The scenario as the planner knows it at planning time `at` [s]
        (`planner.known_scenario`: `[task] observer_knowledge`)."""
        return planner.known_scenario(self.scenario, at)
