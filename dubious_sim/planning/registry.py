"""The planners by name: the built-in ones and the plug-ins' (entry-point group
`dubious_sim.planners`), each made once per process and chosen once per command.

docs/architecture.md, "Adding a planner", says how a package registers one.
"""

from __future__ import annotations

import functools

from dubious_sim import plugins
from dubious_sim.errors import InputError
from dubious_sim.planning import grid_planners
from dubious_sim.planning.direct_planner import DirectPlanner
from dubious_sim.planning.dubious_planner import DubiousPlanner
from dubious_sim.planning.protocol import Planner
from dubious_sim.world.scenario import METHODS, method_names

BUILT_IN: dict[str, type] = {"dubious": DubiousPlanner, "direct": DirectPlanner,
                             **grid_planners.PLANNERS}
"""The built-in planners, in `world.scenario.METHODS` order."""
assert tuple(BUILT_IN) == METHODS


def names() -> tuple[str, ...]:
    """Every registered planner's name: the built-in ones, then the plug-ins' (sorted)."""
    return method_names()


@functools.cache
def planner_for(name: str) -> Planner:
    """The planner registered as `name`, made once (a plug-in's imported only now).

    Raises:
        InputError: no planner of that name (the message lists the registered ones), or a
            plug-in that cannot be loaded or is not a `Planner` named `name`.
    """
    if name in BUILT_IN:
        return BUILT_IN[name]()
    if name not in names():
        raise InputError(f"planner.method = {name!r}: expected one of {', '.join(names())}")
    made = plugins.load(plugins.PLANNERS, name)
    found = made() if isinstance(made, type) else made
    if not isinstance(found, Planner) or getattr(found, "name", None) != name:
        raise InputError(f"{plugins.PLANNERS}: entry point {name} gives {found!r}: expected a "
                         f"Planner (docs/architecture.md) whose name is {name!r}")
    return found
