"""Plug-ins: what other packages register through entry points (docs/architecture.md, "Adding
a planner").

A package adds a planner by declaring an entry point in the group `PLANNERS` of its
`pyproject.toml`; its name is then usable wherever a method is named (`[planner] method`,
`--method`, a sweep grid). This module only reads the names and loads the objects, with
`importlib.metadata` and nothing of the package, so that the scenario checks (the bottom of
the data flow) can list every valid name; `planning.registry` turns the objects into planners.
"""

from __future__ import annotations

import functools
import importlib.metadata

from dubious_sim.errors import InputError

PLANNERS = "dubious_sim.planners"
"""The entry-point group of planners: name = "module:Class", the class built with no
arguments."""


@functools.cache
def entry_points(group: str) -> dict[str, importlib.metadata.EntryPoint]:
    """The entry points of `group` installed in this environment, {name: entry point}, read
    once per process (later installs are seen by the next process)."""
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=group)}


def names(group: str, built_in: tuple[str, ...]) -> tuple[str, ...]:
    """Every registered name of `group`: the built-in ones, then the plug-ins' (sorted); a
    plug-in may not take a built-in name (the built-in one is kept)."""
    return built_in + tuple(sorted(set(entry_points(group)) - set(built_in)))


def choice_problem(group: str, built_in: tuple[str, ...], value: object) -> str | None:
    """What is wrong with `value` as a name of `group`, or None: "expected one of ..." listing
    every registered name. The entry points are read only for a name that is not built in."""
    if isinstance(value, str) and value in built_in:
        return None
    known = names(group, built_in)
    return None if value in known else f"expected one of {', '.join(known)}"


def load(group: str, name: str) -> object:
    """The object the entry point `name` of `group` names (imported now, not before).

    Raises:
        InputError: no such entry point, or it cannot be imported (the message names the
            entry point and the installed distribution that declares it).
    """
    found = entry_points(group).get(name)
    if found is None:
        raise InputError(f"{group}: no entry point {name!r}")
    try:
        return found.load()
    except Exception as exc:  # a broken plug-in: one line naming it, not a traceback
        where = f" (from {found.dist.name})" if found.dist is not None else ""
        raise InputError(f"{group}: entry point {name} = {found.value!r}{where} cannot be "
                         f"loaded: {type(exc).__name__}: {exc}") from None
