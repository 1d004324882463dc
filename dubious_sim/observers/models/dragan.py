"""Dragan's observer with rationality beta (docs/method.md sections 3, 15; Dragan, Lee and
Srinivasa 2013): b(t)[G] ∝ P(G) exp(beta (C*_G(f) - C*_G(m))).

beta = 1 is the paper's observer, computed by `belief.goal_beliefs` itself (bit for bit what
every paper score was pinned with). Since C*_G = d_G^2 / (2 r), beta scales the squared
distances, and the same compiled kernel serves every beta.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from dubious_sim.observers.belief import goal_beliefs
from dubious_sim.observers.models.model import BeliefInputs, positive


@dataclass(frozen=True)
class Dragan:
    """Dragan's observer: exp(-beta (C + C*_G)) (the default model)."""

    name: ClassVar[str] = "dragan"
    parameters: ClassVar[dict[str, str]] = {"beta": "a number > 0 (rationality; 1 is the "
                                                    "paper's)"}
    beta: float = 1.0
    """Rationality: how sharply the observer expects efficient motion, > 0."""

    def __post_init__(self) -> None:
        positive(self.name, "beta", self.beta)

    def beliefs(self, inputs: BeliefInputs) -> np.ndarray:
        """Beliefs (O, P, N, n) (docs/method.md section 3, paper eq. 3)."""
        sq = inputs.sq_distances if self.beta == 1.0 else self.beta * inputs.sq_distances
        return goal_beliefs(inputs.visible, sq, inputs.log_prior, remaining=inputs.remaining)
