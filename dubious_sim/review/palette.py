"""What the recording and the figures share: colours, goal labels, the figures' file formats
and their input checks.

One place, so a goal has one colour on the map and in every belief plot, in Rerun as in the
figure; no engine is imported here (the command line's options check the formats without
loading matplotlib).
"""

from __future__ import annotations

import numpy as np

from dubious_sim.world.scenario import BASELINES, WORLD_BASELINES, Observer, Scenario

RGB = tuple[int, int, int]

FIGURE_FORMATS = ("png", "svg", "pdf")
"""The file formats a figure can be written in; the file's extension is the format's name."""

GOAL_COLORS: tuple[RGB, ...] = ((31, 119, 180), (255, 127, 14), (148, 103, 189), (140, 86, 75),
                                (227, 119, 194), (188, 189, 34), (23, 190, 207), (127, 127, 127))
"""One colour per goal, in file order (cycled), RGB 0-255."""
PLAN_COLORS: dict[str, RGB] = {"dubious": (20, 20, 20), "direct": (30, 0, 240),
                               "straight": (130, 130, 130),
                               "shortest": (130, 130, 130), "max-legible": (0, 139, 139),
                               "max-decoy": (205, 133, 63)}
"""Colour of each path label, RGB 0-255 (the direct planner's plan in ultramarine: its purple
of before was the third goal's colour; `test_palette_colours_are_distinct` keeps it apart from
every goal, plan and observer colour)."""
REPLANNED_COLOR: RGB = (214, 39, 140)
"""Colour of the closed loop's current plan (magenta: apart from the direct plan's blue)."""
EXECUTED = "executed (closed loop)"
"""The label of the path the robot drove in a closed loop, drawn in the figure beside the plans
(its plan at t = 0 changed at every replan)."""
PLAN_COLORS[EXECUTED] = REPLANNED_COLOR
SHOWN_BESIDE = frozenset({*BASELINES, *WORLD_BASELINES, EXECUTED})
"""Path labels drawn thin beside a plan: the baselines and what a closed loop drove."""


def main_plan(label: str) -> bool:
    """Whether a path label is a plan drawn bold with its waypoints: any planner's (DUBIOUS,
    direct, a plug-in's), not a baseline."""
    return label not in SHOWN_BESIDE
OTHER_PLAN_COLOR: RGB = (90, 90, 160)
"""Colour of a path label not in PLAN_COLORS."""
POSITIVE_COLOR: RGB = (34, 139, 34)
"""Observers with M_o >= 0 (green); the first of them."""
NEGATIVE_COLOR: RGB = (214, 39, 40)
"""Observers with M_o < 0 (red); the first of them."""
POSITIVE_HUES: tuple[RGB, ...] = (POSITIVE_COLOR, (0, 153, 128), (112, 168, 0), (0, 112, 56),
                                  (91, 177, 37), (52, 178, 87))
"""The k-th observer with M_o >= 0 takes colour k (cycled): greens of hue 80-170 degrees, each
its own, so the sign reads at a glance and each observer still has its colour."""
NEGATIVE_HUES: tuple[RGB, ...] = (NEGATIVE_COLOR, (204, 0, 119), (230, 83, 20), (129, 14, 30),
                                  (238, 99, 145), (175, 62, 40))
"""The k-th observer with M_o < 0 takes colour k (cycled): reds, crimsons and oranges of hue
325-20 degrees."""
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


def observer_hues(scenario: Scenario) -> list[RGB]:
    """Each observer's own colour at full strength, in scenario order (RGB 0-255): the k-th
    positive observer `POSITIVE_HUES[k]`, the k-th negative one `NEGATIVE_HUES[k]` (cycled),
    so one observer of each sign is plain green and red."""
    counts = {True: 0, False: 0}
    hues = []
    for obs in scenario.observers:
        family = POSITIVE_HUES if obs.positive else NEGATIVE_HUES
        hues.append(family[counts[obs.positive] % len(family)])
        counts[obs.positive] += 1
    return hues


def observer_color(obs: Observer, hue: RGB | None = None) -> RGB:
    """The observer's colour, paler towards M_o = 0 (RGB 0-255).

    Args:
        obs: the observer.
        hue: its colour at full strength (`observer_hues`); the motive colour by default.
    """
    return faded(motive_color(obs) if hue is None else hue, 0.35 + 0.65 * abs(obs.motive))


def faded(rgb: RGB, strength: float) -> RGB:
    """`rgb` mixed with white: all of it at strength 1, white at 0 (RGB 0-255)."""
    mixed = [float(c) for c in 255.0 + strength * (np.array(rgb, dtype=float) - 255.0)]
    return (round(mixed[0]), round(mixed[1]), round(mixed[2]))


def goal_colors(scenario: Scenario) -> list[RGB]:
    """One colour per goal, in file order (RGB 0-255)."""
    return [GOAL_COLORS[i % len(GOAL_COLORS)] for i in range(len(scenario.goals))]


def goal_labels(scenario: Scenario) -> list[str]:
    """Goal names, with the true goal marked, and the decoy where the plan uses one
    (`Scenario.uses_decoy`: strategy decoy and a negative observer)."""
    marks = {scenario.true_goal: " (true)"}
    if scenario.uses_decoy and scenario.decoy_goal is not None:
        marks[scenario.decoy_goal] = " (decoy)"
    return [g.name + marks.get(g.name, "") for g in scenario.goals]


def same_paths(paths: dict[str, np.ndarray]) -> dict[str, str]:
    """Label -> the label of the path it is identical to, for the paths drawn under another.

    Identical means the same waypoints, bit for bit (e.g. fig. 1's max-decoy is its DUBIOUS
    plan). Of a group of identical paths, "dubious" is named if it is among them, else the
    first in `paths`; every other member maps to it, so each says "(= dubious)".
    """
    labels = list(paths)
    same: dict[str, str] = {}
    for label in labels:
        group = [other for other in labels
                 if np.array_equal(np.asarray(paths[other]), np.asarray(paths[label]))]
        first = min(group, key=lambda x: (x != "dubious", labels.index(x)))
        if first != label:
            same[label] = first
    return same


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
