"""Masters and Sardina's goal recogniser, after Ramirez and Geffner (docs/method.md section 15):
the cost difference of reaching each goal through what was seen.

    b(t)[G] ∝ P(G) exp(-beta (d(Q, G) - d(S, G)))

with d the length of the shortest path (geodesic around obstacles), Q the latest visible point
and S the first one the observer saw (the start, for an observer that sees it). The distance
already travelled is the same for every goal and cancels.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from dubious_sim.observers.belief import normalise
from dubious_sim.observers.models.model import BeliefInputs, positive


@dataclass(frozen=True)
class CostDifference:
    """The cost-difference recogniser of the deceptive path-planning literature."""

    name: ClassVar[str] = "cost_difference"
    parameters: ClassVar[dict[str, str]] = {"beta": "a number > 0 (rationality) [1/m]"}
    beta: float = 1.0
    """Rationality, > 0, [1/m]: how much a metre of detour towards a goal counts."""

    def __post_init__(self) -> None:
        positive(self.name, "beta", self.beta)

    def beliefs(self, inputs: BeliefInputs) -> np.ndarray:
        """Beliefs (O, P, N, n)."""
        visible = np.ascontiguousarray(inputs.visible)
        out = _cost_difference_logits(visible, np.sqrt(inputs.sq_distances),
                                      inputs.log_prior, float(self.beta))
        np.exp(out, out=out)
        normalise(out, visible)
        return out


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _cost_difference_logits(masks, distance, log_prior, beta):  # pragma: no cover - compiled
    """-beta (d(Q, G) - d(S, G)) + log P(G), shifted by its maximum, (O, P, N, n)."""
    n_obs, n_paths, n_steps = masks.shape
    n_goals = distance.shape[2]
    out = np.zeros((n_obs, n_paths, n_steps, n_goals))
    logits = np.empty(n_goals)
    for o in range(n_obs):
        for p in range(n_paths):
            first = -1
            for j in range(n_steps):
                if not masks[o, p, j]:
                    if first >= 0:
                        for g in range(n_goals):
                            out[o, p, j, g] = out[o, p, j - 1, g]
                    continue
                if first < 0:
                    first = j
                for g in range(n_goals):
                    logits[g] = -beta * (distance[p, j, g] - distance[p, first, g]) \
                        + log_prior[g]
                peak = logits[0]
                for g in range(1, n_goals):
                    peak = max(peak, logits[g])
                for g in range(n_goals):
                    out[o, p, j, g] = logits[g] - peak
    return out
