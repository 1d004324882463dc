"""Smooth paths from a few numbers: clamped cubic B-splines from S to G_R with their interior
control points in the frame of the straight line (docs/method.md section 8).

The direct planner searches over the interior control points. They are written in the frame
whose x axis runs from S to G_R, in units of L_0 = |G_R - S|: a search in these coordinates is
the same search however the scenario is rotated or translated. A clamped B-spline starts at
its first control point and ends at its last, and lies in the convex hull of its control
points, so clipping the control points into E keeps the whole curve inside E.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

DEGREE = 3
"""Cubic: C2 curves, which the timing stage follows without corners."""


@dataclass(frozen=True)
class Frame:
    """The straight line's frame: origin S, x axis towards G_R, unit L_0."""

    start: np.ndarray
    """S, shape (2,), [m]."""
    goal: np.ndarray
    """G_R, shape (2,), [m]."""
    scale: float
    """L_0 = |G_R - S|, [m]."""
    axes: np.ndarray
    """Rows: the unit x axis (S -> G_R) and the unit y axis (x turned +90 deg), (2, 2)."""
    bounds: tuple[float, float, float, float]
    """E as [xmin, ymin, xmax, ymax], [m]: control points are clipped into it."""


def frame(start: ArrayLike, goal: ArrayLike, bounds: tuple[float, float, float, float]
          ) -> Frame:
    """The frame of the straight line S -> G_R (S != G_R)."""
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    scale = float(np.hypot(*(goal - start)))
    x = (goal - start) / scale
    return Frame(start, goal, scale, np.array([x, [-x[1], x[0]]]), bounds)


@functools.lru_cache(maxsize=32)
def basis(n_control: int, n_samples: int) -> np.ndarray:
    """Clamped uniform cubic B-spline basis at n_samples parameters evenly spaced in [0, 1].

    Args:
        n_control: control points, >= DEGREE + 1.
        n_samples: curve samples, >= 2.

    Returns:
        Shape (n_samples, n_control), read-only: rows sum to 1, the first row picks the first
        control point and the last row the last (Cox-de Boor recursion).
    """
    inner = np.linspace(0.0, 1.0, n_control - DEGREE + 1)
    knots = np.r_[np.zeros(DEGREE), inner, np.ones(DEGREE)]
    u = np.linspace(0.0, 1.0, n_samples)
    b = np.zeros((n_samples, len(knots) - 1))
    for i in range(len(knots) - 1):
        b[:, i] = (knots[i] <= u) & (u < knots[i + 1])
    b[-1] = 0.0
    b[-1, n_control - 1] = 1.0  # u = 1 belongs to the last non-empty span
    for d in range(1, DEGREE + 1):
        nxt = np.zeros((n_samples, len(knots) - 1 - d))
        for i in range(len(knots) - 1 - d):
            left, right = knots[i + d] - knots[i], knots[i + d + 1] - knots[i + 1]
            if left > 0:
                nxt[:, i] += (u - knots[i]) / left * b[:, i]
            if right > 0:
                nxt[:, i] += (knots[i + d + 1] - u) / right * b[:, i + 1]
        b = nxt
    b[-1] = 0.0
    b[-1, -1] = 1.0
    b.setflags(write=False)
    return b


def control_points(f: Frame, coordinates: np.ndarray) -> np.ndarray:
    """All control points, the ends S and G_R included, from the interior ones' coordinates.

    Args:
        f: the frame.
        coordinates: interior control points in the frame, shape (K, C, 2), [L_0].

    Returns:
        Shape (K, C + 2, 2), [m]; interior points clipped into E.
    """
    world = f.start + f.scale * (coordinates @ f.axes)
    np.clip(world, f.bounds[:2], f.bounds[2:], out=world)
    out = np.empty((len(coordinates), coordinates.shape[1] + 2, 2))
    out[:, 0], out[:, -1], out[:, 1:-1] = f.start, f.goal, world
    return out


def curves(f: Frame, coordinates: np.ndarray, n_samples: int) -> np.ndarray:
    """Dense samples of the curves, shape (K, n_samples, 2), [m]; the ends are S and G_R."""
    points = control_points(f, coordinates)
    out = np.matmul(basis(points.shape[1], n_samples), points)
    # Inside E by the convex hull property, and exactly so despite rounding.
    return np.clip(out, f.bounds[:2], f.bounds[2:], out=out)


def fit(f: Frame, path: np.ndarray, n_interior: int) -> np.ndarray:
    """Interior control points of the curve closest (least squares) to a path, its vertices
    taken at their arc-length parameter.

    Args:
        f: the frame (the path runs from its S to its G_R).
        path: shape (N, 2), [m].
        n_interior: C, the number of interior control points.

    Returns:
        Coordinates in the frame, shape (C, 2), [L_0].
    """
    path = np.asarray(path, dtype=float)
    step = np.hypot(*np.diff(path, axis=0).T)
    u = np.r_[0.0, np.cumsum(step)] / max(float(step.sum()), 1e-300)
    dense = basis(n_interior + 2, _FIT_SAMPLES)
    grid = np.linspace(0.0, 1.0, _FIT_SAMPLES)
    at = np.column_stack([np.interp(u, grid, dense[:, c]) for c in range(n_interior + 2)])
    return _solve(f, at, path)


def refine(f: Frame, coordinates: np.ndarray, n_interior: int) -> np.ndarray:
    """The same curve (least squares, same parameter) with more interior control points.

    Args:
        f: the frame.
        coordinates: interior control points, shape (C, 2), [L_0].
        n_interior: the new count C' >= C.

    Returns:
        Shape (C', 2), [L_0].
    """
    curve = curves(f, coordinates[None], _FIT_SAMPLES)[0]
    return _solve(f, basis(n_interior + 2, _FIT_SAMPLES), curve)


_FIT_SAMPLES = 401  # parameter samples a fit is made on


def _solve(f: Frame, at: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Least-squares interior control points given the basis at the targets' parameters."""
    rhs = target - at[:, :1] * f.start - at[:, -1:] * f.goal
    interior, *_ = np.linalg.lstsq(at[:, 1:-1], rhs, rcond=None)
    return (interior - f.start) @ f.axes.T / f.scale
