"""The compiled element-wise steps of one STOMP iteration (docs/method.md section 6).

`stomp.optimise` keeps the loop in Python with the cost call and a few numpy calls whose
roundings the paper's plans depend on (the block draws of standard normals, the two matrix
products, exp and two sums); the rest of an iteration, which the earlier all-numpy loop spent
in a dozen small temporaries, runs here, compiled once and cached on disk. No fastmath: the
weighted noise sums the rollouts in rollout order, as numpy's einsum did, so that the same seed
gives the same path, bit for bit, as that numpy loop did.

x and y are kept as planes, shape (2, n), so that the inner loops run along the waypoints.
"""

from __future__ import annotations

import math

import numba
import numpy as np

# numpy's error model: a division by zero gives inf or nan, as the numpy loop's did, instead of
# raising; it also lets the divisions vectorise.
_compiled = numba.njit(cache=True, nogil=True, error_model="numpy")


@_compiled
def rollouts(theta, noise, box, path, first, paths, eps):  # pragma: no cover - compiled
    """Writes K noisy paths, then the current one, into `paths`; the applied noise into `eps`.

    docs/method.md section 6: theta + eps_k clipped into E, and eps_k taken as the clipped
    difference.

    Args:
        theta: Free waypoints, shape (2, n) (x plane, y plane), [m].
        noise: Samples of N(0, R^-1 / noise_divisor), shape (K, 2, n), [m].
        box: The environment (xmin, ymin, xmax, ymax), shape (4,), [m].
        path: The current path, shape (N, 2), [m]; waypoints first..first + n - 1 are theta.
        first: Index of the first free waypoint.
        paths: Output, shape (K + 1, N, 2), [m]: the K rollouts, then the current path.
        eps: Output, the noise actually applied, shape (K, 2, n), [m].
    """
    K, n = noise.shape[0], theta.shape[1]
    last = path.shape[0] - 1
    values = np.empty((2, n))
    for k in range(K):
        # Plane by plane, then interleaved into the path: contiguous loops that vectorise.
        for d in range(2):
            low, high = box[d], box[d + 2]
            for i in range(n):
                value = theta[d, i] + noise[k, d, i]
                value = low if value < low else value
                value = high if value > high else value
                values[d, i] = value
                eps[k, d, i] = value - theta[d, i]
        for j in range(first):
            paths[k, j, 0], paths[k, j, 1] = path[j, 0], path[j, 1]
        for i in range(n):
            paths[k, first + i, 0], paths[k, first + i, 1] = values[0, i], values[1, i]
        paths[k, last, 0], paths[k, last, 1] = path[last, 0], path[last, 1]
    for j in range(last + 1):
        paths[K, j, 0], paths[K, j, 1] = path[j, 0], path[j, 1]


@_compiled
def shifted_costs(F, first, minmax, temperature, Z):  # pragma: no cover - compiled
    """The exponents Z of the rollout weights at the free waypoints.

    docs/method.md section 6, with S the rollouts' costs at the free waypoints and the column
    minimum subtracted so that no exp overflows: softmax Z = (min_k S - S) / lambda; minmax
    Z = (min_k S - S) / (max_k S - min_k S) / lambda (0 where max = min: uniform weights). A tiny
    lambda may give Z = -inf, whose exp is the right weight 0.

    Args:
        F: Per-waypoint costs, shape (K + 1, N): the K rollouts, then the current path.
        first: Index of the first free waypoint; the free ones are first..first + n - 1.
        minmax: The weighting: True for minmax, False for softmax.
        temperature: lambda, > 0.
        Z: Output, shape (K, n).

    Returns:
        Whether every cost is finite (if not, Z is left as it was).
    """
    bad = False
    for k in range(F.shape[0]):
        for j in range(F.shape[1]):
            bad |= not math.isfinite(F[k, j])
    if bad:
        return False
    K, n = Z.shape
    low, high = np.empty(n), np.empty(n)
    for i in range(n):
        low[i] = high[i] = F[0, first + i]
    for k in range(1, K):
        for i in range(n):
            value = F[k, first + i]
            low[i] = value if value < low[i] else low[i]
            high[i] = value if value > high[i] else high[i]
    span = np.ones(n)
    if minmax:
        for i in range(n):
            if high[i] > low[i]:
                span[i] = high[i] - low[i]
    for k in range(K):
        for i in range(n):
            z = low[i] - F[k, first + i]
            if minmax:
                z = z / span[i]  # to [-1, 0] first: lambda * span may underflow
            Z[k, i] = z / temperature  # not * (1 / lambda): that is inf for a tiny lambda
    return True


@_compiled
def weighted_noise(P, total, eps, out):  # pragma: no cover - compiled
    """out = sum_k P_k eps_k / sum_k P_k per free waypoint (docs/method.md section 6).

    Normalising after the sum over rollouts: (2, n) divisions instead of (K, n).

    Args:
        P: Unnormalised rollout weights exp(Z), shape (K, n).
        total: sum_k P_k, shape (n,).
        eps: The applied noise, shape (K, 2, n), [m].
        out: Output, shape (2, n), [m].
    """
    K, n = P.shape
    for d in range(2):
        for i in range(n):
            out[d, i] = 0.0
    for k in range(K):
        for d in range(2):
            for i in range(n):
                out[d, i] += P[k, i] * eps[k, d, i]
    for d in range(2):
        for i in range(n):
            out[d, i] /= total[i]


@_compiled
def apply_update(theta, delta, box, path, first):  # pragma: no cover - compiled
    """theta += delta, clipped into E, in place (also in `path`); returns the largest step, [m].

    Args:
        theta: Free waypoints, shape (2, n), [m]; updated in place.
        delta: M @ the weighted noise, shape (2, n), [m].
        box: The environment (xmin, ymin, xmax, ymax), shape (4,), [m].
        path: The current path, shape (N, 2), [m]; its free waypoints are updated in place.
        first: Index of the first free waypoint.
    """
    n = theta.shape[1]
    moved = np.empty((2, n))
    for d in range(2):
        low, high = box[d], box[d + 2]
        for i in range(n):
            value = theta[d, i] + delta[d, i]
            if value < low:
                value = low
            elif value > high:
                value = high
            moved[d, i] = value - theta[d, i]
            theta[d, i] = value
            path[first + i, d] = value
    step = 0.0
    for i in range(n):
        step = max(step, math.hypot(moved[0, i], moved[1, i]))
    return step
