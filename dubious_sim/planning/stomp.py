"""STOMP: stochastic trajectory optimisation of the interior waypoints of a 2-D path (SPEC 5)."""

from __future__ import annotations

import enum
import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from numbers import Integral

import numpy as np

from dubious_sim.world.scenario import PlannerSettings


class Status(enum.Enum):
    """Why `optimise` stopped."""

    COMPLETED = enum.auto()
    """Ran all `PlannerSettings.iterations`."""
    CONVERGED = enum.auto()
    """An update moved no waypoint by `PlannerSettings.tolerance` or more."""


@dataclass(frozen=True)
class IterLog:
    """What the callback receives after each update."""

    iteration: int
    """Updates done so far, 1-based."""
    path: np.ndarray
    """Path after this update (a copy), shape (N, 2), [m]."""
    cost: float
    """Total cost sum_j F(j) of the path before this update."""
    step: float
    """Largest waypoint displacement of this update, [m]."""


@dataclass(frozen=True)
class StompResult:
    """Outcome and trace of one `optimise` run."""

    path: np.ndarray
    """Final path, shape (N, 2), [m]; its endpoints are those of the initial path, bit for bit."""
    status: Status
    """Why the run stopped."""
    iterations: int
    """Updates done."""
    costs: np.ndarray
    """Total cost of the current path before each update, shape (iterations,)."""
    steps: np.ndarray
    """Largest waypoint displacement of each update, shape (iterations,), [m]."""
    snapshots: dict[int, np.ndarray]
    """Requested iteration -> path after that many updates (0 = initial), each (N, 2), [m].
    Iterations past an early stop are absent."""


@dataclass(frozen=True)
class SmoothingMatrices:
    """The fixed matrices of STOMP for N waypoints, n = N - 2 interior ones (read-only)."""

    A: np.ndarray
    """Second-difference matrix, shape (N, n)."""
    R: np.ndarray
    """Control cost A^T A, shape (n, n), symmetric positive definite."""
    R_inv: np.ndarray
    """R^-1, shape (n, n): the shape of the noise covariance."""
    noise_factor: np.ndarray
    """Lower Cholesky factor L of R^-1 (L L^T = R^-1), shape (n, n)."""
    M: np.ndarray
    """R^-1 with each column divided by its maximum and by n, shape (n, n)."""


@functools.lru_cache(maxsize=16)
def smoothing_matrices(n_waypoints: int) -> SmoothingMatrices:
    """Computes (once per N) the matrices STOMP needs for paths of `n_waypoints` >= 3."""
    n = n_waypoints - 2
    A = np.zeros((n_waypoints, n))
    columns = np.arange(n)
    A[columns, columns], A[columns + 1, columns], A[columns + 2, columns] = 1.0, -2.0, 1.0  # SPEC 5
    R = A.T @ A  # SPEC 5
    R_inv = np.linalg.inv(R)
    R_inv = 0.5 * (R_inv + R_inv.T)  # exactly symmetric, so the Cholesky factor exists
    M = R_inv / R_inv.max(axis=0) / n  # SPEC 5
    arrays = A, R, R_inv, np.linalg.cholesky(R_inv), M
    for array in arrays:
        array.setflags(write=False)
    return SmoothingMatrices(*arrays)


def optimise(
    initial: np.ndarray,
    cost: Callable[[np.ndarray], np.ndarray],
    settings: PlannerSettings,
    rng: np.random.Generator,
    *,
    bounds: tuple[float, float, float, float],
    snapshots: Sequence[int] = (),
    callback: Callable[[IterLog], None] | None = None,
) -> StompResult:
    """Minimises the summed per-waypoint cost of a path with STOMP (SPEC 5).

    Each iteration calls `cost` once, on the K noisy rollouts stacked with the current path as
    the last row, so the trace costs nothing extra. Nothing is printed.

    Args:
        initial: Starting path, shape (N, 2), [m], N >= 3, inside `bounds`; its first and last
            waypoints stay fixed.
        cost: Maps paths (K + 1, N, 2) [m] to finite per-waypoint costs (K + 1, N). It may keep
            the array it is given: each call gets a fresh one.
        settings: STOMP settings.
        rng: The only source of randomness; the same state gives the same path, bit for bit.
        bounds: The environment (xmin, ymin, xmax, ymax), [m]; every waypoint is kept inside.
        snapshots: Iterations in [0, settings.iterations] at which to keep a copy of the path.
        callback: Called with an `IterLog` after every update.

    Returns:
        The final path, why the run stopped, the cost and step traces and the snapshots.

    Raises:
        ValueError: On a bad `initial`, `bounds` or `snapshots` (before any iteration), or when
            `cost` returns the wrong shape or a non-finite value.
        TypeError: If `rng` is not a `numpy.random.Generator`.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng is a {type(rng).__name__}: must be a numpy.random.Generator")
    path = _validated_path(initial, bounds)
    wanted = _validated_snapshots(snapshots, settings.iterations)
    n_waypoints, K = path.shape[0], settings.rollouts
    n = n_waypoints - 2
    matrices = smoothing_matrices(n_waypoints)
    # Inside the loop x and y are kept as planes, shape (..., 2, n), so that every array
    # operation runs along the waypoints; only the cost's input is laid out as (K + 1, N, 2).
    # Rows of a (2K, n) standard-normal draw times L^T are samples of N(0, R^-1 / divisor).
    noise_factor_t = matrices.noise_factor.T / math.sqrt(settings.noise_divisor)  # SPEC 5
    smoothing_t = np.ascontiguousarray(matrices.M.T)
    lower = np.broadcast_to(np.array(bounds[:2], dtype=float)[:, None], (K, 2, n)).copy()
    upper = np.broadcast_to(np.array(bounds[2:], dtype=float)[:, None], (K, 2, n)).copy()
    theta = path[1:-1].T.copy()
    costs = np.empty(settings.iterations)
    steps = np.empty(settings.iterations)
    kept = {0: path.copy()} if 0 in wanted else {}
    status, iteration = Status.COMPLETED, 0

    while iteration < settings.iterations:
        z = rng.standard_normal((K, 2, n))
        noisy = theta + (z.reshape(2 * K, n) @ noise_factor_t).reshape(K, 2, n)  # SPEC 5
        np.minimum(np.maximum(noisy, lower, out=noisy), upper, out=noisy)  # clip into E
        eps = noisy - theta  # the noise actually applied, SPEC 5
        paths = np.empty((K + 1, n_waypoints, 2))
        paths[:, 0], paths[:, -1], paths[K, 1:-1] = path[0], path[-1], path[1:-1]
        paths[:K, 1:-1, 0], paths[:K, 1:-1, 1] = noisy[:, 0], noisy[:, 1]
        F = _evaluated(cost, paths, iteration)
        weights = _unnormalised_weights(F[:K, 1:-1], settings)
        # sum_k P_k eps_k, normalising P after the sum: (2, n) divisions instead of (K, n).
        weighted_eps = np.einsum("kn,kdn->dn", weights, eps) / weights.sum(axis=0)
        previous = theta
        theta = theta + weighted_eps @ smoothing_t  # SPEC 5: theta += M @ sum_k P_k eps_k
        np.minimum(np.maximum(theta, lower[0], out=theta), upper[0], out=theta)  # SPEC 5
        moved = theta - previous
        step = float(np.hypot(moved[0], moved[1]).max())
        costs[iteration], steps[iteration] = F[K].sum(), step
        iteration += 1
        path[1:-1] = theta.T
        if iteration in wanted:
            kept[iteration] = path.copy()
        if callback is not None:
            callback(IterLog(iteration, path.copy(), float(costs[iteration - 1]), step))
        if step < settings.tolerance:
            status = Status.CONVERGED
            break

    return StompResult(
        path, status, iteration, costs[:iteration].copy(), steps[:iteration].copy(), kept
    )


def _unnormalised_weights(S: np.ndarray, settings: PlannerSettings) -> np.ndarray:
    """Rollout weights per waypoint, shape (K, n), up to a positive factor per column (SPEC 5).

    Args:
        S: Costs of the K rollouts at the n interior waypoints, shape (K, n).
        settings: Gives the weighting and the temperature lambda.
    """
    low = S.min(axis=0)
    Z = low - S
    # Z <= 0; dividing by a tiny lambda may overflow to -inf, whose exp is the right weight 0.
    with np.errstate(over="ignore"):
        if settings.weighting == "softmax":
            # P = softmax_k(-S / lambda), shifted by the column minimum of S: no overflow.
            Z /= settings.temperature  # not *= 1/lambda: that is inf for a tiny lambda
        else:  # minmax: P ~ exp(-(S - min S) / (lambda (max S - min S)))
            span = S.max(axis=0) - low
            # Where max == min every rollout gets exp(0): uniform weights. To [-1, 0] first:
            # lambda * span may underflow.
            Z /= np.where(span > 0.0, span, 1.0)
            Z /= settings.temperature
    return np.exp(Z, out=Z)


def _evaluated(cost: Callable[[np.ndarray], np.ndarray], paths: np.ndarray, iteration: int):
    """Calls `cost` on paths (K + 1, N, 2) and checks it returned finite costs (K + 1, N)."""
    F = np.asarray(cost(paths), dtype=float)
    if F.shape != paths.shape[:2]:
        raise ValueError(f"cost returned shape {F.shape}: must be {paths.shape[:2]}")
    if not np.isfinite(F).all():
        raise ValueError(f"cost returned a non-finite value at iteration {iteration + 1}")
    return F


def _validated_path(initial: np.ndarray, bounds: tuple[float, float, float, float]):
    """Returns a float64 copy of `initial` after checking its shape, values and bounds."""
    box = np.asarray(bounds, dtype=float)
    if box.shape != (4,) or not np.isfinite(box).all() or not (box[:2] < box[2:]).all():
        raise ValueError(f"bounds = {bounds!r}: must be finite (xmin, ymin, xmax, ymax), min < max")
    path = np.array(initial, dtype=float)
    if path.ndim != 2 or path.shape[0] < 3 or path.shape[1] != 2:
        raise ValueError(f"initial.shape = {path.shape}: must be (N, 2) with N >= 3")
    # A NaN is neither inside nor outside: test "not inside" so it is caught here too.
    bad = np.flatnonzero(~((path >= box[:2]) & (path <= box[2:])).all(axis=1))
    if bad.size:
        j = int(bad[0])
        raise ValueError(
            f"initial[{j}] = {path[j].tolist()}: must lie inside bounds {box.tolist()}"
        )
    return path


def _validated_snapshots(snapshots: Sequence[int], iterations: int) -> frozenset[int]:
    """Returns the requested snapshot iterations after checking they lie in [0, iterations]."""
    for i, value in enumerate(snapshots):
        if (
            not isinstance(value, Integral)
            or isinstance(value, bool)
            or not 0 <= value <= iterations
        ):
            raise ValueError(f"snapshots[{i}] = {value!r}: must be an integer in [0, {iterations}]")
    return frozenset(int(value) for value in snapshots)
