"""The compiled element-wise steps and reductions of one STOMP iteration (docs/method.md 6).

`stomp.optimise` keeps the loop in Python with the cost call, the block draws of standard
normals, the two matrix products (BLAS) and exp (numpy's); the rest of an iteration, which the
earlier all-numpy loop spent in dozens of small temporaries, runs here, compiled once and
cached on disk. No fastmath: every reduction keeps the order, and so the roundings, that
numpy gave it (sums over rollouts in rollout order, the cost trace as numpy's pairwise sum),
so that the same seed gives the same path, bit for bit, as that numpy loop did.

x and y are kept as planes, shape (2, n), so that the inner loops run along the waypoints.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_PAIRWISE_BLOCK = 128
"""numpy's pairwise summation adds blocks of up to 128 terms with 8 accumulators."""


@numba.njit(cache=True, nogil=True)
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
    paths[K, :, :] = path


@numba.njit(cache=True, nogil=True)
def shifted_costs(F, first, minmax, temperature, Z):  # pragma: no cover - compiled
    """The exponents of the rollout weights at the free waypoints, and the current path's cost.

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
        (every cost finite, sum_j F(j) of the current path as numpy's pairwise sum gives it).
    """
    bad = False
    for value in F.ravel():
        bad |= not math.isfinite(value)
    if bad:
        return False, math.nan
    K, n = Z.shape
    low = F[0, first:first + n].copy()
    high = low.copy()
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
    return True, _pairwise_sum(F[K])


@numba.njit(cache=True, nogil=True)
def weighted_noise(P, eps, out):  # pragma: no cover - compiled
    """out = sum_k P_k eps_k / sum_k P_k per free waypoint (docs/method.md section 6).

    Normalising after the sum over rollouts: (2, n) divisions instead of (K, n).

    Args:
        P: Unnormalised rollout weights exp(Z), shape (K, n).
        eps: The applied noise, shape (K, 2, n), [m].
        out: Output, shape (2, n), [m].
    """
    K, n = P.shape
    total = np.zeros(n)
    out[:, :] = 0.0
    for k in range(K):
        for i in range(n):
            total[i] += P[k, i]
        for d in range(2):
            for i in range(n):
                out[d, i] += P[k, i] * eps[k, d, i]
    if n == 1:
        # numpy sums a single contiguous column pairwise, not in rollout order.
        total[0] = _pairwise_sum(P[:, 0])
    for d in range(2):
        for i in range(n):
            out[d, i] /= total[i]


@numba.njit(cache=True, nogil=True)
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


@numba.njit(cache=True, nogil=True)
def _pairwise_sum(a):  # pragma: no cover - compiled
    """a.sum() for a 1-D array with numpy's pairwise summation, bit for bit.

    numpy halves a long array (at a multiple of 8) until the parts have at most 128 terms and
    adds the halves' sums; the halving is unrolled here with an explicit stack (numba's cache
    does not reload recursive functions safely).
    """
    if a.size <= _PAIRWISE_BLOCK:
        return _block_sum(a, 0, a.size)
    # Frames of the recursion: (start, count, halves done); sums of finished halves on `done`.
    frames = np.empty((64, 3), dtype=np.int64)
    done = np.empty(64)
    frames[0, 0], frames[0, 1], frames[0, 2] = 0, a.size, 0
    top, n_done = 0, 0
    while top >= 0:
        start, count, halves = frames[top, 0], frames[top, 1], frames[top, 2]
        if count <= _PAIRWISE_BLOCK:
            done[n_done] = _block_sum(a, start, count)
            n_done += 1
            top -= 1
            continue
        half = count // 2
        half -= half % 8
        if halves == 2:
            done[n_done - 2] = done[n_done - 2] + done[n_done - 1]
            n_done -= 1
            top -= 1
            continue
        frames[top, 2] = halves + 1
        top += 1
        frames[top, 0] = start if halves == 0 else start + half
        frames[top, 1] = half if halves == 0 else count - half
        frames[top, 2] = 0
    return done[0]


@numba.njit(cache=True, nogil=True)
def _block_sum(a, start, count):  # pragma: no cover - compiled
    """numpy's sum of a[start:start + count] for count <= 128: 8 accumulators, then the rest."""
    if count < 8:
        total = 0.0
        for i in range(count):
            total += a[start + i]
        return total
    r = a[start:start + 8].copy()
    i = 8
    while i < count - count % 8:
        for lane in range(8):
            r[lane] += a[start + i + lane]
        i += 8
    total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < count:
        total += a[start + i]
        i += 1
    return total
