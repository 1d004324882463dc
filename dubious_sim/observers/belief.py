"""What each observer infers from what it saw: Dragan's goal belief on the visible portion
(docs/method.md section 3, paper eq. 3).

The one belief computation of the package: planned waypoints, executed samples (remaining
steps from time) and the planners' rollout batches all go through `goal_beliefs`, which takes
the visibility masks and the squared goal distances their own stages give (so sensors and
geodesic distances plug in without a second definition here). Compiled with numba, batch-first,
log space: no NaN or overflow for any finite input within the scenario caps.

The exponentials are numpy's (vectorised, and bit for bit what the scores were pinned with);
everything around them is compiled.
"""

from __future__ import annotations

import numba
import numpy as np


def remaining_steps(n_waypoints: int) -> np.ndarray:
    """r_j = max(N - 1 - j, 1), the steps left at waypoint j (docs/method.md section 3),
    shape (N,)."""
    return np.maximum(n_waypoints - 1 - np.arange(n_waypoints), 1).astype(float)


def timed_remaining_steps(times: np.ndarray, *, duration: float, n_waypoints: int
                          ) -> np.ndarray:
    """r = max((T - t) / dt_w, 1) with dt_w = T / (N - 1): the remaining steps of a sample
    taken at time t of a trajectory of duration T (docs/method.md section 11), shape (T,).

    At t_j = j dt_w this is `remaining_steps(N)[j]` up to rounding.
    """
    dt_w = duration / (n_waypoints - 1)
    return np.maximum((duration - np.asarray(times, dtype=float)) / dt_w, 1.0)


def goal_beliefs(visible: np.ndarray, sq_distances: np.ndarray, log_prior: np.ndarray, *,
                 remaining: np.ndarray | None = None) -> np.ndarray:
    """Each observer's belief over the goals after every step (docs/method.md section 3).

    b(t)[G] ∝ P(G) exp(C*_G(f) - C*_G(m)) with C*_G(j) = d_G(q_j)^2 / (2 r_j), f the first and
    m the latest visible step <= t; the zero vector before the observer has seen anything; it
    holds its value out of view (the path-cost term of paper eq. 3 cancels).

    Args:
        visible: the visibility masks, shape (O, ..., N), bool (from `visibility.masks`).
        sq_distances: d_G(q_j)^2, shape (..., N, n), [m^2] (from
            `distances.goal_sq_distances`), shared by every observer.
        log_prior: log P(G), shape (n,).
        remaining: r_j, shape (N,) or (..., N); default `remaining_steps(N)`.

    Returns:
        Beliefs, shape (O, ..., N, n): rows sum to 1, or are all 0 before the first visible
        step.
    """
    visible = np.asarray(visible, dtype=bool)
    sq = np.asarray(sq_distances, dtype=float)
    log_prior = np.asarray(log_prior, dtype=float)
    if visible.ndim < 2:
        raise ValueError(f"visible: shape {visible.shape}: expected (O, ..., N)")
    n_obs, path_shape, n_steps = visible.shape[0], visible.shape[1:-1], visible.shape[-1]
    n_goals = sq.shape[-1] if sq.ndim >= 2 else 0
    # The kernels do not check bounds: every shape is checked here.
    if sq.ndim < 2 or sq.shape[-2] != n_steps:
        raise ValueError(f"sq_distances: shape {sq.shape}: expected (..., {n_steps}, n)")
    if log_prior.shape != (n_goals,):
        raise ValueError(f"log_prior: shape {log_prior.shape}: expected ({n_goals},)")
    if remaining is None:
        remaining = remaining_steps(n_steps)
    remaining = np.asarray(remaining, dtype=float)
    if remaining.shape[-1:] != (n_steps,):
        raise ValueError(f"remaining: shape {remaining.shape}: expected (..., {n_steps})")
    n_paths = int(np.prod(path_shape, dtype=np.int64))
    masks = kernel_rows(visible, (n_obs, n_paths, n_steps))
    sq = kernel_rows(np.broadcast_to(sq, (*path_shape, n_steps, n_goals)),
                     (n_paths, n_steps, n_goals))
    rem = kernel_rows(np.broadcast_to(remaining, (*path_shape, n_steps)), (n_paths, n_steps))
    out = _shifted_logits(masks, sq, rem, log_prior)
    np.exp(out, out=out)
    _normalise(out, masks)
    return out.reshape(n_obs, *path_shape, n_steps, n_goals)


def normalise(weights: np.ndarray, masks: np.ndarray) -> None:
    """exp(l - max) of shape (O, P, N, n) -> beliefs in place: each row divided by its sum
    over the goals (in goal order), zero before the first visible step of `masks`
    (O, P, N); the normalisation of every observer model (docs/method.md section 15)."""
    _normalise(weights, masks)


def kernel_rows(array: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """`array` as a writable C-contiguous array of `shape` for the kernels (a copy only when
    needed: a broadcast view is read-only, which numba would compile a second time for)."""
    out = np.ascontiguousarray(array).reshape(shape)
    return out if out.flags.writeable else out.copy()


def euclidean_sq_distances(points: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """||q - G||^2 for explicit goal positions, shape (..., N, n), [m^2]: for callers that
    hold points and goals but no scenario; a scenario's distances come from
    `distances.goal_sq_distances` (geodesic around obstacles).

    Args:
        points: shape (..., N, 2), [m].
        goals: shape (n, 2), [m].
    """
    points = np.asarray(points, dtype=float)
    dx = points[..., :, 0, None] - goals[:, 0]
    dy = points[..., :, 1, None] - goals[:, 1]
    return dx * dx + dy * dy


def beliefs(points: np.ndarray, visible: np.ndarray, goals: np.ndarray, log_prior: np.ndarray,
            *, remaining: np.ndarray | None = None) -> np.ndarray:
    """`goal_beliefs` with Euclidean distances to explicit goals (no obstacles).

    Args:
        points: waypoints, shape (..., N, 2), [m].
        visible: which steps are seen, shape (O, ..., N) or (..., N) (one observer), bool.
        goals: goal positions, shape (n, 2), [m].
        log_prior: log P(G), shape (n,).
        remaining: r_j, shape (N,) or (..., N); default `remaining_steps(N)`.

    Returns:
        Shape (O, ..., N, n), or (..., N, n) for a mask without the observer axis.
    """
    visible = np.asarray(visible, dtype=bool)
    points = np.asarray(points, dtype=float)
    single = visible.ndim == points.ndim - 1
    masks = visible[None] if single else visible
    path_shape = np.broadcast_shapes(points.shape[:-2], masks.shape[1:-1])
    points = np.broadcast_to(points, (*path_shape, *points.shape[-2:]))
    masks = np.broadcast_to(masks, (masks.shape[0], *path_shape, masks.shape[-1]))
    out = goal_beliefs(masks, euclidean_sq_distances(points, goals), log_prior,
                       remaining=remaining)
    return out[0] if single else out


def live_beliefs(positions: np.ndarray, times: np.ndarray, visible: np.ndarray,
                 goals: np.ndarray, log_prior: np.ndarray, *, duration: float,
                 n_waypoints: int) -> np.ndarray:
    """Beliefs along an executed, timed path with Euclidean distances (docs/method.md
    section 11); `scores.live_evaluation` is the same on a scenario's own masks and
    distances.

    Args:
        positions: executed positions, shape (T, 2), [m].
        times: sample times, shape (T,), [s].
        visible: shape (O, T) or (T,), bool.
        goals: shape (n, 2), [m].
        log_prior: shape (n,).
        duration: trajectory duration [s].
        n_waypoints: N of the plan.

    Returns:
        Shape (O, T, n) (or (T, n) for a 1-D `visible`).
    """
    remaining = timed_remaining_steps(times, duration=duration, n_waypoints=n_waypoints)
    return beliefs(positions, visible, goals, log_prior, remaining=remaining)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _shifted_logits(masks, sq, remaining, log_prior):  # pragma: no cover - compiled
    """l_G - max_G' l_G' with l_G = C*_G(f) - C*_G(m) + log P(G), (O, P, N, n); rows before
    the first visible step are 0 (zeroed after normalising)."""
    n_obs, n_paths, n_steps = masks.shape
    n_goals = sq.shape[2]
    out = np.zeros((n_obs, n_paths, n_steps, n_goals))
    first_cost = np.empty(n_goals)
    logits = np.empty(n_goals)
    for o in range(n_obs):
        for p in range(n_paths):
            seen = False
            for j in range(n_steps):
                if not masks[o, p, j]:
                    if seen:  # out of view the belief holds its value
                        for g in range(n_goals):
                            out[o, p, j, g] = out[o, p, j - 1, g]
                    continue
                # The same operations, in the same order, as the numpy formula this replaced
                # (C* = d^2 / (2 r), then (C*(f) - C*(m)) + log P, then minus the max), so the
                # scores stay bit-identical.
                for g in range(n_goals):
                    c = sq[p, j, g] / (2.0 * remaining[p, j])
                    if not seen:
                        first_cost[g] = c
                    logits[g] = first_cost[g] - c + log_prior[g]
                seen = True
                peak = logits[0]
                for g in range(1, n_goals):
                    peak = max(peak, logits[g])
                for g in range(n_goals):
                    out[o, p, j, g] = logits[g] - peak
    return out


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _normalise(weights, masks):  # pragma: no cover - compiled
    """exp(l - max) -> beliefs in place: divide by the sum over goals (summed in goal order);
    zero before the first visible step."""
    n_obs, n_paths, n_steps, n_goals = weights.shape
    for o in range(n_obs):
        for p in range(n_paths):
            seen = False
            for j in range(n_steps):
                seen = seen or masks[o, p, j]
                if not seen:
                    for g in range(n_goals):
                        weights[o, p, j, g] = 0.0
                    continue
                total = weights[o, p, j, 0]
                for g in range(1, n_goals):
                    total += weights[o, p, j, g]
                for g in range(n_goals):
                    weights[o, p, j, g] /= total
