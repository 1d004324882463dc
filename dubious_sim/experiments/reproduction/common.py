"""What every group of `reproduce` shares: the records of an experiment and a claim, the table
cells and the markdown of a group of claims."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from dubious_sim import outputs
from dubious_sim.observers import scores
from dubious_sim.planning.planner import Plan
from dubious_sim.world.scenario import Scenario

MARK = "▼"
"""Marks a plan whose objective is below the straight (shortest) path's or a baseline's."""


@dataclass(frozen=True)
class Experiment:
    """One scenario with its DUBIOUS plan and baselines, all scored on its observers."""

    scenario: Scenario
    """The scenario as planned."""
    plans: dict[str, Plan]
    """Path label -> plan (labels of `LABELS` that are defined for the scenario)."""
    evaluations: dict[str, scores.Evaluation]
    """Path label -> scores on the scenario's own observers."""

    def value(self, label: str, observer: str, field: str) -> float:
        """One score of one path for one observer."""
        o = [obs.name for obs in self.scenario.observers].index(observer)
        data = getattr(self.evaluations[label].scores, field)
        return float(data[o])


@dataclass(frozen=True)
class Claim:
    """A relation the paper claims (docs/method.md section 13) and whether our reproduction shows
    it."""

    figure: str
    """Which figure it is about."""
    text: str
    """The relation, in words."""
    holds: bool
    """Whether it holds here."""
    detail: str
    """The numbers behind it."""


Add = Callable[[str, str, bool, str], None]

def fmt(values: dict[str, float]) -> str:
    return ", ".join(f"{k} {v:.3f}" for k, v in values.items())


def path_cell(row: dict) -> str:
    """A path's label, marked when it is below the straight path or a baseline."""
    return f"{row['path']} {MARK} (below {', '.join(row['below'])})" if row["below"] \
        else row["path"]


def cell(value: float | None) -> str:
    return "---" if value is None else f"{value:.3f}"


def below(e: Experiment) -> tuple[str, ...]:
    """The paths whose objective (the one the scenario's strategy names) is higher than the
    DUBIOUS plan's: the straight (shortest) path and the baselines, in table order."""
    others = {k: ev for k, ev in e.evaluations.items() if k != "dubious"}
    return outputs.compare(e.scenario, e.evaluations["dubious"], others).below


def claims_markdown(heading: str, found: list[Claim], *, where: str | None) -> list[str]:
    """table.md's lines of a group of claims: a heading with how many hold, then a table of
    each claim, whether it holds and its numbers; `where` heads a first column of each
    claim's `figure` (None: no such column)."""
    held = sum(c.holds for c in found)
    first = [] if where is None else [where]
    lines = ["", f"## {heading}: {held} of {len(found)} hold", "",
             "| " + " | ".join([*first, "claim", "holds", "numbers"]) + " |",
             "|" + "---|" * (len(first) + 3)]
    for c in found:
        cells = ([] if where is None else [c.figure]) + [
            c.text, "yes" if c.holds else "**no**", c.detail]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def unmet_cell(unmet: tuple[str, ...] | list[str]) -> str:
    """An outcome cell: "met", or "NOT: " and the observers whose outcome fails."""
    return "met" if not unmet else "NOT: " + ", ".join(unmet)
