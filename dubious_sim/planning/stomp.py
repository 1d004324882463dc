"""STOMP: stochastic trajectory optimisation of the interior waypoints of a 2-D path.

The method is docs/method.md section 6; the compiled arithmetic of an iteration lives in
`stomp_kernels`.
"""

from __future__ import annotations

import concurrent.futures
import enum
import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from numbers import Integral

import numpy as np

from dubious_sim.planning import stomp_kernels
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
    """Final path, shape (N, 2), [m]; its fixed prefix and last waypoint are those of the
    initial path, bit for bit."""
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


@functools.lru_cache(maxsize=64)  # a closed loop uses one per length of the free block
def smoothing_matrices(n_waypoints: int) -> SmoothingMatrices:
    """Computes (once per N) the matrices STOMP needs for paths of `n_waypoints` >= 3."""
    n = n_waypoints - 2
    A = np.zeros((n_waypoints, n))
    columns = np.arange(n)
    A[columns, columns], A[columns + 1, columns], A[columns + 2, columns] = 1.0, -2.0, 1.0
    R = A.T @ A  # docs/method.md section 6
    R_inv = np.linalg.inv(R)
    R_inv = 0.5 * (R_inv + R_inv.T)  # exactly symmetric, so the Cholesky factor exists
    M = R_inv / R_inv.max(axis=0) / n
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
    fixed: int = 0,
    snapshots: Sequence[int] = (),
    callback: Callable[[IterLog], None] | None = None,
) -> StompResult:
    """Minimises the summed per-waypoint cost of a path with STOMP (docs/method.md section 6).

    Each iteration calls `cost` once, on the K noisy rollouts stacked with the current path as
    the last row, so the trace costs nothing extra. Nothing is printed.

    With `fixed` = m > 0 (closed-loop replanning, docs/method.md section 10) waypoints 0..m stay
    as they are in `initial` and only m+1..N-2 move; the cost still sees whole paths. The free
    block with its fixed neighbours q_m and q_{N-1} is treated as a path of N - m waypoints:
    its smoothing matrices are `smoothing_matrices(N - m)`, which is the block of R over the
    free waypoints, so the noise is STOMP's noise on the whole interior conditioned on zero
    noise at the fixed waypoints.

    Args:
        initial: Starting path, shape (N, 2), [m], N >= 3, inside `bounds`: the straight line,
            or any feasible path (a warm start, e.g. the previous plan with its executed prefix).
            Its waypoints 0..fixed and its last one stay fixed, bit for bit.
        cost: Maps paths (K + 1, N, 2) [m] to finite per-waypoint costs (K + 1, N). It may keep
            the array it is given: each call gets a fresh one.
        settings: STOMP settings.
        rng: The only source of randomness; the same state gives the same path, bit for bit.
            While `optimise` runs, a helper thread draws its standard normals, in blocks of
            iterations: do not use it elsewhere meanwhile; after an early stop it may have
            advanced further than the iterations done needed.
        bounds: The environment (xmin, ymin, xmax, ymax), [m]; every waypoint is kept inside.
        fixed: m, the last waypoint of the fixed prefix, in [0, N - 3] (0: only the start).
        snapshots: Iterations in [0, settings.iterations] at which to keep a copy of the path.
        callback: Called with an `IterLog` after every update.

    Returns:
        The final path, why the run stopped, the cost and step traces and the snapshots.

    Raises:
        ValueError: On a bad `initial`, `bounds`, `fixed` or `snapshots` (before any iteration),
            or when `cost` returns the wrong shape or a non-finite value.
        TypeError: If `rng` is not a `numpy.random.Generator`.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng is a {type(rng).__name__}: must be a numpy.random.Generator")
    path = _validated_path(initial, bounds)
    first = _validated_fixed(fixed, path.shape[0]) + 1
    wanted = _validated_snapshots(snapshots, settings.iterations)
    n_waypoints, K = path.shape[0], settings.rollouts
    n = n_waypoints - 1 - first
    matrices = smoothing_matrices(n_waypoints - first + 1)
    # Rows of a (2K, n) standard-normal draw times L^T are samples of N(0, R^-1 / divisor).
    noise_factor_t = matrices.noise_factor.T / math.sqrt(settings.noise_divisor)
    smoothing_t = np.ascontiguousarray(matrices.M.T)
    box = np.array(bounds, dtype=float)
    minmax = settings.weighting == "minmax"
    theta = path[first:-1].T.copy()
    eps = np.empty((K, 2, n))
    Z = np.empty((K, n))
    weighted = np.empty((2, n))
    costs = np.empty(settings.iterations)
    steps = np.empty(settings.iterations)
    kept = {0: path.copy()} if 0 in wanted else {}
    status, iteration = Status.COMPLETED, 0

    with _NoiseAhead(rng, noise_factor_t, K, settings.iterations) as noises:
        while iteration < settings.iterations:
            paths = np.empty((K + 1, n_waypoints, 2))
            stomp_kernels.rollouts(theta, noises.next(), box, path, first, paths, eps)
            F = _evaluated(cost, paths)
            if not stomp_kernels.shifted_costs(F, first, minmax, settings.temperature, Z):
                raise ValueError(f"cost returned a non-finite value at iteration {iteration + 1}")
            costs[iteration] = F[K].sum()
            # numpy's exp and sum, for their roundings: see _NoiseAhead on why numpy stays.
            np.exp(Z, out=Z)
            stomp_kernels.weighted_noise(Z, Z.sum(axis=0), eps, weighted)
            step = stomp_kernels.apply_update(theta, weighted @ smoothing_t, box, path, first)
            steps[iteration] = step
            iteration += 1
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


NOISE_THREAD_MIN_ITERATIONS = 500
"""A run of at least this many iterations draws its noise in a helper thread (`_NoiseAhead`);
a shorter one (a closed loop's 100-iteration replan) draws the same blocks in the calling
thread: there the helper's start, hand-offs and join cost more wall time than the overlap
saves (measured on the closed loops' replans, docs/method.md section 10)."""


class _NoiseAhead:
    """Each iteration's noise eps = z L^T / sqrt(divisor), made a block ahead in a helper thread
    (for runs of at least `NOISE_THREAD_MIN_ITERATIONS`; shorter ones draw the same blocks in
    the calling thread, when they are needed: the same numbers either way).

    The noise does not depend on the path, so a helper thread can draw the standard normals
    (numpy's generator: the largest single cost of an iteration) and multiply them while the
    loop evaluates the cost; numpy releases the GIL for both. Only the helper uses the
    generator, block after block in iteration order, so the stream is the one a plain loop
    would draw: one draw of shape (B, K, 2, n) is the same as B draws of (K, 2, n).

    The product stays a BLAS call per iteration, and exp and two sums in the loop numpy's: a
    compiled loop would be slower here, and would match their roundings only for some shapes
    (OpenBLAS picks its kernel by shape; numpy's exp is Intel SVML's on this project's
    reference machine, libm's elsewhere), so the plans would not keep the bits of the numpy
    loop they were made with (docs/method.md section 13).
    """

    def __init__(self, rng: np.random.Generator, noise_factor_t: np.ndarray, K: int,
                 iterations: int):
        self._rng, self._factor, self._K = rng, noise_factor_t, K
        n = noise_factor_t.shape[0]
        # Blocks of about 0.5 MB: a short replan waits for little before its first iteration.
        self._block = max(1, min(iterations, 2**16 // (K * 2 * n)))
        self._left = iterations
        self._pool = (concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="stomp-noise")
                      if iterations >= NOISE_THREAD_MIN_ITERATIONS else None)
        self._next_block = self._submit()
        self._current: np.ndarray = np.empty((0, K, 2, n))
        self._used = 0

    def _submit(self) -> concurrent.futures.Future[np.ndarray] | None:
        size = min(self._block, self._left)
        self._left -= size
        if not size:
            return None
        if self._pool is not None:
            return self._pool.submit(self._draw, size)
        drawn: concurrent.futures.Future[np.ndarray] = concurrent.futures.Future()
        drawn.set_result(self._draw(size))
        return drawn

    def _draw(self, size: int) -> np.ndarray:
        n = self._factor.shape[0]
        z = self._rng.standard_normal((size, self._K, 2, n))
        # A stacked matmul is one BLAS product of shape (2K, n) per iteration, as the numpy
        # loop had, in one call: the helper takes the GIL twice per block, not once per product.
        return np.matmul(z.reshape(size, 2 * self._K, n), self._factor).reshape(z.shape)

    def next(self) -> np.ndarray:
        """The noise of the next iteration, shape (K, 2, n), [m]."""
        if self._used == len(self._current):
            assert self._next_block is not None, "more iterations than announced"
            self._current, self._used = self._next_block.result(), 0
            self._next_block = self._submit()
        self._used += 1
        return self._current[self._used - 1]

    def __enter__(self) -> _NoiseAhead:
        return self

    def __exit__(self, *_: object) -> None:
        # The generator is the caller's again only once the helper has finished with it.
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)


def _evaluated(cost: Callable[[np.ndarray], np.ndarray], paths: np.ndarray) -> np.ndarray:
    """Calls `cost` on paths (K + 1, N, 2); checks it returned shape (K + 1, N)."""
    F = np.asarray(cost(paths), dtype=float)
    if F.shape != paths.shape[:2]:
        raise ValueError(f"cost returned shape {F.shape}: must be {paths.shape[:2]}")
    return np.ascontiguousarray(F)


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


def _validated_fixed(fixed: int, n_waypoints: int) -> int:
    """Returns `fixed` after checking it leaves at least one free waypoint."""
    if (
        not isinstance(fixed, Integral)
        or isinstance(fixed, bool)
        or not 0 <= fixed <= n_waypoints - 3
    ):
        raise ValueError(f"fixed = {fixed!r}: must be an integer in [0, {n_waypoints - 3}]")
    return int(fixed)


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
