"""Teams: observers who pool what they saw and are scored as one observer (docs/method.md
section 20).

A team's belief after step j is the pool of its members' beliefs after step j, each member
having seen what it saw (a member that has seen nothing yet contributes the prior P(G)):

    log_linear:  b_T[G] ∝ prod_m b_m[G]^{w_m}        (normalised over the goals)
    linear:      b_T[G] = sum_m w_m b_m[G] / sum_m w_m

with w_m the trust weights. The team sees the union of its members' steps; before the first of
them its belief is the zero vector, as an observer's is. It is scored as one observer of its
own motive, and its members then count only through it (their own scores are still reported,
with no weight in J).

The scored parties of a scenario are its observers in file order followed by its teams: every
array with a leading "party" axis has O + T rows, the first O of them the observers'.
"""

from __future__ import annotations

import numpy as np

from dubious_sim.world.scenario import Scenario, Team

LOG_FLOOR = 1e-300
"""Log-linear pooling takes log(max(b, LOG_FLOOR)): a member certain a goal is impossible
(b = 0 after underflow) vetoes it without making every goal impossible."""


def member_indices(scenario: Scenario, team: Team) -> np.ndarray:
    """Indices of the team's members among the scenario's observers, shape (M,), int."""
    names = [o.name for o in scenario.observers]
    unknown = [m for m in team.members if m not in names]
    if unknown:  # a Python caller's record (the scenario file checks its own)
        raise ValueError(f"team {team.name!r}: member {unknown[0]!r} is not an observer "
                         f"(observers: {', '.join(names)})")
    return np.array([names.index(m) for m in team.members], dtype=np.int64)


def in_team(scenario: Scenario) -> np.ndarray:
    """True for each observer that belongs to a team, shape (O,), bool."""
    mask = np.zeros(len(scenario.observers), dtype=bool)
    for team in scenario.teams:
        mask[member_indices(scenario, team)] = True
    return mask


def party_names(scenario: Scenario) -> tuple[str, ...]:
    """The names of the scored parties: observers, then teams."""
    return tuple(o.name for o in scenario.observers) + tuple(t.name for t in scenario.teams)


def party_motives(scenario: Scenario) -> np.ndarray:
    """The motive each party counts with in J, shape (O + T,): a team's own, 0 for an
    observer in a team (it counts through the team), else the observer's."""
    own = np.where(in_team(scenario), 0.0, scenario.motives)
    return np.concatenate([own, [t.motive for t in scenario.teams]]).astype(float)


def scored_rows(scenario: Scenario) -> np.ndarray:
    """The parties J counts (observers outside every team, then the teams), indices into
    the O + T party axis, shape (P,), int."""
    outside = np.flatnonzero(~in_team(scenario))
    teams = len(scenario.observers) + np.arange(len(scenario.teams))
    return np.concatenate([outside, teams]).astype(np.int64)


def pool(beliefs: np.ndarray, visible: np.ndarray, prior: np.ndarray, *, rule: str,
         trust: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A team's beliefs from its members' (docs/method.md section 18).

    Args:
        beliefs: the members' beliefs, shape (M, ..., N, n), zero before each one's first
            visible step (`belief.goal_beliefs`).
        visible: the members' masks, shape (M, ..., N), bool.
        prior: P(G), normalised, shape (n,).
        rule: "log_linear" or "linear".
        trust: w_m, shape (M,), >= 0 with a positive sum.

    Returns:
        The team's beliefs (..., N, n), zero before its first visible step, and its mask
        (..., N), bool: the union of the members'.
    """
    beliefs = np.asarray(beliefs, dtype=float)
    visible = np.asarray(visible, dtype=bool)
    trust = np.asarray(trust, dtype=float)
    seen = np.logical_or.accumulate(visible, axis=-1)  # (M, ..., N): seen anything yet
    members = np.where(seen[..., None], beliefs, np.asarray(prior, dtype=float))
    w = trust.reshape((-1,) + (1,) * (members.ndim - 1))
    if rule == "linear":
        pooled = (w * members).sum(axis=0) / trust.sum()
    elif rule == "log_linear":
        logs = (w * np.log(np.maximum(members, LOG_FLOOR))).sum(axis=0)
        logs -= logs.max(axis=-1, keepdims=True)
        pooled = np.exp(logs)
        pooled /= pooled.sum(axis=-1, keepdims=True)
    else:
        raise ValueError(f"rule = {rule!r}: expected log_linear or linear")
    team_visible = visible.any(axis=0)
    team_seen = seen.any(axis=0)
    return np.where(team_seen[..., None], pooled, 0.0), team_visible


def with_teams(scenario: Scenario, beliefs: np.ndarray, visible: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """The observers' beliefs (O, ..., N, n) and masks (O, ..., N) with each team's appended:
    shapes (O + T, ..., N, n) and (O + T, ..., N); unchanged without teams."""
    if not scenario.teams:
        return beliefs, visible
    prior = np.exp(scenario.log_prior)
    rows_b, rows_v = [beliefs], [visible]
    for team in scenario.teams:
        idx = member_indices(scenario, team)
        b, v = pool(beliefs[idx], visible[idx], prior, rule=team.rule, trust=team.weights)
        rows_b.append(b[None])
        rows_v.append(v[None])
    return np.concatenate(rows_b), np.concatenate(rows_v)


def team_masks(scenario: Scenario, visible: np.ndarray) -> np.ndarray:
    """The scored parties' masks for the DUBIOUS cost: observers outside every team, then
    each team's union of its members', shape (P, ..., N), bool (the order of
    `scored_rows`)."""
    visible = np.asarray(visible, dtype=bool)
    if not scenario.teams:
        return visible
    rows = [visible[~in_team(scenario)]]
    rows += [visible[member_indices(scenario, t)].any(axis=0)[None] for t in scenario.teams]
    return np.concatenate(rows)
