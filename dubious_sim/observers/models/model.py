"""The `ObserverModel` protocol and the inputs every model reads (docs/method.md section 15).

A model maps what the observers saw of a batch of paths to their beliefs over the goals,
batch-first: visibility masks (O, P, N) and the paths' points, goal distances and remaining
steps (P, ...) to beliefs (O, P, N, n). Every row sums to 1, or is all 0 before the observer's
first visible step; out of view the belief holds its last value.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class BeliefInputs:
    """What a model may read, for O observers and P paths of N steps (shapes checked by
    `check`)."""

    visible: np.ndarray
    """Which observer sees which step, shape (O, P, N), bool."""
    points: np.ndarray
    """The paths' points, shape (P, N, 2), [m]."""
    sq_distances: np.ndarray
    """d_G(q_j)^2, the squared (geodesic around obstacles) distance to each goal, shape
    (P, N, n), [m^2]."""
    log_prior: np.ndarray
    """log P(G), normalised, shape (n,)."""
    remaining: np.ndarray
    """r_j, the remaining steps at each point, shape (P, N)."""
    goals: np.ndarray
    """Goal positions, shape (n, 2), [m]."""
    headings: np.ndarray | None = None
    """Measured headings of the robot, shape (P, N), [rad] counter-clockwise from +x; None:
    models that need a direction of motion take it from the visible points."""

    def check(self) -> None:
        """Raise ValueError unless the shapes agree (the kernels do not check bounds)."""
        if self.visible.ndim != 3:
            raise ValueError(f"visible: shape {self.visible.shape}: expected (O, P, N)")
        _, n_paths, n_steps = self.visible.shape
        n_goals = self.goals.shape[0]
        expected = {"points": (self.points, (n_paths, n_steps, 2)),
                    "sq_distances": (self.sq_distances, (n_paths, n_steps, n_goals)),
                    "log_prior": (self.log_prior, (n_goals,)),
                    "remaining": (self.remaining, (n_paths, n_steps)),
                    "goals": (self.goals, (n_goals, 2))}
        if self.headings is not None:
            expected["headings"] = (self.headings, (n_paths, n_steps))
        for name, (value, shape) in expected.items():
            if value.shape != shape:
                raise ValueError(f"{name}: shape {value.shape}: expected {shape}")


@runtime_checkable
class ObserverModel(Protocol):
    """An observer model: beliefs from what each observer saw (docs/method.md section 15).

    Implementations are frozen dataclasses whose fields are the model's parameters (numbers),
    validated on construction (ValueError naming the parameter and what is expected).
    """

    name: ClassVar[str]
    """The registry name, e.g. "dragan"."""
    parameters: ClassVar[Mapping[str, str]]
    """Each parameter's name and what it expects, e.g. {"beta": "a number > 0 [1/m]"}."""

    def beliefs(self, inputs: BeliefInputs) -> np.ndarray:
        """Beliefs, shape (O, P, N, n): rows sum to 1, or are all 0 before the first visible
        step."""
        ...


def positive(model: str, name: str, value: float) -> None:
    """ValueError unless value is a finite number > 0."""
    if isinstance(value, bool) or not isinstance(value, int | float) \
            or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{model}: {name} = {value!r}: expected a finite number > 0")
