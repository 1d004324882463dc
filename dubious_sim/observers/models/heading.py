"""An observer that reads the direction of motion (docs/method.md section 15; the kind Taylor
et al. and the heading-based recognisers use):

    b(t)[G] ∝ P(G) exp(-beta angle(v, G - Q))

with Q the latest visible point and v the direction of motion there: the displacement from the
visible point before it, or the robot's measured heading when one is given. The angle lies in
[0, pi]; it is 0 for a goal at Q itself. Until the observer has a direction (a first sighting
without a heading, or no displacement) its belief is the prior.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from dubious_sim.observers.belief import normalise
from dubious_sim.observers.models.model import BeliefInputs, positive


@dataclass(frozen=True)
class Heading:
    """The heading observer."""

    name: ClassVar[str] = "heading"
    parameters: ClassVar[dict[str, str]] = {"beta": "a number > 0 (rationality) [1/rad]"}
    beta: float = 1.0
    """Rationality, > 0, [1/rad]: how much a radian between the motion and a goal counts."""

    def __post_init__(self) -> None:
        positive(self.name, "beta", self.beta)

    def beliefs(self, inputs: BeliefInputs) -> np.ndarray:
        """Beliefs (O, P, N, n); `inputs.headings`, when given, is the direction of motion."""
        visible = np.ascontiguousarray(inputs.visible)
        measured = inputs.headings is not None
        headings = (np.ascontiguousarray(inputs.headings, dtype=float) if measured
                    else np.zeros(inputs.remaining.shape))
        out = _heading_logits(visible, np.ascontiguousarray(inputs.points), headings, measured,
                              np.ascontiguousarray(inputs.goals), inputs.log_prior,
                              float(self.beta))
        np.exp(out, out=out)
        normalise(out, visible)
        return out


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _heading_logits(masks, points, headings, measured, goals, log_prior, beta
                    ):  # pragma: no cover - compiled
    """-beta angle(v, G - Q) + log P(G), shifted by its maximum, (O, P, N, n)."""
    n_obs, n_paths, n_steps = masks.shape
    n_goals = goals.shape[0]
    out = np.zeros((n_obs, n_paths, n_steps, n_goals))
    logits = np.empty(n_goals)
    for o in range(n_obs):
        for p in range(n_paths):
            previous = -1
            for j in range(n_steps):
                if not masks[o, p, j]:
                    if previous >= 0:
                        for g in range(n_goals):
                            out[o, p, j, g] = out[o, p, j - 1, g]
                    continue
                if measured:
                    vx, vy = np.cos(headings[p, j]), np.sin(headings[p, j])
                elif previous >= 0:
                    vx = points[p, j, 0] - points[p, previous, 0]
                    vy = points[p, j, 1] - points[p, previous, 1]
                else:
                    vx, vy = 0.0, 0.0
                previous = j
                moving = vx != 0.0 or vy != 0.0
                for g in range(n_goals):
                    angle = 0.0
                    ux = goals[g, 0] - points[p, j, 0]
                    uy = goals[g, 1] - points[p, j, 1]
                    if moving and (ux != 0.0 or uy != 0.0):
                        angle = np.arctan2(abs(vx * uy - vy * ux), vx * ux + vy * uy)
                    logits[g] = -beta * angle + log_prior[g]
                peak = logits[0]
                for g in range(1, n_goals):
                    peak = max(peak, logits[g])
                for g in range(n_goals):
                    out[o, p, j, g] = logits[g] - peak
    return out
