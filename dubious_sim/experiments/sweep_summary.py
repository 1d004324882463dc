"""A sweep's results: the rows of results.csv, the statistics of summary.md (docs/formats.md
section 8, docs/method.md section 14).

Rows come from job records alone and are sorted by job, so the same jobs give the same
results.csv (the `elapsed_s` column aside) whatever ran them and in whatever order they
finished. The statistics compare each configuration (the grid's overrides but the seed) with
the straight line and with DUBIOUS job by job, on the same scenario and seed: win rates, the
mean gain with a bootstrap confidence interval, and a sign test.
"""

from __future__ import annotations

import csv
import io
import math
import statistics
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

TIE = 1e-9
"""Objectives closer than this count as a tie."""
CONFIDENCE = 0.95
"""Level of the confidence intervals."""
BOOTSTRAP_SEED = 0
"""Seed of the bootstrap's generator: the same results give the same intervals."""
BOOTSTRAP_DRAWS = 10_000
"""Bootstrap resamples, fewer for very large sweeps (at most 2e7 values drawn)."""

OBSERVER_FIELDS = ("name", "motive", "visible_steps", "legibility", "illeg_decoy",
                   "illeg_ambiguous", "first_correct_step", "final_true", "final_decoy",
                   "final_entropy", "truthful_fraction", "last_deceptive_step")
"""Per-observer columns, `obs<k>_<field>` (final_true / final_decoy: the final belief in the
true and the decoy goal)."""
EXECUTED_COLUMNS = ("executed_objective", "executed_J", "executed_J_decoy",
                    "executed_J_ambiguous", "duration_s", "max_error_m", "contacts",
                    "min_clearance_m")
"""Columns of a sweep that simulates."""


def configuration(record: dict[str, Any], varying: Sequence[str] | None = None) -> str:
    """A record's configuration: its overrides but the seed, e.g. "method=direct"; only the
    keys in `varying` (those with more than one value in the sweep) when given."""
    parts = [f"{k}={_text(v)}" for k, v in record["overrides"].items()
             if k != "seed" and (varying is None or k in varying)]
    return ", ".join(parts) if parts else "all jobs"


def varying_keys(records: Sequence[dict[str, Any]]) -> list[str]:
    """The override keys that take more than one value over the records."""
    keys = list(dict.fromkeys(k for r in records for k in r["overrides"]))
    return [k for k in keys
            if len({_text(r["overrides"].get(k)) for r in records}) > 1]


def columns(records: Sequence[dict[str, Any]]) -> list[str]:
    """results.csv's header: fixed columns, the executed ones when any job simulated, one
    group per observer (as many as the scenario with the most), elapsed_s last."""
    observers = max((len(r["metrics"]["observers"]) for r in records if r["metrics"]),
                    default=0)
    return header(any(r["simulate"] for r in records), observers)


def header(simulated: bool, observers: int) -> list[str]:
    """results.csv's header for a sweep that simulates or not, with this many observer
    groups (`columns` of its records)."""
    head = ["job", "scenario", "source", "overrides", "method", "strategy", "seed",
            "iterations", "status", "error", "strategy_used", "decoy_goal", "objective",
            "straight_objective", "J", "J_decoy", "J_ambiguous", "length_ratio",
            "extra_length_m"]
    if simulated:
        head += list(EXECUTED_COLUMNS)
    head += [f"obs{k}_{f}" for k in range(observers) for f in OBSERVER_FIELDS]
    return [*head, "elapsed_s"]


def row(record: dict[str, Any]) -> dict[str, Any]:
    """One record's values by column name (missing columns are empty)."""
    m = record["metrics"] or {}
    objectives = m.get("objectives", {})
    out: dict[str, Any] = {
        "job": record["id"], "scenario": record["scenario"], "source": record["source"],
        "overrides": " ".join(f"{k}={_text(v)}" for k, v in record["overrides"].items()),
        "method": record["method"], "strategy": record["strategy"], "seed": record["seed"],
        "iterations": record["settings"]["iterations"], "status": record["status"],
        "error": record["error"], "strategy_used": record["strategy_used"],
        "decoy_goal": record["decoy_goal"], "objective": record["objective"],
        "straight_objective": record["straight_objective"], "J": objectives.get("J"),
        "J_decoy": objectives.get("J_decoy"), "J_ambiguous": objectives.get("J_ambiguous"),
        "length_ratio": m.get("length_ratio"), "extra_length_m": m.get("extra_length_m"),
        "elapsed_s": record["elapsed_s"]}
    executed = record["executed"]
    if executed is not None:
        out.update({"executed_objective": executed["objective"],
                    **{f"executed_{k}": v for k, v in executed["objectives"].items()},
                    **{k: executed[k] for k in EXECUTED_COLUMNS[4:]}})
    for k, o in enumerate(m.get("observers", [])):
        final = o["final_belief"] or {}
        values = {**o, "final_true": final.get(record["true_goal"]),
                  "final_decoy": final.get(record["decoy_goal"])}
        out.update({f"obs{k}_{f}": values[f] for f in OBSERVER_FIELDS})
    return out


def results_csv(records: Sequence[dict[str, Any]]) -> str:
    """results.csv: one row per record, in the order given (the sweep's job order); floats
    in full precision (repr), None as an empty field."""
    return "".join(csv_lines(columns(records), records))


def csv_lines(head: Sequence[str], records: Iterable[dict[str, Any]]) -> Iterator[str]:
    """results.csv line by line under `head`, each record read as it comes (a sweep's
    records are streamed from its folder, never all held at once)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(head)
    yield buffer.getvalue()
    for record in records:
        buffer.seek(0)
        buffer.truncate()
        values = row(record)
        writer.writerow([_cell(values.get(c)) for c in head])
        yield buffer.getvalue()


def brief(record: dict[str, Any]) -> dict[str, Any]:
    """What the summary's statistics read of a record (`groups`, `summary_markdown`): the
    record without its waypoints, observers and settings, so that the summary of a large
    sweep holds a few hundred bytes per job."""
    m, executed = record["metrics"], record["executed"]
    return {"source": record["source"], "overrides": record["overrides"],
            "method": record["method"], "status": record["status"],
            "objective": record["objective"], "straight_objective": record["straight_objective"],
            "simulate": record["simulate"],
            "metrics": None if m is None else {"length_ratio": m["length_ratio"]},
            "executed": None if executed is None else {"objective": executed["objective"]}}


@dataclass(frozen=True)
class Comparison:
    """A configuration against a reference path, job by job (paired)."""

    pairs: int
    """Jobs with both objectives."""
    wins: int
    """Jobs whose objective beats the reference's by more than `TIE`."""
    ties: int
    """Jobs within `TIE` of the reference."""
    losses: int
    """Jobs below the reference by more than `TIE`."""
    mean_gain: float
    """Mean of objective - reference."""
    low: float
    """Lower end of the bootstrap interval of `mean_gain` (`CONFIDENCE`)."""
    high: float
    """Upper end of that interval."""
    p_value: float
    """Two-sided sign test over the jobs that differ (1 when none does)."""

    @property
    def win_rate(self) -> float:
        """wins / pairs."""
        return self.wins / self.pairs


@dataclass(frozen=True)
class Group:
    """The statistics of one configuration."""

    label: str
    """The configuration, e.g. "method=direct"."""
    jobs: int
    """Jobs in it."""
    failed: int
    """Jobs that failed (their record says why)."""
    objectives: np.ndarray
    """Objective of each successful job, shape (jobs - failed,)."""
    executed: np.ndarray | None
    """Executed objective of each simulated successful job; None when not simulated."""
    length_ratios: np.ndarray
    """L / L_0 of each successful job."""
    gains: np.ndarray
    """Objective minus the straight line's, per successful job."""
    straight: Comparison | None
    """Against the straight (or shortest) path of the same scenario; None without jobs."""
    dubious: Comparison | None
    """Against DUBIOUS with the same scenario, seed and other settings; None for DUBIOUS
    itself or when the grid has no such job."""
    dubious_executed: Comparison | None
    """The same, by the executed objectives; None also when the sweep did not simulate."""


def groups(records: Sequence[dict[str, Any]]) -> list[Group]:
    """One `Group` per configuration (the overrides that vary, but the seed), in order of
    first appearance."""
    varying = varying_keys(records)
    labels = list(dict.fromkeys(configuration(r, varying) for r in records))
    partners = {_partner_key(r): r for r in records if r["method"] == "dubious" and _ok(r)}
    out = []
    for label in labels:
        members = [r for r in records if configuration(r, varying) == label]
        ok = [r for r in members if _ok(r)]
        objective = np.array([r["objective"] for r in ok], dtype=float)
        straight = np.array([r["straight_objective"] for r in ok], dtype=float)
        simulated = [r for r in ok if r["executed"] is not None]
        executed = (np.array([r["executed"]["objective"] for r in simulated], dtype=float)
                    if simulated else None)
        paired = [(r, partners[_partner_key(r)]) for r in ok
                  if r["method"] != "dubious" and _partner_key(r) in partners]
        pairs = [(r["objective"], d["objective"]) for r, d in paired]
        executed_pairs = [(r["executed"]["objective"], d["executed"]["objective"])
                          for r, d in paired if r["executed"] and d["executed"]]
        out.append(Group(
            label=label, jobs=len(members), failed=len(members) - len(ok),
            objectives=objective, executed=executed,
            length_ratios=np.array([r["metrics"]["length_ratio"] for r in ok], dtype=float),
            gains=objective - straight,
            straight=compare(objective, straight) if ok else None,
            dubious=_paired(pairs), dubious_executed=_paired(executed_pairs)))
    return out


def _paired(pairs: list[tuple[float, float]]) -> Comparison | None:
    if not pairs:
        return None
    values, reference = np.array(pairs, dtype=float).T
    return compare(values, reference)


def _ok(record: dict[str, Any]) -> bool:
    """A job that ran to the end: a failed one (say, planned but past the simulation cap)
    counts in no statistic."""
    return record["status"] == "ok" and record["objective"] is not None


def _partner_key(record: dict[str, Any]) -> tuple[Any, ...]:
    """What a job shares with its DUBIOUS partner: scenario and overrides but the method."""
    rest = tuple(sorted((k, v) for k, v in record["overrides"].items() if k != "method"))
    return (record["source"], rest)


def compare(values: np.ndarray, reference: np.ndarray) -> Comparison:
    """`values` against `reference`, paired (same length, one entry per job)."""
    gain = np.asarray(values, dtype=float) - np.asarray(reference, dtype=float)
    wins, losses = int((gain > TIE).sum()), int((gain < -TIE).sum())
    low, high = bootstrap_interval(gain)
    return Comparison(pairs=len(gain), wins=wins, ties=len(gain) - wins - losses, losses=losses,
                      mean_gain=float(gain.mean()), low=low, high=high,
                      p_value=sign_test(wins, losses))


def bootstrap_interval(values: np.ndarray) -> tuple[float, float]:
    """The percentile bootstrap interval of the mean at `CONFIDENCE`, from
    default_rng(`BOOTSTRAP_SEED`) (so it is the same for the same values)."""
    values = np.asarray(values, dtype=float)
    if len(values) < 2:
        mean = float(values.mean()) if len(values) else math.nan
        return mean, mean
    draws = max(1000, min(BOOTSTRAP_DRAWS, 20_000_000 // len(values)))
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    means = values[rng.integers(len(values), size=(draws, len(values)))].mean(axis=1)
    tail = (1.0 - CONFIDENCE) / 2
    low, high = np.quantile(means, [tail, 1.0 - tail])
    return float(low), float(high)


def sign_test(wins: int, losses: int) -> float:
    """Two-sided exact sign test: P(a split at least this uneven | wins and losses equally
    likely), over the `wins + losses` jobs that differ; 1 when none does."""
    n, k = wins + losses, min(wins, losses)
    if n == 0:
        return 1.0
    log_half = n * math.log(0.5)
    tail = sum(math.exp(math.lgamma(n + 1) - math.lgamma(i + 1) - math.lgamma(n - i + 1)
                        + log_half) for i in range(k + 1))
    return min(1.0, 2.0 * tail)


def summary_markdown(records: Sequence[dict[str, Any]], *, title: str) -> str:
    """summary.md: per configuration the objective's mean and median, then each against the
    straight line and against DUBIOUS (docs/formats.md section 8)."""
    found = groups(records)
    scenarios = len({r["source"] for r in records})
    failed = sum(g.failed for g in found)
    simulated = any(g.executed is not None for g in found)
    lines = [f"# {escaped(title)}", "",
             f"{_count(len(records), 'job')} over {_count(scenarios, 'scenario')}, {failed} "
             "failed. The objective "
             "is each plan's own, by its strategy (decoy: J_decoy, ambiguous: J_ambiguous, "
             "auto: J; docs/method.md section 4), higher is better, scored on the planned "
             "waypoints" + ("; executed: on the simulated trajectory" if simulated else "")
             + ". Beats / ties / loses count jobs against the other path on the same scenario "
             f"(and seed), ties within {TIE:g}; the gain is the mean difference with a "
             f"{CONFIDENCE:.0%} bootstrap interval; p is the two-sided sign test over the "
             "jobs that differ.", "",
             "## Objective per configuration", ""]
    head = "| configuration | jobs | failed | mean | median | mean length ratio |"
    if simulated:
        head += " mean executed | median executed |"
    lines += [head, "|" + "---|" * (head.count("|") - 1)]
    for g in found:
        cells = [escaped(g.label), str(g.jobs), str(g.failed), _mean(g.objectives),
                 _median(g.objectives), _mean(g.length_ratios)]
        if simulated:
            cells += [_mean(g.executed), _median(g.executed)]
        lines.append("| " + " | ".join(cells) + " |")
    for title_, attribute, note in (
            ("Against the straight line", "straight",
             "the straight line S -> G_R (the shortest path around obstacles), scored by the "
             "same objective"),
            ("Against DUBIOUS", "dubious",
             "DUBIOUS on the same scenario with the same seed and other settings"),
            *([("Against DUBIOUS, as executed", "dubious_executed",
                "DUBIOUS as above, both by the executed objective (the simulated trajectory "
                "scored as observers see it, docs/method.md section 11)")] if simulated
              else [])):
        rows = [(g.label, getattr(g, attribute)) for g in found
                if getattr(g, attribute) is not None]
        lines += ["", f"## {title_}", "", f"Each job against {note}.", ""]
        if not rows:
            lines.append("No such pairs in this sweep (the grid has no `method = "
                         "[\"dubious\", ...]` to pair with)." if attribute != "straight"
                         else "No successful jobs.")
            continue
        lines += ["| configuration | pairs | beats | ties | loses | win rate | mean gain "
                  f"[{CONFIDENCE:.0%} interval] | sign test p |",
                  "|---|---|---|---|---|---|---|---|"]
        for label, c in rows:
            lines.append(f"| {escaped(label)} | {c.pairs} | {c.wins} | {c.ties} | {c.losses} | "
                         f"{c.win_rate:.0%} | {c.mean_gain:+.3f} [{c.low:+.3f}, "
                         f"{c.high:+.3f}] | {_p(c.p_value)} |")
    return "\n".join(lines) + "\n"


def escaped(text: str) -> str:
    """Text for one line of Markdown: control characters (a newline, an escape sequence) as
    Python escapes, never raw; a table's "|" escaped."""
    shown = "".join(c if c.isprintable() or c == "\u200d" else repr(c)[1:-1] for c in text)
    return shown.replace("|", "\\|")


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _mean(values: np.ndarray | None) -> str:
    return "-" if values is None or not len(values) else f"{float(np.mean(values)):.3f}"


def _median(values: np.ndarray | None) -> str:
    return ("-" if values is None or not len(values)
            else f"{statistics.median(values.tolist()):.3f}")


def _p(p: float) -> str:
    return f"{p:.2g}" if p >= 1e-4 else "< 1e-4"


def _text(value: Any) -> str:
    return repr(value) if isinstance(value, float) else str(value)


def _cell(value: Any) -> str:
    """A CSV field: floats in full precision, None empty, booleans as true / false."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)
