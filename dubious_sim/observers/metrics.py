"""One path's metrics as typed records, for the metrics JSON (docs/method.md section 4,
docs/formats.md section 2).

`path_metrics` picks one path out of a batch `Evaluation` and turns the "never seen" markers
(-1, NaN) into None; `to_json()` gives the mapping the metrics JSON writes, its keys named as
the format names them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dubious_sim.observers.scores import Evaluation
from dubious_sim.observers.uncertain_views import MC_DELTA
from dubious_sim.world.scenario import Scenario


@dataclass(frozen=True)
class ObserverMetrics:
    """What one observer made of one path (docs/method.md section 4)."""

    name: str
    """The observer's name."""
    motive: float
    """M_o in [-1, 1]."""
    model: str
    """The observer model it was scored under, "NAME:k=v,..." (docs/method.md section 15)."""
    visible_steps: int
    """T_o, the number of waypoints it saw."""
    legibility: float
    """Weighted mean of b[G_R] over the visible steps, in [0, 1]."""
    illegibility: float
    """1 - legibility."""
    illeg_decoy: float | None
    """Weighted mean of b[G_D]; None without a decoy goal."""
    illeg_ambiguous: float
    """Weighted mean of 1 - (1/n) sum_{G != G_R} |b[G_R] - b[G]|."""
    first_correct_step: int | None
    """First step at which G_R leads every other goal by more than 0.05; None if never."""
    final_belief: dict[str, float] | None
    """Belief per goal name at the last visible step (it holds afterwards); None if never
    seen."""
    final_entropy: float | None
    """Entropy of `final_belief`, [bits]: 0 when certain, log2(n) when uniform; None if never
    seen."""
    truthful_fraction: float | None
    """Share of the visible steps at which G_R is the unique most probable goal, in [0, 1];
    None if never seen."""
    last_deceptive_step: int | None
    """Masters and Sardina's last deceptive point (LDP): the smallest visible step after which
    every visible step is truthful; None if never seen or if the last visible step is not
    truthful."""

    def to_json(self) -> dict[str, Any]:
        """The observer's entry of the metrics JSON."""
        return {
            "name": self.name,
            "motive": self.motive,
            "model": self.model,
            "visible_steps": self.visible_steps,
            "legibility": self.legibility,
            "illegibility": self.illegibility,
            "illeg_decoy": self.illeg_decoy,
            "illeg_ambiguous": self.illeg_ambiguous,
            "first_correct_step": self.first_correct_step,
            "final_belief": None if self.final_belief is None else dict(self.final_belief),
            "final_entropy": self.final_entropy,
            "truthful_fraction": self.truthful_fraction,
            "last_deceptive_step": self.last_deceptive_step,
        }


@dataclass(frozen=True)
class PathMetrics:
    """One path's objectives, efficiency and per-observer metrics (docs/method.md
    section 4)."""

    objective: float
    """J, paper eq. 6."""
    J: float
    """J (the same as `objective`)."""
    J_decoy: float | None
    """Negative observers counted by illeg_decoy; None when one has no decoy goal."""
    J_ambiguous: float
    """Negative observers counted by illeg_ambiguous."""
    length_m: float
    """Polyline length L, [m]."""
    length_ratio: float
    """L / L_0, L_0 the length of the shortest path S -> G_R (the straight line's without
    obstacles)."""
    extra_length_m: float
    """L - L_0, [m]."""
    observers: tuple[ObserverMetrics, ...]
    """Per observer, in the scenario's order."""
    uncertain_views: dict[str, Any] | None = None
    """With uncertain views (some edge_m > 0): how the expected scores were made (the
    metrics JSON's `uncertain_views`, docs/formats.md section 2); None otherwise."""

    def to_json(self) -> dict[str, Any]:
        """The path's part of the metrics JSON (the beliefs are the caller's to add)."""
        return {
            "objective": self.objective,
            "objectives": {"J": self.J, "J_decoy": self.J_decoy,
                           "J_ambiguous": self.J_ambiguous},
            "length_ratio": self.length_ratio,
            "extra_length_m": self.extra_length_m,
            "observers": [o.to_json() for o in self.observers],
            **({} if self.uncertain_views is None else {"uncertain_views": self.uncertain_views}),
        }


def path_metrics(scenario: Scenario, evaluation: Evaluation,
                 index: tuple[int, ...] = ()) -> PathMetrics:
    """The metrics of one path of an evaluation.

    Args:
        scenario: the scenario the evaluation scored (names, motives, goals).
        evaluation: from `scores.evaluate`.
        index: which path, when `evaluation` holds a batch (e.g. (k,)).
    """
    observers = tuple(_party_metrics(scenario, evaluation, (o, *index), obs.name, obs.motive,
                                     evaluation.models[o])
                      for o, obs in enumerate(scenario.observers))
    found = evaluation.objectives
    length = float(evaluation.length[index])
    return PathMetrics(
        objective=float(found.J[index]), J=float(found.J[index]),
        J_decoy=None if found.J_decoy is None else float(found.J_decoy[index]),
        J_ambiguous=float(found.J_ambiguous[index]), length_m=length,
        length_ratio=length / evaluation.reference_length,
        extra_length_m=length - evaluation.reference_length, observers=observers,
        uncertain_views=uncertain_json(scenario, evaluation, index))


def uncertain_json(scenario: Scenario, evaluation: Evaluation, index: tuple[int, ...] = ()
                   ) -> dict[str, Any] | None:
    """The `uncertain_views` block of one path (docs/formats.md section 2): which fields are
    expectations, the Monte Carlo draws and bound, and per observer (then team) its edge_m,
    how its expectation was made, the probability it sees nothing and its expected number of
    visible steps; None with certain views."""
    u = evaluation.uncertain
    if u is None:
        return None
    parties = [(o.name, o.edge_m) for o in scenario.observers]
    parties += [(t.name, None) for t in scenario.teams]
    return {
        "expected": list(EXPECTED_FIELDS),
        "draws": u.draws, "bound": u.bound,
        "confidence": None if u.draws == 0 else 1.0 - MC_DELTA,
        "observers": [{"name": name, "edge_m": edge, "method": u.method[k],
                       "p_unseen": float(u.p_unseen[(k, *index)]),
                       "expected_visible_steps": float(u.expected_visible_steps[(k, *index)])}
                      for k, (name, edge) in enumerate(parties)],
    }


EXPECTED_FIELDS = ("objective", "objectives", "legibility", "illegibility", "illeg_decoy",
                   "illeg_ambiguous")
"""The fields of the metrics JSON that are expectations over the draws with uncertain views
(per observer for the last four); the rest describe the certain view."""


def team_metrics(scenario: Scenario, evaluation: Evaluation,
                 index: tuple[int, ...] = ()) -> tuple[ObserverMetrics, ...]:
    """What each team made of one path (docs/method.md section 18): its rows after the
    observers' in `evaluation`; `model` names the pool, e.g. "pool:log_linear"."""
    n_obs = len(scenario.observers)
    return tuple(_party_metrics(scenario, evaluation, (n_obs + k, *index), team.name,
                                team.motive, f"pool:{team.rule}")
                 for k, team in enumerate(scenario.teams))


def _party_metrics(scenario: Scenario, evaluation: Evaluation, at: tuple[int, ...], name: str,
                   motive: float, model: str) -> ObserverMetrics:
    """One observer's (or team's, by its row) metrics of one path; `at` = (row, *index)."""
    s = evaluation.scores
    last = int(s.last_visible_step[at])
    final = None if last < 0 else {
        goal: float(p) for goal, p in zip(scenario.goal_names,
                                          evaluation.beliefs[(*at, last)], strict=True)}
    return ObserverMetrics(
        name=name, motive=motive, model=model, visible_steps=int(s.visible_steps[at]),
        legibility=float(s.legibility[at]), illegibility=float(s.illegibility[at]),
        illeg_decoy=None if s.illeg_decoy is None else float(s.illeg_decoy[at]),
        illeg_ambiguous=float(s.illeg_ambiguous[at]),
        first_correct_step=_step(s.first_correct_step[at]), final_belief=final,
        final_entropy=_fraction(s.final_entropy[at]),
        truthful_fraction=_fraction(s.truthful_fraction[at]),
        last_deceptive_step=_step(s.last_deceptive_step[at]))


def _step(value: np.integer) -> int | None:
    return None if value < 0 else int(value)


def _fraction(value: np.floating) -> float | None:
    return None if math.isnan(value) else float(value)
