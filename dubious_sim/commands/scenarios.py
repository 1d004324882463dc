"""`scenarios`: the shipped scenarios and their TOML text."""

from __future__ import annotations

from typing import TYPE_CHECKING

from dubious_sim.errors import InputError
from dubious_sim.world import scenario_file

if TYPE_CHECKING:  # the records only: the engines are imported when a job needs them
    pass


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
