"""Small zero-sum matrix games solved exactly as a linear programme by the simplex method
(docs/method.md section 19): the robot chooses a row and pays the entry, the observer chooses
a column and gains it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TOLERANCE = 1e-12
"""Reduced costs and pivots smaller than this are taken as zero."""
MAX_PIVOTS = 100_000
"""The simplex stops with an error past this many pivots (Bland's rule never cycles)."""


@dataclass(frozen=True)
class Game:
    """A solved zero-sum game."""

    value: float
    """The game's value: what the row player pays under optimal play, in the payoff's unit."""
    rows: np.ndarray
    """The row (minimising) player's optimal mixed strategy, shape (R,), summing to 1."""
    columns: np.ndarray
    """The column (maximising) player's optimal mixed strategy, shape (C,), summing to 1."""


def solve(payoff: np.ndarray) -> Game:
    """The value and optimal strategies of the game whose row player minimises `payoff`.

    The payoff is shifted to P = A - min(A) + 1 >= 1; with w = x / v the row player's problem
    min v s.t. P^T x <= v 1, sum x = 1, x >= 0 becomes max sum w s.t. P^T w <= 1, w >= 0,
    solved by the simplex method from the slack basis with Bland's rule; the column player's
    strategy is the dual (the reduced costs of the slacks).

    Args:
        payoff: shape (R, C), finite.

    Raises:
        ValueError: an empty or non-finite matrix, or the simplex not ending.
    """
    A = np.asarray(payoff, dtype=float)
    if A.ndim != 2 or A.size == 0 or not np.all(np.isfinite(A)):
        raise ValueError(f"payoff: expected a finite, non-empty (R, C) matrix, got {A.shape}")
    shift = 1.0 - A.min()
    P = A + shift
    n_rows, n_cols = P.shape
    # Tableau: one constraint row per column of the game, the objective (negated) last.
    T = np.zeros((n_cols + 1, n_rows + n_cols + 1))
    T[:n_cols, :n_rows] = P.T
    T[:n_cols, n_rows:n_rows + n_cols] = np.eye(n_cols)
    T[:n_cols, -1] = 1.0
    T[-1, :n_rows] = -1.0
    basis = list(range(n_rows, n_rows + n_cols))
    for _ in range(MAX_PIVOTS):
        entering = np.flatnonzero(T[-1, :-1] < -TOLERANCE)
        if entering.size == 0:
            break
        j = int(entering[0])  # Bland: the lowest index
        column = T[:n_cols, j]
        rows = np.flatnonzero(column > TOLERANCE)
        ratios = T[rows, -1] / column[rows]
        best = ratios.min()
        ties = rows[ratios <= best + TOLERANCE * max(1.0, abs(best))]
        i = int(min(ties, key=lambda r: basis[r]))  # Bland: the lowest basic index leaves
        T[i] /= T[i, j]
        others = np.arange(n_cols + 1) != i
        T[others] -= np.outer(T[others, j], T[i])
        basis[i] = j
    else:
        raise ValueError(f"simplex: no optimum after {MAX_PIVOTS} pivots")
    total = T[-1, -1]  # sum w = 1 / v > 0: the origin is feasible and the LP is bounded
    w = np.zeros(n_rows)
    for i, var in enumerate(basis):
        if var < n_rows:
            w[var] = T[i, -1]
    v = 1.0 / total
    x = np.clip(w * v, 0.0, None)
    y = np.clip(T[-1, n_rows:n_rows + n_cols] * v, 0.0, None)
    return Game(value=float(v - shift), rows=x / x.sum(), columns=y / y.sum())
