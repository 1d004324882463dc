"""The files of an episodes folder (docs/formats.md, "Episodes folder"): episodes.csv,
summary.md; accuracy.png is drawn by `review.figures.accuracy_figure`."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path

from dubious_sim.experiments.episodes import Outcome

COLUMNS = ("episode", "true_goal", "plan", "guess", "p_true", "correct")
"""episodes.csv's columns; "policy" comes first when the folder holds several policies."""
LAST = 10
"""summary.md reports the accuracy over the last this many episodes too."""


def csv_text(outcomes: Sequence[Outcome]) -> str:
    """episodes.csv: one row per episode (per policy, in the order given)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    several = len(outcomes) > 1
    writer.writerow((("policy",) if several else ()) + COLUMNS)
    for o in outcomes:
        for e in o.episodes:
            row = (e.episode, e.true_goal, e.plan, e.guess, f"{e.p_true:.6f}", e.correct)
            writer.writerow(((o.policy,) if several else ()) + row)
    return buffer.getvalue()


def last_accuracy(o: Outcome, last: int = LAST) -> float:
    """Accuracy over the last `last` episodes (all of them if fewer)."""
    return float(o.correct[-last:].mean())


def summary_text(scenario: str, observer: str, seed: int, outcomes: Sequence[Outcome]) -> str:
    """summary.md: per policy its episodes, accuracy over all and the last `LAST`, the game's
    value for "mixed", and the plans' probabilities."""
    lines = [f"# Episodes: {scenario}", "",
             f"Observer: {observer} (docs/method.md section 19); seed {seed}.", "",
             f"| policy | episodes | accuracy | accuracy (last {LAST}) | game value |",
             "|---|---|---|---|---|"]
    for o in outcomes:
        value = "" if o.value is None else f"{o.value:.4f}"
        lines.append(f"| {o.policy} | {len(o.episodes)} | {o.correct.mean():.3f} | "
                     f"{last_accuracy(o):.3f} | {value} |")
    for o in outcomes:
        lines += ["", f"## {o.policy}: P(plan | true goal)", ""]
        lines += [f"- {label}: {p:.4f}" for label, p in o.mixture.items()]
    return "\n".join(lines) + "\n"


def write(folder: Path, scenario: str, observer: str, seed: int,
          outcomes: Sequence[Outcome], figure: bytes) -> None:
    """episodes.csv, summary.md and accuracy.png into `folder`."""
    (folder / "episodes.csv").write_text(csv_text(outcomes), encoding="utf-8")
    (folder / "summary.md").write_text(summary_text(scenario, observer, seed, outcomes),
                                       encoding="utf-8")
    (folder / "accuracy.png").write_bytes(figure)
