"""The all-numpy STOMP loop the paper's plans were made with, kept as a test oracle.

`dubious_sim.planning.stomp.optimise` replaced it with compiled steps that keep its order of
floating-point operations; tests/test_stomp.py checks the two agree bit for bit. This is the
loop of commit 879634f (before the compiled iteration), with its validation left out and its
numpy calls unchanged: change nothing here, or the oracle stops being one.
"""

from __future__ import annotations

import math

import numpy as np

from dubious_sim.planning.stomp import smoothing_matrices


def optimise(initial, cost, settings, rng, *, bounds):
    """Returns (path, costs, steps) after `settings.iterations` updates or an early stop."""
    path = np.array(initial, dtype=float)
    n_waypoints, K = path.shape[0], settings.rollouts
    n = n_waypoints - 2
    matrices = smoothing_matrices(n_waypoints)
    noise_factor_t = matrices.noise_factor.T / math.sqrt(settings.noise_divisor)
    smoothing_t = np.ascontiguousarray(matrices.M.T)
    lower = np.broadcast_to(np.array(bounds[:2], dtype=float)[:, None], (K, 2, n)).copy()
    upper = np.broadcast_to(np.array(bounds[2:], dtype=float)[:, None], (K, 2, n)).copy()
    theta = path[1:-1].T.copy()
    costs, steps = [], []
    for _ in range(settings.iterations):
        z = rng.standard_normal((K, 2, n))
        noisy = theta + (z.reshape(2 * K, n) @ noise_factor_t).reshape(K, 2, n)
        np.minimum(np.maximum(noisy, lower, out=noisy), upper, out=noisy)
        eps = noisy - theta
        paths = np.empty((K + 1, n_waypoints, 2))
        paths[:, 0], paths[:, -1], paths[K, 1:-1] = path[0], path[-1], path[1:-1]
        paths[:K, 1:-1, 0], paths[:K, 1:-1, 1] = noisy[:, 0], noisy[:, 1]
        F = np.asarray(cost(paths), dtype=float)
        weights = _unnormalised_weights(F[:K, 1:-1], settings)
        weighted_eps = np.einsum("kn,kdn->dn", weights, eps) / weights.sum(axis=0)
        previous = theta
        theta = theta + weighted_eps @ smoothing_t
        np.minimum(np.maximum(theta, lower[0], out=theta), upper[0], out=theta)
        moved = theta - previous
        step = float(np.hypot(moved[0], moved[1]).max())
        costs.append(F[K].sum())
        steps.append(step)
        path[1:-1] = theta.T
        if step < settings.tolerance:
            break
    return path, np.array(costs), np.array(steps)


def _unnormalised_weights(S, settings):
    low = S.min(axis=0)
    Z = low - S
    with np.errstate(over="ignore"):
        if settings.weighting == "softmax":
            Z /= settings.temperature
        else:
            span = S.max(axis=0) - low
            Z /= np.where(span > 0.0, span, 1.0)
            Z /= settings.temperature
    return np.exp(Z, out=Z)
