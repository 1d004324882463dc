"""The DUBIOUS per-waypoint cost F for K rollouts at once (docs/method.md section 5, paper eqs.
7, 10, 11).

The planner evaluates F on K x N waypoints for every observer at every STOMP iteration, so this
is the hot loop: one numba kernel, compiled once and cached on disk. It does no geometry: what
each observer sees comes from the visibility stage (`visibility.masks`) and the goal distances
from `distances.goal_sq_distances`, so the planner, the scores and the live beliefs share one
definition of each.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numba
import numpy as np

from dubious_sim.observers import teams
from dubious_sim.observers.belief import remaining_steps
from dubious_sim.world.scenario import NORMALIZATIONS, Scenario


@dataclass(frozen=True)
class CostModel:
    """The scenario's motives and goals packed into plain arrays for the kernel."""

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
        alpha: +1 (decoy strategy) or -1 (ambiguous strategy) (docs/method.md section 5).
        normalize: "count" (paper eq. 11) or "motive" (the authors' code).
    """
    if normalize not in NORMALIZATIONS:
        raise ValueError(f"normalize = {normalize!r}: expected one of {', '.join(NORMALIZATIONS)}")
    # A team counts as one observer of its motive in place of its members (docs/method.md
    # section 20); `dubious_cost` then takes `teams.team_masks`.
    members = teams.in_team(scenario)
    observers = [o for o, member in zip(scenario.observers, members, strict=True)
                 if not member] + list(scenario.teams)
    decoy = scenario.decoy_index
    targets, weights = [], []
    for o in observers:
        if o.motive >= 0.0:
            targets.append(scenario.true_index)
            weights.append(o.motive)
        else:
            if decoy is None:
                raise ValueError(f"observer {o.name!r} is negative but the scenario has no decoy")
            targets.append(decoy)
            weights.append(alpha * abs(o.motive))
    return CostModel(
        log_prior=scenario.log_prior,
        targets=np.array(targets, dtype=np.int64),
        weights=np.array(weights, dtype=float),
        divisors=np.array([1.0 if normalize == "count" else abs(o.motive) for o in observers]),
    )


@functools.lru_cache(maxsize=16)
def _remaining(n_waypoints: int) -> np.ndarray:
    """r_j for N waypoints, computed once per N (read-only: it is shared)."""
    r = remaining_steps(n_waypoints)
    r.flags.writeable = False
    return r


@dataclass(frozen=True)
class KnownPrefix:
    """What a fixed prefix shared by every path gives the cost, computed once (`known_prefix`):
    a closed loop's replan keeps waypoints 0..m of every rollout as the robot drove them."""

    beliefs: np.ndarray
    """b_o[G_target] at each prefix waypoint j < P, shape (O, P); where o does not see q_j,
    unused."""
    first: np.ndarray
    """d_G(q_f)^2 / (2 r_f) at o's first visible prefix waypoint f, shape (O, n); rows of
    observers that see no prefix waypoint unused."""


_NO_PREFIX = KnownPrefix(np.empty((0, 0)), np.empty((0, 0)))


def known_prefix(model: CostModel, visible: np.ndarray, sq_distances: np.ndarray,
                 n_waypoints: int) -> KnownPrefix:
    """The prefix's part of the cost for `dubious_cost(..., prefix=)`.

    Args:
        model: from `cost_model`.
        visible: which observer sees which prefix waypoint, bool, shape (O, P).
        sq_distances: of the prefix waypoints to every goal, shape (P, n), [m^2].
        n_waypoints: N, of the whole paths the cost will see.
    """
    visible = np.ascontiguousarray(visible, dtype=np.bool_)
    sq_distances = np.ascontiguousarray(sq_distances, dtype=float)
    n_obs, n_goals = len(model.targets), len(model.log_prior)
    if visible.ndim != 2 or visible.shape[0] != n_obs or visible.shape[1] > n_waypoints:
        raise ValueError(f"visible: shape {visible.shape}; expected ({n_obs}, P <= N)")
    if sq_distances.shape != (visible.shape[1], n_goals):
        raise ValueError(f"sq_distances: shape {sq_distances.shape}; expected "
                         f"{(visible.shape[1], n_goals)}")
    beliefs = np.zeros(visible.shape)
    first = np.zeros((n_obs, n_goals))
    _prefix_beliefs(visible, sq_distances, model.log_prior, model.targets,
                    _remaining(n_waypoints), beliefs, first)
    return KnownPrefix(beliefs, first)


def dubious_cost(model: CostModel, visible: np.ndarray, sq_distances: np.ndarray, *,
                 prefix: KnownPrefix | None = None) -> np.ndarray:
    """Per-waypoint DUBIOUS cost F (docs/method.md section 5).

    Args:
        model: from `cost_model`.
        visible: which observer sees which waypoint, bool, shape (O, K, N) (`visibility.masks`).
        sq_distances: squared distance of every waypoint to every goal, shape (K, N, n), [m^2]
            (`distances.goal_sq_distances`); with `prefix` (P waypoints), of waypoints P..N-1
            only, shape (K, N - P, n).
        prefix: waypoints 0..P-1 shared by every path, from `known_prefix`: their beliefs are
            taken from it instead of computed again (the same numbers, bit for bit).

    Returns:
        F, shape (K, N); 0 where no observer sees the waypoint.
    """
    visible = np.asarray(visible, dtype=np.bool_)
    sq_distances = np.asarray(sq_distances, dtype=float)
    prefix = _NO_PREFIX if prefix is None else prefix
    n_obs, n_goals = len(model.targets), len(model.log_prior)
    if visible.ndim != 3 or visible.shape[0] != n_obs:
        raise ValueError(f"visible: shape {visible.shape}; expected ({n_obs}, K, N)")
    known = prefix.beliefs.shape[1]
    if prefix is not _NO_PREFIX and (prefix.beliefs.shape[0] != n_obs
                                     or not 0 < known < visible.shape[2]):
        raise ValueError(f"prefix: beliefs of shape {prefix.beliefs.shape}; expected "
                         f"({n_obs}, P), 0 < P < {visible.shape[2]}")
    expected = (visible.shape[1], visible.shape[2] - known, n_goals)
    if sq_distances.shape != expected:
        raise ValueError(f"sq_distances: shape {sq_distances.shape}; expected {expected}")
    first = prefix.first if known else np.empty((n_obs, n_goals))
    return _cost_serial(np.ascontiguousarray(visible), np.ascontiguousarray(sq_distances),
                        model.log_prior, model.targets, model.weights, model.divisors,
                        _remaining(visible.shape[2]), np.ascontiguousarray(prefix.beliefs),
                        np.ascontiguousarray(first))


@numba.njit(cache=True, nogil=True, inline="always")
def _belief(first_cost, sq, two_r_j, log_prior, target, logits):  # pragma: no cover - compiled
    """b[G_target] at a visible waypoint of squared goal distances `sq` (n,), given the
    first visible waypoint's `first_cost` (docs/method.md section 3): b[G] ∝ P(G)
    exp(C*_G(f) - C*_G(j)), C*_G(j) = d_G(q_j)^2 / (2 r_j). In log space relative to the target:
    b = 1 / sum_G exp(l_G - l_target), one exp fewer than a softmax, and an overflow only gives
    b = 1 / inf = 0, the right limit, never NaN."""
    n_goals = log_prior.shape[0]
    for g in range(n_goals):
        logits[g] = first_cost[g] - sq[g] / two_r_j + log_prior[g]
    z = 1.0
    for g in range(n_goals):
        if g != target:
            z += np.exp(logits[g] - logits[target])
    return 1.0 / z


@numba.njit(cache=True, nogil=True)
def _prefix_beliefs(visible, sq_distances, log_prior, targets, remaining, beliefs,
                    first):  # pragma: no cover - compiled
    """`known_prefix`'s numbers: `_cost_rows`' own, for one path's prefix."""
    n_obs, n_steps = visible.shape
    n_goals = log_prior.shape[0]
    logits = np.empty(n_goals)
    two_r = 2.0 * remaining
    for o in range(n_obs):
        seen_any = False
        for j in range(n_steps):
            if not visible[o, j]:
                continue
            if not seen_any:
                for g in range(n_goals):
                    first[o, g] = sq_distances[j, g] / two_r[j]
                seen_any = True
            beliefs[o, j] = _belief(first[o], sq_distances[j], two_r[j], log_prior,
                                    targets[o], logits)


def _cost_rows(visible, sq_distances, log_prior, targets, weights, divisors,
               remaining, known, known_first):  # pragma: no cover - compiled
    n_obs, n_paths, n_steps = visible.shape
    n_goals = log_prior.shape[0]
    n_known = known.shape[1]  # waypoints 0..n_known-1: their beliefs are given
    total = np.zeros((n_paths, n_steps))
    norm = np.zeros(n_steps)
    first_cost = np.empty(n_goals)
    logits = np.empty(n_goals)
    two_r = 2.0 * remaining
    for k in range(n_paths):
        norm[:] = 0.0
        row = total[k]
        for o in range(n_obs):
            seen = visible[o, k]
            visible_steps = 0
            for j in range(n_steps):
                visible_steps += seen[j]
            if visible_steps == 0:
                continue
            target, weight, divisor = targets[o], weights[o], divisors[o]
            rank = 0
            numerator = 0.0
            denominator = 0.0
            for j in range(n_steps):
                if not seen[j]:
                    continue
                if j < n_known:
                    if rank == 0:
                        for g in range(n_goals):
                            first_cost[g] = known_first[o, g]
                    belief = known[o, j]
                else:
                    sq = sq_distances[k, j - n_known]
                    if rank == 0:
                        for g in range(n_goals):
                            first_cost[g] = sq[g] / two_r[j]
                    belief = _belief(first_cost, sq, two_r[j], log_prior, target, logits)
                # docs/method.md section 5: minus the running weighted legibility, w_s = T_o - s.
                w = visible_steps - rank
                numerator += w * belief
                denominator += w
                row[j] -= weight * numerator / denominator
                norm[j] += divisor
                rank += 1
        for j in range(n_steps):
            row[j] = row[j] / norm[j] if norm[j] > 0.0 else 0.0
    return total


# One thread: the paper's batches (101 x 40 x 2) are too small for a thread pool to pay off, and
# `run` forks a process for the baselines, which an OpenMP pool would not survive.
_cost_serial = numba.njit(cache=True, nogil=True)(_cost_rows)


def path_length_cost(model: CostModel, visible: np.ndarray, paths: np.ndarray,
                     weight: float) -> np.ndarray:
    """The efficiency term of the per-waypoint cost (docs/method.md section 5).

    Waypoint j carries `weight * P_j / D(j)`, P_j = 1/4 (|q_j - q_{j-1}|^2 + |q_{j+1} - q_j|^2)
    (one end segment at the endpoints): half the squared lengths of the segments it moves, so
    that sum_j P_j = 1/2 sum_s |q_s - q_{s-1}|^2 is the Dragan path cost C(xi) the authors weight
    by alpha_pathlength. D(j) is the observers' divisor, 1 where no observer sees q_j (as the
    authors' `sum_obs_view`). The authors' code adds the prefix cost C(xi[:j]) instead, which
    STOMP's per-waypoint weighting credits to waypoints that do not move it; method.md section
    5 gives the measured difference.

    Args:
        model: from `cost_model`.
        visible: which observer sees which waypoint, bool, shape (O, K, N).
        paths: shape (K, N, 2), [m].
        weight: the `planner.path_length_weight`, >= 0.

    Returns:
        shape (K, N), [m^2].
    """
    paths = np.asarray(paths, dtype=float)
    half = 0.25 * np.sum(np.diff(paths, axis=1) ** 2, axis=2)  # (K, N - 1)
    share = np.zeros(paths.shape[:2])
    share[:, 1:] += half
    share[:, :-1] += half
    divisor = np.tensordot(model.divisors, np.asarray(visible, dtype=float), axes=(0, 0))
    divisor = np.where(divisor > 0.0, divisor, 1.0)
    return weight * share / divisor
