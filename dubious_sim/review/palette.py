"""What the recording and the figures share: colours, goal labels and their input checks.

One place, so a goal has one colour on the map and in every belief plot, in Rerun as in the
PNG; no engine is imported here.
"""

from __future__ import annotations

import numpy as np

from dubious_sim.world.scenario import Observer, Scenario

RGB = tuple[int, int, int]

GOAL_COLORS: tuple[RGB, ...] = ((31, 119, 180), (255, 127, 14), (148, 103, 189), (140, 86, 75),
                                (227, 119, 194), (188, 189, 34), (23, 190, 207), (127, 127, 127))
"""One colour per goal, in file order (cycled), RGB 0-255."""
PLAN_COLORS: dict[str, RGB] = {"dubious": (20, 20, 20), "direct": (106, 61, 154),
                               "straight": (130, 130, 130),
                               "shortest": (130, 130, 130), "max-legible": (0, 139, 139),
                               "max-decoy": (205, 133, 63)}
"""Colour of each path label, RGB 0-255 (the direct planner's plan in purple)."""
MAIN_PLANS = ("dubious", "direct")
"""Path labels drawn bold, with their waypoints: a run's own plan (DUBIOUS or direct)."""
OTHER_PLAN_COLOR: RGB = (90, 90, 160)
"""Colour of a path label not in PLAN_COLORS."""
POSITIVE_COLOR: RGB = (34, 139, 34)
"""Observers with M_o >= 0 (green)."""
NEGATIVE_COLOR: RGB = (214, 39, 40)
"""Observers with M_o < 0 (red)."""
OBSTACLE_COLOR: RGB = (150, 150, 150)
"""Obstacles, filled (grey)."""
OBSTACLE_EDGE_COLOR: RGB = (90, 90, 90)
"""Obstacle outlines, and the outline of the obstacles grown by the robot's radius."""


def hex_color(rgb: RGB) -> str:
    """'#rrggbb' for matplotlib."""
    return "#{:02x}{:02x}{:02x}".format(*rgb)


def motive_color(obs: Observer) -> RGB:
    """Green for M_o >= 0, red for M_o < 0, at full strength."""
    return POSITIVE_COLOR if obs.positive else NEGATIVE_COLOR


def observer_color(obs: Observer) -> RGB:
    """The motive colour, paler towards M_o = 0 (RGB 0-255)."""
    base = np.array(motive_color(obs), dtype=float)
    strength = 0.35 + 0.65 * abs(obs.motive)
    rgb = [float(c) for c in 255.0 + strength * (base - 255.0)]
    return (round(rgb[0]), round(rgb[1]), round(rgb[2]))


def goal_colors(scenario: Scenario) -> list[RGB]:
    """One colour per goal, in file order (RGB 0-255)."""
    return [GOAL_COLORS[i % len(GOAL_COLORS)] for i in range(len(scenario.goals))]


def goal_labels(scenario: Scenario) -> list[str]:
    """Goal names, with the true goal and the decoy marked."""
    marks = {scenario.true_goal: " (true)"}
    if scenario.decoy_goal is not None:
        marks[scenario.decoy_goal] = " (decoy)"
    return [g.name + marks.get(g.name, "") for g in scenario.goals]


def checked_array(value: np.ndarray, field: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """`value` as a float array of `shape` (None: any length) with finite entries.

    Raises:
        ValueError: naming `field`, the shape found and the one expected.
    """
    arr = np.asarray(value, dtype=float)
    if arr.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, arr.shape,
                                                                              strict=True)):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{field}: shape {arr.shape}; expected {want}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{field}: expected finite numbers (found NaN or infinity)")
    return arr
