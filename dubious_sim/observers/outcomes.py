"""Outcomes: what each observer ends up believing, against what the strategy promises it
(docs/method.md section 16).

Checked at each observer's last sight (the final belief of the metrics):

- a positive observer (M_o > 0) that sees the robot ends with G_R its most probable goal and
  P(G_R) >= `friend_confidence`;
- a negative observer (M_o < 0) under the decoy strategy ends with the decoy its most probable
  goal; under ambiguous with P(G_R) <= 1/n + `AMBIGUOUS_SLACK`; under auto either;
- an observer that never sees the robot meets its outcome, whatever its motive; one with
  motive 0 has none to meet.

The margin says how far a belief is from meeting its outcome, in probability: >= 0 where the
outcome is met (a tie for the most probable goal has margin 0 and is not met), < 0 where it is
not. One batch definition (`margins`) serves the planner's candidates and the reports.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from dubious_sim.observers import teams as teams_
from dubious_sim.observers.metrics import ObserverMetrics, PathMetrics
from dubious_sim.observers.scores import Evaluation
from dubious_sim.world.scenario import Scenario

AMBIGUOUS_SLACK = 0.1
"""An ambiguous adversary may end with P(G_R) up to 1/n plus this."""


@dataclass(frozen=True)
class Margins:
    """Outcome margins of paths per observer, leading shape (O, ...)."""

    margin: np.ndarray
    """How far each final belief is from meeting its outcome (>= 0 met), shape (O, ...);
    +inf where the observer never saw the robot or has motive 0."""
    met: np.ndarray
    """Whether the outcome holds, bool, shape (O, ...)."""

    @property
    def all_met(self) -> np.ndarray:
        """Every observer's outcome holds, bool, shape (...)."""
        return self.met.all(axis=0)

    @property
    def shortfall(self) -> np.ndarray:
        """Sum over observers of how far the unmet outcomes fall short, shape (...), >= 0; 0
        exactly where every outcome holds (a tie counts a tiny shortfall)."""
        short = np.where(self.met, 0.0, np.maximum(-self.margin, 1e-9))
        return short.sum(axis=0)


@dataclass(frozen=True)
class Outcome:
    """One observer's outcome on one path (plan.json `outcomes`)."""

    name: str
    """The observer's name."""
    required: str
    """What the strategy asks of its final belief, e.g. "G2 most probable, P(G2) >= 0.5"."""
    met: bool
    """Whether its final belief meets `required` (True when it never saw the robot)."""
    margin: float | None
    """How far the final belief is from meeting it (>= 0 met); None if never seen or
    nothing is required."""
    final_belief: dict[str, float] | None
    """Its belief per goal at its last sight; None if it never saw the robot."""

    def to_json(self) -> dict[str, Any]:
        """The observer's entry of `outcomes` (docs/formats.md section 3)."""
        return {"required": self.required, "met": self.met, "margin": self.margin,
                "final_belief": None if self.final_belief is None else dict(self.final_belief)}


def margins(scenario: Scenario, final_belief: np.ndarray, seen: np.ndarray, *,
            strategy: str | None = None) -> Margins:
    """The outcome margins of final beliefs.

    Args:
        scenario: goals, G_R, G_D, motives and `friend_confidence`.
        final_belief: each observer's belief at its last sight, shape (O, ..., n) (anything
            where `seen` is False).
        seen: whether the observer saw the robot at all, bool, shape (O, ...).
        strategy: the strategy whose promise is checked; default the scenario's.
    """
    strategy = scenario.strategy if strategy is None else strategy
    belief = np.asarray(final_belief, dtype=float)
    seen = np.asarray(seen, dtype=bool)
    n = belief.shape[-1]
    true = scenario.true_index
    p_true = belief[..., true]
    others = np.delete(belief, true, axis=-1).max(axis=-1)
    friend = np.minimum(p_true - others, p_true - scenario.friend_confidence)
    friend_met = (p_true > others) & (p_true >= scenario.friend_confidence)
    ambiguous = 1.0 / n + AMBIGUOUS_SLACK - p_true
    ambiguous_met = ambiguous >= 0.0
    decoy_index = scenario.decoy_index
    if decoy_index is None:
        decoy = np.full(p_true.shape, -np.inf)
        decoy_met = np.zeros(p_true.shape, dtype=bool)
    else:
        p_decoy = belief[..., decoy_index]
        rest = np.delete(belief, decoy_index, axis=-1).max(axis=-1)
        decoy, decoy_met = p_decoy - rest, p_decoy > rest
    if strategy == "decoy":
        enemy, enemy_met = decoy, decoy_met
    elif strategy == "ambiguous":
        enemy, enemy_met = ambiguous, ambiguous_met
    else:
        enemy, enemy_met = np.maximum(decoy, ambiguous), decoy_met | ambiguous_met
    motive = _motives(scenario, len(belief)).reshape((-1,) + (1,) * (seen.ndim - 1))
    margin = np.where(motive > 0, friend, enemy)
    met = np.where(motive > 0, friend_met, enemy_met)
    free = ~seen | (motive == 0)
    return Margins(margin=np.where(free, np.inf, margin), met=met | free)


def _motives(scenario: Scenario, rows: int) -> np.ndarray:
    """The motive each row of an outcome counts with: the observers', or with teams (rows
    O + T, docs/method.md section 18) each team's own and 0 for its members, who count
    through it (`teams.party_motives`)."""
    if scenario.teams and rows == len(scenario.observers) + len(scenario.teams):
        return teams_.party_motives(scenario)
    return scenario.motives


def evaluation_margins(scenario: Scenario, evaluation: Evaluation, *,
                       strategy: str | None = None) -> Margins:
    """`margins` of every path of an evaluation (shape (O, ...)), from the belief at each
    observer's last visible step, as the metrics report it."""
    last = evaluation.scores.last_visible_step  # (O, ...), -1 if never seen
    at = np.maximum(last, 0)[..., None, None]
    final = np.take_along_axis(evaluation.beliefs, at, axis=-2)[..., 0, :]
    return margins(scenario, final, last >= 0, strategy=strategy)


def requirement(scenario: Scenario, motive: float, *, strategy: str | None = None) -> str:
    """What an observer of `motive` must end believing, in words."""
    strategy = scenario.strategy if strategy is None else strategy
    true, decoy = scenario.true_goal, scenario.decoy_goal
    if motive > 0:
        return f"{true} most probable, P({true}) >= {scenario.friend_confidence:g}"
    if motive == 0:
        return "none"
    ambiguous = f"P({true}) <= {1.0 / len(scenario.goals) + AMBIGUOUS_SLACK:.3g}"
    if strategy == "ambiguous" or decoy is None:
        return ambiguous
    if strategy == "decoy":
        return f"{decoy} most probable"
    return f"{decoy} most probable or {ambiguous}"


def outcomes(scenario: Scenario, metrics: PathMetrics, *, strategy: str | None = None,
             teams: tuple[ObserverMetrics, ...] = ()) -> tuple[Outcome, ...]:
    """Each observer's outcome on one path, from the final beliefs of its metrics, then each
    team's (`teams`: `metrics.team_metrics`; a team's members then count through it).

    Args:
        scenario: the scenario the metrics scored.
        metrics: from `metrics.path_metrics`.
        strategy: the strategy whose promise is checked; default the scenario's.
        teams: the teams' metrics of the same path, in file order.
    """
    n = len(scenario.goals)
    parties = (*metrics.observers, *teams)
    final = np.array([[0.0] * n if o.final_belief is None
                      else [o.final_belief[g] for g in scenario.goal_names]
                      for o in parties]).reshape(len(parties), n)
    seen = np.array([o.final_belief is not None for o in parties], dtype=bool)
    found = margins(scenario, final, seen, strategy=strategy)
    motives = _motives(scenario, len(parties))
    return tuple(
        Outcome(name=o.name, required=requirement(scenario, float(motives[k]),
                                                  strategy=strategy),
                met=bool(found.met[k]),
                margin=None if not np.isfinite(found.margin[k]) else float(found.margin[k]),
                final_belief=None if o.final_belief is None else dict(o.final_belief))
        for k, o in enumerate(parties))


def outcomes_json(found: tuple[Outcome, ...]) -> dict[str, dict[str, Any]]:
    """{observer: {required, met, margin, final_belief}} as plan.json writes it."""
    return {o.name: o.to_json() for o in found}


def unmet(found: tuple[Outcome, ...]) -> list[Outcome]:
    """The outcomes that do not hold, in order."""
    return [o for o in found if not o.met]


def verdict(found: tuple[Outcome, ...]) -> str:
    """"outcomes met", or "outcomes NOT met (guard, ...)" for a one-line summary."""
    missed = unmet(found)
    if not missed:
        return "outcomes met"
    return "outcomes NOT met (" + ", ".join(o.name for o in missed) + ")"
