"""Dragan's observer with a short memory (docs/method.md section 15): it remembers only its
last k visible steps, so the oldest of them plays the start.

    b(t)[G] ∝ P(G) exp(beta (C*_G(f_k) - C*_G(m)))

with m the latest visible step <= t and f_k the k-th latest (the first visible step while it
has seen fewer than k). k = infinity is Dragan's observer; k = 1 keeps the prior.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from dubious_sim.observers.belief import normalise
from dubious_sim.observers.models.model import BeliefInputs, positive


@dataclass(frozen=True)
class LastK:
    """Dragan's observer over the last k visible steps."""

    name: ClassVar[str] = "last_k"
    parameters: ClassVar[dict[str, str]] = {"k": "an integer >= 1 (visible steps remembered)",
                                            "beta": "a number > 0 (rationality)"}
    k: int = 5
    """How many of its latest visible steps the observer remembers, >= 1."""
    beta: float = 1.0
    """Rationality, > 0."""

    def __post_init__(self) -> None:
        k = self.k
        if isinstance(k, bool) or not isinstance(k, int | float) or k != int(k) or k < 1 \
                or k > 1_000_000:
            raise ValueError(f"last_k: k = {k!r}: expected an integer >= 1")
        object.__setattr__(self, "k", int(k))
        positive(self.name, "beta", self.beta)

    def beliefs(self, inputs: BeliefInputs) -> np.ndarray:
        """Beliefs (O, P, N, n)."""
        visible = np.ascontiguousarray(inputs.visible)
        out = _last_k_logits(visible, np.ascontiguousarray(inputs.sq_distances),
                             np.ascontiguousarray(inputs.remaining), inputs.log_prior,
                             self.k, float(self.beta))
        np.exp(out, out=out)
        normalise(out, visible)
        return out


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _last_k_logits(masks, sq, remaining, log_prior, k, beta):  # pragma: no cover - compiled
    """beta (C*_G(f_k) - C*_G(m)) + log P(G), shifted by its maximum, (O, P, N, n)."""
    n_obs, n_paths, n_steps = masks.shape
    n_goals = sq.shape[2]
    out = np.zeros((n_obs, n_paths, n_steps, n_goals))
    ring = np.empty(k, dtype=np.int64)  # the latest k visible steps, oldest at ring[count % k]
    logits = np.empty(n_goals)
    for o in range(n_obs):
        for p in range(n_paths):
            count = 0
            for j in range(n_steps):
                if not masks[o, p, j]:
                    if count > 0:
                        for g in range(n_goals):
                            out[o, p, j, g] = out[o, p, j - 1, g]
                    continue
                ring[count % k] = j
                count += 1
                f = ring[count % k] if count >= k else ring[0]
                for g in range(n_goals):
                    first = sq[p, f, g] / (2.0 * remaining[p, f])
                    latest = sq[p, j, g] / (2.0 * remaining[p, j])
                    logits[g] = beta * (first - latest) + log_prior[g]
                peak = logits[0]
                for g in range(1, n_goals):
                    peak = max(peak, logits[g])
                for g in range(n_goals):
                    out[o, p, j, g] = logits[g] - peak
    return out
