"""Uncertain views (docs/method.md section 20): an observer with `edge_m = w > 0` sees a point
at depth d inside its view with probability min(1, d / w), independently per step.

`probabilities` gives p per observer and point (0 outside the view); `exact_dragan` the exact
expected legibility, decoy illegibility and ambiguous illegibility of the paper's observer
(Gauss-Legendre quadrature of a generating-function identity, compiled); `draw_masks` the
seeded Monte Carlo masks for every other case. `scores.evaluate` puts them together.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from dubious_sim.observers import view_model as view_model_
from dubious_sim.observers.view_model import ViewModel
from dubious_sim.world.polylines import distance_to_polyline
from dubious_sim.world.scenario import Scenario

MC_BOUND = 0.005
"""Half-width of the Monte Carlo estimate of any score in [0, 1], at confidence 1 - MC_DELTA."""
MC_DELTA = 0.05
"""The Hoeffding bound's failure probability."""
MC_DRAWS = math.ceil(math.log(2.0 / MC_DELTA) / (2.0 * MC_BOUND ** 2))
"""M: Hoeffding, P(|mean - E| >= eps) <= 2 exp(-2 M eps^2) for a [0, 1] score; 73 778."""
MC_CHUNK = 1024
"""Masks per chunk of the stream; chunk k is seeded by (SEED_STREAM, seed, k)."""
MC_ROWS = 16384
"""Masks x paths scored per call (memory: O x rows x N x n beliefs)."""
PLAN_DRAWS = 8
"""Masks the DUBIOUS cost is averaged over (the first of the stream, for every rollout)."""
SEED_STREAM = 20
"""Mixed into the scenario seed so the draws are their own stream."""


@dataclass(frozen=True)
class UncertainScores:
    """How the expected scores of an evaluation were made (docs/formats.md section 2)."""

    p: np.ndarray
    """Detection probability per observer and point, shape (O, ..., N), in [0, 1]."""
    method: tuple[str, ...]
    """Per observer (then team): "certain" (edge_m = 0, nothing drawn), "exact" or
    "monte_carlo"."""
    p_unseen: np.ndarray
    """Probability that the observer (team) sees nothing, shape (O [+ T], ...)."""
    expected_visible_steps: np.ndarray
    """E[T_o] = sum_j p_j, shape (O [+ T], ...)."""
    draws: int
    """M, the Monte Carlo masks per path (0 when no row was drawn)."""
    bound: float
    """Half-width of every drawn score's estimate at confidence 1 - MC_DELTA (0 if exact)."""


def bound(draws: int) -> float:
    """Hoeffding's half-width for the mean of `draws` scores in [0, 1] at confidence
    1 - MC_DELTA: sqrt(log(2 / MC_DELTA) / (2 M)); MC_BOUND at M = MC_DRAWS."""
    return math.sqrt(math.log(2.0 / MC_DELTA) / (2.0 * draws))


def uncertain(scenario: Scenario) -> bool:
    """True when some observer has edge_m > 0."""
    return any(o.edge_m > 0.0 for o in scenario.observers)


def probabilities(model: ViewModel, scenario: Scenario, points: np.ndarray,
                  visible: np.ndarray, times: np.ndarray | None) -> np.ndarray:
    """p = min(1, d / w) inside the view (`visible`), 0 outside; 1 inside for w = 0.

    d is the depth of the point: for a region the distance to its polygon's border, for a
    sensor the distance to its cone's border (the range arc and, below 360 deg, the two edge
    segments). Occlusion is not softened: an occluded point has p = 0, a visible one its
    depth in the cone.

    Args:
        model: `view_model(scenario)`.
        scenario: the observers.
        points: shape (..., N, 2), [m].
        visible: `model_masks(model, points, times=times)`, shape (O, ..., N).
        times: as for the masks.

    Returns:
        Shape (O, ..., N), float.
    """
    points = np.asarray(points, dtype=float)
    p = visible.astype(float)
    region_of = {int(r): k for k, r in enumerate(model.region_rows)}
    sensor_of = {int(r): k for k, r in enumerate(model.sensor_rows)}
    leading = points.shape[:-1]
    poses = None
    for o, observer in enumerate(scenario.observers):
        w = observer.edge_m
        if w <= 0.0:
            continue
        if o in region_of:
            k = region_of[o]
            depth = _polygon_depth(points, model.polygons[k, :model.counts[k]])
        else:
            if poses is None:
                poses = _poses(model, times, leading)
            depth = _cone_depth(points, poses[sensor_of[o]], model.ranges[sensor_of[o]],
                                model.half_sin[sensor_of[o]], model.half_cos[sensor_of[o]],
                                bool(model.full[sensor_of[o]]))
        p[o] = np.where(visible[o], np.minimum(1.0, np.maximum(depth, 0.0) / w), 0.0)
    return p


def _poses(model: ViewModel, times: np.ndarray | None, leading: tuple[int, ...]) -> np.ndarray:
    """Sensor poses per point, (S, ..., 4) broadcast to the points' leading shape."""
    timed = None
    if times is not None and model.moving:
        t = np.broadcast_to(np.asarray(times, dtype=float), leading).reshape(-1)
        timed = view_model_.sensor_poses(model.sensors, t).reshape(
            len(model.sensors), *leading, 4)
    if timed is None:
        timed = model.static_poses.reshape(len(model.sensors), *(1,) * len(leading), 4)
    return np.broadcast_to(timed, (len(model.sensors), *leading, 4))


def _polygon_depth(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Distance of points (..., 2) to the border of a polygon (V, 2), shape (...)."""
    ring = np.vstack([polygon, polygon[:1]])
    return distance_to_polyline(points.reshape(-1, 2), ring).reshape(points.shape[:-1])


def _cone_depth(points: np.ndarray, poses: np.ndarray, reach: float, half_sin: float,
                half_cos: float, full: bool) -> np.ndarray:
    """Distance of points (..., 2) inside a cone to its border: range arc and edge segments.

    poses: (..., 4) c_x, c_y, cos, sin of the heading per point."""
    dx, dy = points[..., 0] - poses[..., 0], points[..., 1] - poses[..., 1]
    depth = reach - np.sqrt(dx * dx + dy * dy)
    if full:
        return depth
    ch, sh = poses[..., 2], poses[..., 3]
    for sign in (1.0, -1.0):
        ux = ch * half_cos - sign * sh * half_sin
        uy = sh * half_cos + sign * ch * half_sin
        t = np.clip(dx * ux + dy * uy, 0.0, reach)
        ex, ey = dx - t * ux, dy - t * uy
        depth = np.minimum(depth, np.sqrt(ex * ex + ey * ey))
    return depth


@functools.lru_cache(maxsize=32)
def _nodes(n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1], exact for polynomials of degree <= N + 2."""
    t, w = np.polynomial.legendre.leggauss(n_steps // 2 + 2)
    return (t + 1.0) / 2.0, w / 2.0


def exact_dragan(p: np.ndarray, sq_distances: np.ndarray, remaining: np.ndarray,
                 log_prior: np.ndarray, true_index: int, decoy_index: int | None
                 ) -> np.ndarray:
    """Exact expected (legibility, illeg_decoy, illeg_ambiguous) of the paper's observer when
    step j is seen with probability p_j, independently (docs/method.md section 20).

    Args:
        p: shape (R, P, N), R observers, P paths.
        sq_distances: shape (P, N, n), [m^2].
        remaining: r_j, shape (P, N).
        log_prior: normalised log P(G), shape (n,).
        true_index, decoy_index: G_R and G_D (None: the decoy column is 0).

    Returns:
        Shape (R, P, 3).
    """
    x, w = _nodes(p.shape[-1])
    return _exact(np.ascontiguousarray(p, dtype=float), np.ascontiguousarray(sq_distances),
                  np.ascontiguousarray(remaining, dtype=float), log_prior, true_index,
                  -1 if decoy_index is None else decoy_index, x, w)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _exact(p, sq, remaining, log_prior, true_index, decoy_index, x, wq):  # pragma: no cover
    """The expectation of section 20: with f the first seen step, a seen step j > f weighs
    (1 + B_j) / (T (T + 1) / 2), B_j the seen steps after j; 1 / (T (T + 1)) =
    int_0^1 x^(T-1) (1 - x) dx turns the expectation over the independent steps into
    products of (1 - p_s + p_s x), integrated exactly by the quadrature (x, wq)."""
    n_obs, n_paths, n_steps = p.shape
    n_goals = log_prior.shape[0]
    n_nodes = x.shape[0]
    out = np.zeros((n_obs, n_paths, 3))
    suffix = np.empty((n_steps, n_nodes))     # prod_{s > j} (1 - p_s + p_s x)
    slope = np.empty((n_steps, n_nodes))      # sum_{s > j} p_s / (1 - p_s + p_s x)
    prefix = np.empty(n_nodes)
    cost_f = np.empty(n_goals)
    logits = np.empty(n_goals)
    for o in range(n_obs):
        for k in range(n_paths):
            pk = p[o, k]
            for q in range(n_nodes):
                suffix[n_steps - 1, q] = 1.0
                slope[n_steps - 1, q] = 0.0
            for j in range(n_steps - 2, -1, -1):
                for q in range(n_nodes):
                    factor = 1.0 - pk[j + 1] + pk[j + 1] * x[q]
                    suffix[j, q] = suffix[j + 1, q] * factor
                    slope[j, q] = slope[j + 1, q] + pk[j + 1] / factor
            unseen_before = 1.0
            leg, dec, amb = 0.0, 0.0, 0.0
            for f in range(n_steps):
                if pk[f] > 0.0:
                    for g in range(n_goals):
                        cost_f[g] = sq[k, f, g] / (2.0 * remaining[k, f])
                    for q in range(n_nodes):
                        prefix[q] = 1.0
                    a_leg, a_dec, a_amb = 0.0, 0.0, 0.0
                    for j in range(f, n_steps):
                        if j > f and pk[j] > 0.0:
                            integral = 0.0
                            for q in range(n_nodes):
                                xq = x[q]
                                integral += (wq[q] * (1.0 - xq) * xq * prefix[q] * suffix[j, q]
                                             * (1.0 + xq * slope[j, q]))
                            weight = 2.0 * pk[j] * integral
                        elif j == f:
                            integral = 0.0
                            for q in range(n_nodes):
                                integral += wq[q] * x[q] * suffix[f, q]
                            weight = 2.0 * integral
                        else:
                            weight = 0.0
                        if j > f:
                            for q in range(n_nodes):
                                prefix[q] *= 1.0 - pk[j] + pk[j] * x[q]
                        if weight == 0.0:
                            continue
                        # b(f, j): docs/method.md section 3 with f first and j latest seen.
                        peak = -np.inf
                        for g in range(n_goals):
                            logits[g] = cost_f[g] - sq[k, j, g] / (2.0 * remaining[k, j]) \
                                + log_prior[g]
                            peak = max(peak, logits[g])
                        total = 0.0
                        for g in range(n_goals):
                            logits[g] = np.exp(logits[g] - peak)
                            total += logits[g]
                        b_true = logits[true_index] / total
                        gap = 0.0
                        for g in range(n_goals):
                            gap += abs(b_true - logits[g] / total)
                        a_leg += weight * b_true
                        if decoy_index >= 0:
                            a_dec += weight * logits[decoy_index] / total
                        a_amb += weight * (1.0 - gap / n_goals)
                    first = unseen_before * pk[f]
                    leg += first * a_leg
                    dec += first * a_dec
                    amb += first * a_amb
                unseen_before *= 1.0 - pk[f]
                if unseen_before == 0.0:  # f was seen for certain: no later first sight
                    break
            out[o, k, 0] = leg
            out[o, k, 1] = dec
            out[o, k, 2] = amb + unseen_before  # nothing seen: illeg_ambiguous 1
    return out


def draw_masks(p: np.ndarray, seed: int, chunk: int, count: int) -> np.ndarray:
    """Chunk `chunk` of the Monte Carlo masks, `count` of them: step j of observer o seen iff
    u < p, u uniform from `default_rng([SEED_STREAM, seed, chunk])`, one u per (draw,
    observer, step) shared by every path of the batch (common random numbers: candidates are
    compared on the same draws).

    Args:
        p: shape (O, ..., N).
        seed: the scenario's planner seed.

    Returns:
        Shape (O, count, ..., N), bool.
    """
    n_obs, n_steps = p.shape[0], p.shape[-1]
    u = np.random.default_rng([SEED_STREAM, seed, chunk]).random((count, n_obs, n_steps))
    u = u.transpose(1, 0, 2).reshape(n_obs, count, *(1,) * (p.ndim - 2), n_steps)
    return u < p[:, None]
