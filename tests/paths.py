"""Test paths shared by the timing and tracking tests: straight, curved, cusped, repeated."""

from __future__ import annotations

import numpy as np

START, GOAL = np.array([-6.0, 0.0]), np.array([4.0, -4.0])


def straight(n: int = 40) -> np.ndarray:
    return np.linspace(START, GOAL, n)


def arc(n: int = 40, bulge: float = 2.5) -> np.ndarray:
    """A smooth legible-looking detour, bulging `bulge` m sideways (about 12 m long)."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    d = GOAL - START
    normal = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    return START + s * d + bulge * np.sin(np.pi * s) * normal


def skewed(n: int = 40) -> np.ndarray:
    """An asymmetric 3 m bulge, like a decoy path that swerves early."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    d = GOAL - START
    normal = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    return START + s * d + 3.0 * np.sin(np.pi * s) * (1 - 0.5 * s) * normal


def cusp() -> np.ndarray:
    """Out along a line, straight back past the start, then a zig-zag with sharp corners."""
    out = np.linspace([0.0, 0.0], [2.0, 0.5], 8)
    back = np.linspace([2.0, 0.5], [-0.4, -0.1], 9)[1:]
    zigzag = np.array([[-0.1, 0.3], [0.2, -0.1], [0.5, 0.3], [0.8, -0.1]])
    return np.vstack([out, back, zigzag])


def repeated() -> np.ndarray:
    """A curved path with repeated waypoints at the start, in the middle and at the end."""
    path = arc(12)
    return np.vstack([path[:1], path[:5], path[4:5], path[4:5], path[5:], path[-1:]])
