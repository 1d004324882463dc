"""Repeated episodes against an observer that learns (docs/method.md section 19): the true
goal drawn each episode, the robot's plans made once per (true goal, strategy, decoy) and
reused, a learning observer mixing its Dragan belief with a nearest-neighbour vote over the
visible paths it saw before, and a fixed or a game-theoretic mixed policy."""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dubious_sim.errors import InputError
from dubious_sim.experiments import game as game_
from dubious_sim.observers import scores
from dubious_sim.planning import registry
from dubious_sim.planning.problem import Problem
from dubious_sim.world.scenario import Scenario

POLICIES = ("fixed", "mixed")
"""The robot's policies."""
OBSERVERS = ("learning",)
"""The observer kinds."""
MAX_EPISODES = 10_000
"""Episodes per policy, at most."""
RESAMPLED = 16
"""A visible path is resampled to this many points, evenly by arc length."""
SCALE_M = 0.5
"""s, the vote's distance scale [m]: a past path at distance d weighs exp(-(d / s)^2)."""
EXPERIENCE_K = 2.0
"""k: the vote weighs n / (n + k), n the summed weights of the past episodes."""
MAX_GAME_ENTRIES = 2_000_000
"""Rows x columns of the mixed policy's game, at most."""


@dataclass(frozen=True)
class Seen:
    """One plan as the learning observer sees it."""

    label: str
    """method:strategy:decoy, e.g. "dubious:decoy:G1"."""
    true_index: int
    """The goal the plan goes to."""
    path: np.ndarray | None
    """The visible waypoints resampled to `RESAMPLED` points, shape (RESAMPLED, 2), [m];
    None if the observer never saw the robot."""
    belief: np.ndarray
    """The observer's Dragan belief at its last sight (the prior if it saw nothing),
    shape (n,)."""


@dataclass(frozen=True)
class Episode:
    """One episode's row of episodes.csv."""

    episode: int
    true_goal: str
    plan: str
    guess: str
    p_true: float
    correct: int


@dataclass(frozen=True)
class Outcome:
    """One policy's episodes."""

    policy: str
    episodes: tuple[Episode, ...]
    value: float | None
    """The game's value (the observer's accuracy under optimal play) for "mixed"; else None."""
    mixture: dict[str, float]
    """Plan label (prefixed with the true goal, "G3/dubious:decoy:G1") -> probability of the
    plan given its goal; for "fixed", each goal's one plan at 1."""

    @property
    def correct(self) -> np.ndarray:
        """0/1 per episode, shape (E,)."""
        return np.array([e.correct for e in self.episodes], dtype=float)


def policies_of(text: str) -> tuple[str, ...]:
    """The policies of `--policy` ("fixed", "mixed" or "fixed,mixed").

    Raises:
        InputError: an unknown or repeated policy.
    """
    found = tuple(p.strip() for p in text.split(","))
    if not found or any(p not in POLICIES for p in found) or len(set(found)) != len(found):
        raise InputError(f"--policy {text!r}: expected fixed, mixed or fixed,mixed")
    return found


def check(episodes: int, observer: str) -> None:
    """Raises InputError for episodes outside 1..MAX_EPISODES or an unknown observer kind."""
    if not 1 <= episodes <= MAX_EPISODES:
        raise InputError(f"--episodes {episodes}: expected an integer in 1..{MAX_EPISODES}")
    if observer not in OBSERVERS:
        raise InputError(f"--observer {observer!r}: expected one of {', '.join(OBSERVERS)}")


def learner_index(s: Scenario, label: str) -> int:
    """The learning observer: the scenario's first negative-motive observer.

    Raises:
        InputError: the scenario has none.
    """
    for k, o in enumerate(s.observers):
        if o.motive < 0.0:
            return k
    raise InputError(f"{label}: observers: expected a negative-motive observer to learn")


def plan_choices(s: Scenario, policies: tuple[str, ...]) -> dict[str, list[tuple[str, str]]]:
    """Per true goal, the (strategy, decoy) plans the policies use: the fixed plan first (the
    scenario's strategy and decoy; the first other goal when the decoy is the true goal), then
    for "mixed" both strategies with every other goal as decoy."""
    out: dict[str, list[tuple[str, str]]] = {}
    for t in s.goal_names:
        others = [g for g in s.goal_names if g != t]
        decoy = s.decoy_goal if s.decoy_goal in others else others[0]
        strategy = s.strategy if s.strategy in ("decoy", "ambiguous") else "decoy"
        chosen = [(strategy, decoy)]
        if "mixed" in policies:
            chosen += [(st, d) for st in ("decoy", "ambiguous") for d in others
                       if (st, d) != chosen[0]]
        out[t] = chosen
    return out


def resampled(points: np.ndarray, count: int = RESAMPLED) -> np.ndarray:
    """Points (V, 2) resampled to `count` points evenly by arc length (a single point, or a
    path of no length, repeated)."""
    p = np.asarray(points, dtype=float)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
    if arc[-1] <= 0.0:
        return np.repeat(p[:1], count, axis=0)
    at = np.linspace(0.0, arc[-1], count)
    return np.stack([np.interp(at, arc, p[:, 0]), np.interp(at, arc, p[:, 1])], axis=1)


def seen_plans(s: Scenario, choices: dict[str, list[tuple[str, str]]], observer: int,
               progress: Callable[[str, int, int], None] | None = None
               ) -> dict[str, list[Seen]]:
    """Every chosen plan made once with the scenario's planner and seed, and scored
    (`scores.evaluate`) for the learning observer."""
    planner = registry.planner_for(s.planner.method)
    total = sum(len(c) for c in choices.values())
    out: dict[str, list[Seen]] = {}
    done = 0
    for t, pairs in choices.items():
        out[t] = []
        for strategy, decoy in pairs:
            target = dataclasses.replace(s, true_goal=t, strategy=strategy, decoy_goal=decoy)
            if progress is not None:
                progress(f"planning {t} {strategy} {decoy}", done, total)
            found = planner.plan(Problem(target, s.name), target.planner,
                                 np.random.default_rng(target.planner.seed), existing=dict)
            ev = scores.evaluate(target, found.waypoints)
            visible = ev.visible[observer]
            if visible.any():
                last = int(np.flatnonzero(visible)[-1])
                belief = ev.beliefs[observer][last]
                path = resampled(found.waypoints[visible])
            else:
                belief, path = _prior(s), None
            out[t].append(Seen(f"{s.planner.method}:{strategy}:{decoy}", target.true_index,
                               path, np.asarray(belief, dtype=float)))
            done += 1
    return out


def _prior(s: Scenario) -> np.ndarray:
    p = np.exp(s.log_prior - s.log_prior.max())
    return p / p.sum()


def goal_prior(s: Scenario) -> np.ndarray:
    """How often each goal is the true one: `[task] goal_prior` normalised, or uniform."""
    if s.goal_prior is None:
        return np.full(len(s.goals), 1.0 / len(s.goals))
    p = np.asarray(s.goal_prior, dtype=float)
    return p / p.sum()


def distance(a: np.ndarray | None, b: np.ndarray | None) -> float:
    """The mean distance between corresponding resampled points [m]; 0 between two unseen
    paths, infinite between a seen and an unseen one."""
    if a is None or b is None:
        return 0.0 if a is None and b is None else float("inf")
    return float(np.linalg.norm(a - b, axis=1).mean())


def learned_belief(belief: np.ndarray, path: np.ndarray | None,
                   history: list[tuple[np.ndarray | None, int]], *,
                   scale: float = SCALE_M, k: float = EXPERIENCE_K) -> np.ndarray:
    """The learning observer's belief (docs/method.md section 19):
    (1 - lam) b + lam v, v_g = sum_i w_i [g_i = g] / n, w_i = exp(-(d_i / scale)^2),
    n = sum_i w_i, lam = n / (n + k); b alone when n = 0 (nothing alike seen).

    Args:
        belief: the Dragan belief at its last sight, shape (n,).
        path: what it saw this episode, resampled (`resampled`), or None.
        history: the past episodes' (path, true goal index), oldest first.
    """
    b = np.asarray(belief, dtype=float)
    if not history:
        return b
    w = np.array([np.exp(-(distance(path, p) / scale) ** 2) for p, _ in history])
    n = float(w.sum())
    if n <= 0.0:
        return b
    vote = np.bincount([g for _, g in history], weights=w, minlength=b.size) / n
    lam = n / (n + k)
    return (1.0 - lam) * b + lam * vote


def classes(seen: dict[str, list[Seen]], scale: float = SCALE_M) -> dict[tuple[str, int], int]:
    """Plans the observer cannot tell apart: (goal, plan index) -> class, the connected
    components of plans at distance <= `scale`."""
    keys = [(t, j) for t, plans in seen.items() for j in range(len(plans))]
    parent = list(range(len(keys)))

    def root(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for a, b in itertools.combinations(range(len(keys)), 2):
        pa, pb = seen[keys[a][0]][keys[a][1]], seen[keys[b][0]][keys[b][1]]
        if distance(pa.path, pb.path) <= scale:
            parent[root(b)] = root(a)
    roots = sorted({root(i) for i in range(len(keys))})
    return {key: roots.index(root(i)) for i, key in enumerate(keys)}


def mixed_game(s: Scenario, seen: dict[str, list[Seen]]) -> tuple[game_.Game,
                                                                   list[tuple[int, ...]]]:
    """The game between plan choices (rows: a plan per true goal) and the observer's guesses
    (columns: a guess per class of look-alike plans, among the goals with a plan in it);
    payoff: the probability the guess is the true goal. Returns the solved game and the rows.

    Raises:
        InputError: the game exceeds `MAX_GAME_ENTRIES`.
    """
    prior = goal_prior(s)
    cls = classes(seen)
    goals = list(seen)
    n_classes = max(cls.values()) + 1
    options = [sorted({s.goal_names.index(t) for (t, _), c in cls.items() if c == k})
               for k in range(n_classes)]
    n_rows = int(np.prod([len(seen[t]) for t in goals]))
    n_cols = int(np.prod([len(o) for o in options]))
    if n_rows * n_cols > MAX_GAME_ENTRIES:
        raise InputError(f"{s.name}: the mixed policy's game has {n_rows} x {n_cols} entries, "
                         f"over {MAX_GAME_ENTRIES}: use fewer goals")
    rows = list(itertools.product(*[range(len(seen[t])) for t in goals]))
    cols = list(itertools.product(*options))
    A = np.zeros((len(rows), len(cols)))
    for r, row in enumerate(rows):
        for c, guesses in enumerate(cols):
            A[r, c] = sum(prior[s.goal_names.index(t)]
                          for t, j in zip(goals, row, strict=True)
                          if guesses[cls[(t, j)]] == s.goal_names.index(t))
    return game_.solve(A), rows


def run(s: Scenario, seen: dict[str, list[Seen]], policy: str, episodes: int, seed: int,
        progress: Callable[[str, int, int], None] | None = None) -> Outcome:
    """`episodes` episodes of `policy`: the true goal from `goal_prior` (a generator seeded
    [seed, 0], the same for every policy), the plan from the policy (a generator seeded
    [seed, 1]), the learning observer's guess from what it has seen."""
    goals = list(seen)
    prior = goal_prior(s)
    value = None
    if policy == "fixed":
        marginal = {t: np.eye(len(seen[t]))[0] for t in goals}
    else:
        solved, rows = mixed_game(s, seen)
        value = solved.value
        marginal = {t: np.zeros(len(seen[t])) for t in goals}
        for p, row in zip(solved.rows, rows, strict=True):
            for t, j in zip(goals, row, strict=True):
                marginal[t][j] += p
        marginal = {t: m / m.sum() for t, m in marginal.items()}
    draw_goal = np.random.default_rng([seed, 0])
    draw_plan = np.random.default_rng([seed, 1])
    history: list[tuple[np.ndarray | None, int]] = []
    rows_out = []
    for e in range(episodes):
        t = s.goal_names[int(draw_goal.choice(len(prior), p=prior))]
        j = int(draw_plan.choice(len(seen[t]), p=marginal[t])) if policy == "mixed" else 0
        plan = seen[t][j]
        belief = learned_belief(plan.belief, plan.path, history)
        guess = int(np.argmax(belief))
        rows_out.append(Episode(e + 1, t, plan.label, s.goal_names[guess],
                                float(belief[plan.true_index]),
                                int(guess == plan.true_index)))
        history.append((plan.path, plan.true_index))
        if progress is not None and ((e + 1) % max(1, episodes // 20) == 0 or e + 1 == episodes):
            progress(f"{policy} episodes", e + 1, episodes)
    mixture = {f"{t}/{seen[t][j].label}": float(marginal[t][j])
               for t in goals for j in range(len(seen[t])) if marginal[t][j] > 0.0}
    return Outcome(policy, tuple(rows_out), value, mixture)
