"""The schedule cost compiled (docs/method.md section 10): `planner.schedule_cost`'s hinges on
the speed, acceleration and junction jerk a path on a schedule asks, in one pass over the
rollouts instead of a dozen numpy temporaries (it ran once per STOMP iteration and took as
long as the DUBIOUS cost itself). The operations and their order are numpy's, so the sums are
the same, bit for bit.
"""

from __future__ import annotations

import numba
import numpy as np

_compiled = numba.njit(cache=True, nogil=True, error_model="numpy")


@_compiled
def schedule_cost(paths, dt, vmax, amax, jmax, speed_weight, acceleration_weight, junction,
                  out):  # pragma: no cover - compiled
    """Adds the schedule cost of `paths` (K, N, 2) [m] into `out` (K, N) (zeros on entry).

    Args:
        paths: shape (K, N, 2), [m].
        dt: the schedule's step, [s].
        vmax, amax, jmax: the shares of the per-axis limits, shape (2,).
        speed_weight, acceleration_weight: the hinges' weights.
        junction: m, the last fixed waypoint; <= 1: no junction term.
        out: output, shape (K, N), zeros on entry.
    """
    k_count, n = paths.shape[0], paths.shape[1]
    dt2 = dt**2
    dt3 = dt**3
    excess = np.empty(n - 1)
    # Each rollout's x and y copied into contiguous rows (the goal repeated past the end: at
    # rest there), so that the loops over the waypoints have no branch and vectorise; each
    # element is the same sum, in the same order, as before (measured twice as fast).
    x = np.empty(n + 1)
    y = np.empty(n + 1)
    for k in range(k_count):
        for j in range(n):
            x[j] = paths[k, j, 0]
            y[j] = paths[k, j, 1]
        x[n] = x[n - 1]
        y[n] = y[n - 1]
        for j in range(n - 1):
            total = 0.0
            total += max(abs(x[j + 1] - x[j]) / dt - vmax[0], 0.0)
            total += max(abs(y[j + 1] - y[j]) / dt - vmax[1], 0.0)
            excess[j] = speed_weight * total / 2
        # Each segment's excess shared by both its ends: either may have moved too far.
        for j in range(n - 1):
            out[k, j + 1] += excess[j]
        for j in range(n - 1):
            out[k, j] += excess[j]
        for j in range(1, n):
            total = 0.0
            total += max(abs(x[j + 1] - 2 * x[j] + x[j - 1]) / dt2 - amax[0], 0.0)
            total += max(abs(y[j + 1] - 2 * y[j] + y[j - 1]) / dt2 - amax[1], 0.0)
            out[k, j] += acceleration_weight * total
        m = junction
        if 1 < m < n - 1:
            total = 0.0
            for a in range(2):
                miss = (paths[k, m + 1, a] - 2.5 * paths[k, m, a] + 2.0 * paths[k, m - 1, a]
                        - 0.5 * paths[k, m - 2, a])
                total += max(6.0 * abs(miss) / dt3 - jmax[a], 0.0)
            out[k, m + 1] += acceleration_weight * dt * total
