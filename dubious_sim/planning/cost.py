"""The DUBIOUS per-waypoint cost F for K rollouts at once (SPEC 4, paper eqs. 10-13).

The planner evaluates F on K x N waypoints for every observer at every STOMP iteration, so this
is the hot loop: one numba kernel, compiled once and cached on disk. No shapely inside; the
point-in-polygon test repeats `visibility.in_polygon`'s arithmetic exactly, so the planner and
the scores agree on every boundary point.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from dubious_sim.observers.belief import remaining_steps
from dubious_sim.observers.visibility import edge_tolerance, is_box
from dubious_sim.world.scenario import NORMALIZATIONS, Scenario


@dataclass(frozen=True)
class CostModel:
    """The scenario packed into plain arrays for the kernel."""

    polygons: np.ndarray
    """Region vertices per observer, zero-padded, shape (O, V_max, 2), [m]."""
    vertex_counts: np.ndarray
    """Vertices used per observer, int, shape (O,)."""
    tolerances: np.ndarray
    """On-edge tolerance per observer, shape (O,), [m] (see `visibility.edge_tolerance`)."""
    boxes: np.ndarray
    """Bounding box widened by the tolerance per observer, (O, 4) [xmin, ymin, xmax, ymax]."""
    is_box: np.ndarray
    """True where the region is an axis-aligned rectangle (the box test alone decides), (O,)."""
    goals: np.ndarray
    """Goal positions, shape (n, 2), [m]."""
    log_prior: np.ndarray
    """log P(G), shape (n,)."""
    targets: np.ndarray
    """Target goal g_o per observer: G_R if M_o >= 0, else G_D, int, shape (O,)."""
    weights: np.ndarray
    """a_o per observer: M_o if M_o >= 0, else alpha |M_o|, shape (O,)."""
    divisors: np.ndarray
    """Each observer's share of D(j): 1 ("count") or |M_o| ("motive"), shape (O,)."""


def cost_model(scenario: Scenario, *, alpha: float, normalize: str) -> CostModel:
    """Pack a scenario for `dubious_cost`.

    Args:
        scenario: goals, observers, prior.
        alpha: +1 (decoy strategy) or -1 (ambiguous strategy) (SPEC 4).
        normalize: "count" (paper eq. 13) or "motive" (the authors' code).
    """
    if normalize not in NORMALIZATIONS:
        raise ValueError(f"normalize = {normalize!r}: expected one of {', '.join(NORMALIZATIONS)}")
    observers = scenario.observers
    v_max = max(len(o.region) for o in observers)
    polygons = np.zeros((len(observers), v_max, 2))
    for i, o in enumerate(observers):
        polygons[i, : len(o.region)] = o.region_array
    decoy = scenario.decoy_index
    targets, weights = [], []
    for o in observers:
        if o.positive:
            targets.append(scenario.true_index)
            weights.append(o.motive)
        else:
            if decoy is None:
                raise ValueError(f"observer {o.name!r} is negative but the scenario has no decoy")
            targets.append(decoy)
            weights.append(alpha * abs(o.motive))
    tolerances = np.array([edge_tolerance(o.region_array) for o in observers])
    lows = np.array([o.region_array.min(axis=0) for o in observers]) - tolerances[:, None]
    highs = np.array([o.region_array.max(axis=0) for o in observers]) + tolerances[:, None]
    return CostModel(
        polygons=polygons,
        vertex_counts=np.array([len(o.region) for o in observers], dtype=np.int64),
        tolerances=tolerances,
        boxes=np.hstack([lows, highs]),
        is_box=np.array([is_box(o.region_array) for o in observers]),
        goals=scenario.goal_positions,
        log_prior=scenario.log_prior,
        targets=np.array(targets, dtype=np.int64),
        weights=np.array(weights, dtype=float),
        divisors=np.array([1.0 if normalize == "count" else abs(o.motive) for o in observers]),
    )


def dubious_cost(model: CostModel, paths: np.ndarray, *,
                 sq_distances: np.ndarray | None = None) -> np.ndarray:
    """Per-waypoint DUBIOUS cost F (SPEC 4).

    Args:
        model: from `cost_model`.
        paths: rollouts, shape (K, N, 2), [m].
        sq_distances: d_G(q)^2 per waypoint and goal, shape (K, N, n), [m^2]
            (`distances.goal_sq_distances`; geodesic around obstacles); None: Euclidean,
            computed inside the kernel.

    Returns:
        F, shape (K, N); 0 where no observer sees the waypoint.
    """
    paths = np.ascontiguousarray(paths, dtype=float)
    remaining = remaining_steps(paths.shape[1])
    given = sq_distances is not None
    sq = np.ascontiguousarray(sq_distances, dtype=float) if given else np.zeros((1, 1, 1))
    return _cost_serial(paths, model.polygons, model.vertex_counts, model.tolerances,
                        model.boxes, model.is_box, model.goals, model.log_prior, model.targets,
                        model.weights, model.divisors, remaining, sq, given)


@numba.njit(cache=True)
def _in_polygon(px, py, poly, count, tol):  # pragma: no cover - compiled
    # Same arithmetic, in the same order, as visibility.in_polygon past its box test.
    tol2 = tol * tol
    inside = False
    on_edge = False
    for e in range(count):
        ax, ay = poly[e, 0], poly[e, 1]
        f = e + 1 if e + 1 < count else 0
        bx, by = poly[f, 0], poly[f, 1]
        ex, ey = bx - ax, by - ay
        rx, ry = px - ax, py - ay
        if ey != 0.0:
            if ((ay > py) != (by > py)) and (rx < ry * (ex / ey)):
                inside = not inside
        length2 = ex * ex + ey * ey
        s = min(max((rx * ex + ry * ey) / length2, 0.0), 1.0) if length2 > 0.0 else 0.0
        dx, dy = rx - s * ex, ry - s * ey
        if dx * dx + dy * dy <= tol2:
            on_edge = True
    return inside or on_edge


def _cost_rows(paths, polygons, counts, tolerances, boxes, rectangles, goals, log_prior,
               targets, weights, divisors, remaining, sq, given):  # pragma: no cover
    n_paths, n_steps = paths.shape[0], paths.shape[1]
    n_obs, n_goals = polygons.shape[0], goals.shape[0]
    total = np.zeros((n_paths, n_steps))
    for k in range(n_paths):
        norm = np.zeros(n_steps)
        seen = np.zeros(n_steps, dtype=np.bool_)
        first_cost = np.empty(n_goals)
        logits = np.empty(n_goals)
        for o in range(n_obs):
            visible_steps = 0
            xmin, ymin, xmax, ymax = boxes[o, 0], boxes[o, 1], boxes[o, 2], boxes[o, 3]
            for j in range(n_steps):
                px, py = paths[k, j, 0], paths[k, j, 1]
                # The same rules as visibility.in_polygon: widened box first, and for an
                # axis-aligned rectangle the box alone decides.
                seen[j] = xmin <= px <= xmax and ymin <= py <= ymax and (
                    rectangles[o] or _in_polygon(px, py, polygons[o], counts[o], tolerances[o]))
                visible_steps += seen[j]
            if visible_steps == 0:
                continue
            target = targets[o]
            rank = 0
            numerator = 0.0
            denominator = 0.0
            for j in range(n_steps):
                if not seen[j]:
                    continue
                # SPEC 2: b[G] ∝ P(G) exp(C*_G(f) - C*_G(j)). In log space relative to the
                # target: b = 1 / sum_G exp(l_G - l_target), one exp fewer than a softmax, and an
                # overflow only gives b = 1 / inf = 0, the right limit, never NaN.
                for g in range(n_goals):
                    if given:
                        c = sq[k, j, g] / (2.0 * remaining[j])
                    else:
                        dx = paths[k, j, 0] - goals[g, 0]
                        dy = paths[k, j, 1] - goals[g, 1]
                        c = (dx * dx + dy * dy) / (2.0 * remaining[j])
                    if rank == 0:
                        first_cost[g] = c
                    logits[g] = first_cost[g] - c + log_prior[g]
                z = 1.0
                for g in range(n_goals):
                    if g != target:
                        z += np.exp(logits[g] - logits[target])
                belief = 1.0 / z
                # SPEC 4: minus the running weighted legibility, w_s = T_o - s.
                w = visible_steps - rank
                numerator += w * belief
                denominator += w
                total[k, j] -= weights[o] * numerator / denominator
                norm[j] += divisors[o]
                rank += 1
        for j in range(n_steps):
            total[k, j] = total[k, j] / norm[j] if norm[j] > 0.0 else 0.0
    return total


# One thread: the paper's batches (101 x 40 x 2) are too small for a thread pool to pay off, and
# `run` forks a process for the baselines, which an OpenMP pool would not survive.
_cost_serial = numba.njit(cache=True, nogil=True)(_cost_rows)
