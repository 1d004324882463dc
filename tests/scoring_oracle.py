"""The numpy implementation of beliefs and scores that the compiled path replaced, kept as a
test oracle only (the package does not import it): the compiled kernels must give its numbers
bit for bit on the paper's setups, and to 1e-12 everywhere.
"""

from __future__ import annotations

import functools

import numpy as np


def remaining_steps(n_waypoints: int) -> np.ndarray:
    return np.maximum(n_waypoints - 1 - np.arange(n_waypoints), 1).astype(float)


def beliefs(points: np.ndarray, visible: np.ndarray, goals: np.ndarray, log_prior: np.ndarray,
            *, remaining: np.ndarray | None = None) -> np.ndarray:
    """Beliefs, shape (..., N, n), broadcasting points (..., N, 2) against visible (..., N)."""
    points = np.asarray(points, dtype=float)
    visible = np.asarray(visible, dtype=bool)
    n_steps = visible.shape[-1]
    if remaining is None:
        remaining = remaining_steps(n_steps)
    dx = points[..., :, 0, None] - goals[:, 0]
    dy = points[..., :, 1, None] - goals[:, 1]
    costs = np.moveaxis((dx * dx + dy * dy) / (2.0 * remaining[:, None]), -1, 0)
    path_shape = costs.shape[1:-1]
    flat = costs.reshape(len(goals), -1)
    shape = np.broadcast_shapes((*path_shape, n_steps), visible.shape)
    visible = np.broadcast_to(visible, shape)
    path_rows = (np.arange(int(np.prod(path_shape))) * n_steps).reshape(path_shape)
    rows = np.broadcast_to(path_rows, shape[:-1])[..., None]
    latest = np.maximum.accumulate(np.where(visible, np.arange(n_steps), -1), axis=-1)
    at_first = rows + np.argmax(visible, axis=-1)[..., None]
    at_latest = rows + np.maximum(latest, 0)
    logits = [flat[i].take(at_first) - flat[i].take(at_latest) + log_prior[i]
              for i in range(len(goals))]
    peak = functools.reduce(np.maximum, logits)
    weights = [np.exp(logit - peak) for logit in logits]
    out = np.stack(weights, axis=-1)
    out /= functools.reduce(np.add, weights)[..., None]
    out[latest < 0] = 0.0
    return out


def goal_sum(values: np.ndarray) -> np.ndarray:
    out = values[..., 0].copy()
    for i in range(1, values.shape[-1]):
        out += values[..., i]
    return out


def goal_max(values: np.ndarray) -> np.ndarray:
    out = values[..., 0].copy()
    for i in range(1, values.shape[-1]):
        np.maximum(out, values[..., i], out=out)
    return out


def weighted_mean(values: np.ndarray, weights: np.ndarray, *, empty: float) -> np.ndarray:
    total = weights.sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (weights * values).sum(axis=-1) / total
    return np.where(total > 0, mean, empty)


def score(belief: np.ndarray, visible: np.ndarray, true_index: int,
          decoy_index: int | None) -> dict[str, np.ndarray | None]:
    """legibility, illeg_decoy, illeg_ambiguous, first_correct_step, visible_steps."""
    visible = np.asarray(visible, dtype=bool)
    rank = np.cumsum(visible, axis=-1) - 1
    w = np.where(visible, visible.sum(axis=-1, keepdims=True) - rank, 0).astype(float)
    b_true = belief[..., true_index]
    gap = goal_sum(np.abs(b_true[..., None] - belief))
    runner_up = goal_max(np.delete(belief, true_index, axis=-1))
    correct = b_true - runner_up > 0.05
    return {
        "visible_steps": visible.sum(axis=-1),
        "legibility": weighted_mean(b_true, w, empty=0.0),
        "illeg_decoy": None if decoy_index is None else
        weighted_mean(belief[..., decoy_index], w, empty=0.0),
        "illeg_ambiguous": weighted_mean(1.0 - gap / belief.shape[-1], w, empty=1.0),
        "first_correct_step": np.where(correct.any(axis=-1), np.argmax(correct, axis=-1), -1),
    }


def objective(motives: np.ndarray, legibility: np.ndarray) -> np.ndarray:
    m = np.asarray(motives, dtype=float).reshape((-1,) + (1,) * (legibility.ndim - 1))
    return np.where(m >= 0, m * legibility, -m * (1.0 - legibility)).sum(axis=0)
