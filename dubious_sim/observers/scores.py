"""Legibility, illegibility, decoy, ambiguous, first correct step and the objective J (SPEC 3).

Batch-first: every score is computed for any leading axes (observers, paths) at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dubious_sim.observers.belief import beliefs, goal_max, goal_sum
from dubious_sim.observers.visibility import visibility
from dubious_sim.world.distances import goal_sq_distances
from dubious_sim.world.scenario import Scenario

FIRST_CORRECT_MARGIN = 0.05
"""first_correct_step needs b[G_R] to beat the runner-up by more than this (SPEC 3)."""


@dataclass(frozen=True)
class Scores:
    """Scores of paths for observers; every field has the same leading shape (...) (SPEC 3)."""

    visible_steps: np.ndarray
    """T_o, the number of visible waypoints, int, shape (...)."""
    legibility: np.ndarray
    """Weighted mean of b[G_R] over the visible steps, in [0, 1], shape (...)."""
    illegibility: np.ndarray
    """1 - legibility, shape (...)."""
    illeg_decoy: np.ndarray | None
    """Weighted mean of b[G_D], shape (...); None without a decoy goal."""
    illeg_ambiguous: np.ndarray
    """Weighted mean of 1 - (1/n) sum_{G != G_R} |b[G_R] - b[G]|, shape (...)."""
    first_correct_step: np.ndarray
    """First step whose argmax is G_R by a margin > 0.05; -1 if never, int, shape (...)."""


def visible_weights(visible: np.ndarray) -> np.ndarray:
    """w at each step: T_o - k at the k-th visible step, 0 where unseen (SPEC 3), shape (..., N)."""
    visible = np.asarray(visible, dtype=bool)
    rank = np.cumsum(visible, axis=-1) - 1  # k at visible steps
    total = visible.sum(axis=-1, keepdims=True)  # T_o
    return np.where(visible, total - rank, 0).astype(float)


def weighted_mean(values: np.ndarray, weights: np.ndarray, *, empty: float) -> np.ndarray:
    """sum w v / sum w over the last axis, `empty` where sum w = 0."""
    total = weights.sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (weights * values).sum(axis=-1) / total
    return np.where(total > 0, mean, empty)


def score(belief: np.ndarray, visible: np.ndarray, true_index: int,
          decoy_index: int | None) -> Scores:
    """Score beliefs over what each observer saw (SPEC 3).

    Args:
        belief: beliefs, shape (..., N, n), from `belief.beliefs`.
        visible: shape (..., N), bool.
        true_index: index of G_R.
        decoy_index: index of G_D, or None.
    """
    w = visible_weights(visible)
    b_true = belief[..., true_index]
    n_goals = belief.shape[-1]
    gap = goal_sum(np.abs(b_true[..., None] - belief))  # the G_R term is 0
    legibility = weighted_mean(b_true, w, empty=0.0)
    ambiguous = weighted_mean(1.0 - gap / n_goals, w, empty=1.0)
    decoy = None if decoy_index is None else weighted_mean(belief[..., decoy_index], w, empty=0.0)
    runner_up = goal_max(np.delete(belief, true_index, axis=-1))
    correct = b_true - runner_up > FIRST_CORRECT_MARGIN
    first = np.where(correct.any(axis=-1), np.argmax(correct, axis=-1), -1)
    return Scores(visible_steps=np.asarray(visible, dtype=bool).sum(axis=-1),
                  legibility=legibility, illegibility=1.0 - legibility, illeg_decoy=decoy,
                  illeg_ambiguous=ambiguous, first_correct_step=first)


def objective(motives: np.ndarray, legibility: np.ndarray) -> np.ndarray:
    """MMLO objective J (SPEC 3, paper eq. 1), higher is better.

    Args:
        motives: M_o, shape (O,).
        legibility: shape (O, ...).

    Returns:
        J, shape (...).
    """
    m = np.asarray(motives, dtype=float).reshape((-1,) + (1,) * (legibility.ndim - 1))
    return np.where(m >= 0, m * legibility, -m * (1.0 - legibility)).sum(axis=0)


@dataclass(frozen=True)
class Evaluation:
    """Everything SPEC 10 reports about paths in a scenario."""

    objective: np.ndarray
    """J per path, shape (...)."""
    scores: Scores
    """Per observer and path, leading shape (O, ...)."""
    beliefs: np.ndarray
    """Beliefs per observer and path, shape (O, ..., N, n)."""
    visible: np.ndarray
    """Visibility per observer and path, shape (O, ..., N), bool."""


def evaluate(scenario: Scenario, paths: np.ndarray) -> Evaluation:
    """Beliefs, scores and J of paths in a scenario.

    Args:
        scenario: the scenario (goals, observers, prior).
        paths: shape (..., N, 2), [m], e.g. (N, 2) or (K, N, 2).
    """
    paths = np.asarray(paths, dtype=float)
    visible = visibility(paths, scenario.observers)  # (O, ..., N)
    # Geodesic goal distances around obstacles (docs/method.md section 9); without them the
    # beliefs' own Euclidean arithmetic, so the paper's numbers keep their bits.
    sq = goal_sq_distances(scenario, paths) if scenario.obstacles else None
    belief = beliefs(paths, visible, scenario.goal_positions, scenario.log_prior,
                     sq_distances=sq)
    scores = score(belief, visible, scenario.true_index, scenario.decoy_index)
    motives = np.array([o.motive for o in scenario.observers])
    return Evaluation(objective=objective(motives, scores.legibility), scores=scores,
                      beliefs=belief, visible=visible)
