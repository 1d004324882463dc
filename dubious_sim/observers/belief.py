"""What each observer infers from what it saw: Dragan's goal belief on the visible portion (SPEC 2).

numpy only, batch-first: any leading axes (observers, rollouts) broadcast; no Python loop over
paths or waypoints. Log-space arithmetic: no NaN or overflow for any finite input within the
scenario caps.
"""

from __future__ import annotations

import functools

import numpy as np


def goal_max(values: np.ndarray) -> np.ndarray:
    """Max over the (short) last axis, shape (...): a loop over the few goals, which numpy
    runs several times faster than a reduction along a contiguous axis of length 3."""
    out = values[..., 0].copy()
    for i in range(1, values.shape[-1]):
        np.maximum(out, values[..., i], out=out)
    return out


def goal_sum(values: np.ndarray) -> np.ndarray:
    """Sum over the (short) last axis, shape (...); see `goal_max`."""
    out = values[..., 0].copy()
    for i in range(1, values.shape[-1]):
        out += values[..., i]
    return out


def remaining_steps(n_waypoints: int) -> np.ndarray:
    """r_j = max(N - 1 - j, 1), the steps left at waypoint j (SPEC 2), shape (N,)."""
    return np.maximum(n_waypoints - 1 - np.arange(n_waypoints), 1).astype(float)


def optimal_costs(points: np.ndarray, goals: np.ndarray, remaining: np.ndarray) -> np.ndarray:
    """C*_G(j) = ||q_j - G||^2 / (2 r_j): cost of the straight line to each goal (SPEC 2).

    Args:
        points: waypoints, shape (..., N, 2), [m].
        goals: goal positions, shape (n, 2), [m].
        remaining: remaining steps r_j, shape (N,).

    Returns:
        Shape (..., N, n).
    """
    dx = points[..., :, 0, None] - goals[:, 0]  # (..., N, n)
    dy = points[..., :, 1, None] - goals[:, 1]
    return (dx * dx + dy * dy) / (2.0 * remaining[:, None])


def beliefs(points: np.ndarray, visible: np.ndarray, goals: np.ndarray, log_prior: np.ndarray,
            *, remaining: np.ndarray | None = None,
            sq_distances: np.ndarray | None = None) -> np.ndarray:
    """Each observer's belief over the goals after every step (SPEC 2, paper eq. 9).

    b(t)[G] ∝ P(G) exp(C*_G(f) - C*_G(m)), with f the first and m the latest visible step <= t;
    the zero vector before the observer has seen anything. It holds its value out of view.

    Args:
        points: waypoints, shape (..., N, 2), [m] (broadcast against `visible`).
        visible: which steps the observer sees, shape (..., N), bool.
        goals: goal positions, shape (n, 2), [m].
        log_prior: log P(G), shape (n,).
        remaining: r_j per step, shape (N,); default `remaining_steps(N)`.
        sq_distances: d_G(q_j)^2, shape (..., N, n), [m^2] (geodesic around obstacles, from
            `distances.goal_sq_distances`); default the squared Euclidean distance.

    Returns:
        Beliefs, shape (..., N, n): rows sum to 1, or are all 0 before the first visible step.
    """
    points = np.asarray(points, dtype=float)
    visible = np.asarray(visible, dtype=bool)
    n_steps = visible.shape[-1]
    if remaining is None:
        remaining = remaining_steps(n_steps)
    # C*_G per goal, goal-major and flat: one contiguous row per goal makes the gathers of
    # C*(f) and C*(m) cheap 1-D takes (SPEC 2).
    if sq_distances is None:
        costs = np.moveaxis(optimal_costs(points, goals, remaining), -1, 0)  # (n, P..., N)
    else:
        costs = np.moveaxis(np.asarray(sq_distances, dtype=float) / (2.0 * remaining[:, None]),
                            -1, 0)
    path_shape = costs.shape[1:-1]
    flat = costs.reshape(len(goals), -1)
    shape = np.broadcast_shapes((*path_shape, n_steps), visible.shape)  # (..., N)
    visible = np.broadcast_to(visible, shape)
    path_rows = (np.arange(int(np.prod(path_shape))) * n_steps).reshape(path_shape)
    rows = np.broadcast_to(path_rows, shape[:-1])[..., None]  # (..., 1)
    latest = np.maximum.accumulate(np.where(visible, np.arange(n_steps), -1), axis=-1)  # m
    at_first = rows + np.argmax(visible, axis=-1)[..., None]  # f (any value if none seen)
    at_latest = rows + np.maximum(latest, 0)
    logits = [flat[i].take(at_first) - flat[i].take(at_latest) + log_prior[i]
              for i in range(len(goals))]
    peak = functools.reduce(np.maximum, logits)
    weights = [np.exp(logit - peak) for logit in logits]
    out = np.stack(weights, axis=-1)
    out /= functools.reduce(np.add, weights)[..., None]
    out[latest < 0] = 0.0
    return out


def live_beliefs(positions: np.ndarray, times: np.ndarray, visible: np.ndarray,
                 goals: np.ndarray, log_prior: np.ndarray, *, duration: float,
                 n_waypoints: int, sq_distances: np.ndarray | None = None) -> np.ndarray:
    """Beliefs along an executed, timed path (SPEC 8, last bullet).

    The step index is j = t / dt_w with dt_w = duration / (N - 1), so r = max((duration - t) /
    dt_w, 1); at the waypoint times this equals `beliefs` on the waypoints.

    Args:
        positions: executed positions, shape (T, 2), [m].
        times: sample times, shape (T,), [s].
        visible: shape (O, T) or (T,), bool.
        goals: shape (n, 2), [m].
        log_prior: shape (n,).
        duration: trajectory duration [s].
        n_waypoints: N of the plan.
        sq_distances: d_G^2 at the positions, shape (T, n), [m^2]; default Euclidean.

    Returns:
        Shape (O, T, n) (or (T, n) for a 1-D `visible`).
    """
    dt_w = duration / (n_waypoints - 1)
    remaining = np.maximum((duration - np.asarray(times, dtype=float)) / dt_w, 1.0)
    return beliefs(positions, visible, goals, log_prior, remaining=remaining,
                   sq_distances=sq_distances)
