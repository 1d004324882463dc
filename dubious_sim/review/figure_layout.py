"""The figures' layout, without matplotlib: panel sizes and caps, names cut to fit, which
observers and teams get a belief panel (review/figures.py draws them)."""

from __future__ import annotations

import numpy as np

from dubious_sim.review.palette import checked_array, goal_labels
from dubious_sim.world.scenario import Observer, Scenario, Team

MAX_SNAPSHOT_PANELS = 9
"""Most STOMP snapshots drawn in one figure (3 x 3 panels)."""
MAX_MAP_TALLNESS = 1.5
"""A map panel is at most this many times as tall as its column of the figure is wide; a
taller map is drawn narrower (equal axes), not the figure taller."""
MIN_MAP_TALLNESS = 0.25
"""A map panel is at least this many times as tall as its column is wide; a flatter map leaves
room above and below, so the panel still holds its legend and labels."""
MAX_GOAL_LINES = 8
"""With more goals, each belief panel draws the true goal, the decoy and the largest belief in
any other goal (one line, grey), and the map labels only the true goal and the decoy: 64 lines
or labels in one small panel are not legible, and their legend would not fit."""
MAX_LEGEND_OBSERVERS = 12
"""The map's legend names this many observers, then says how many more there are."""
MAX_LABEL_CHARS = 24
"""Names longer than this are cut short in legends, labels and panel titles (with "…"): a
legend of 100-character names ran off the figure (and matplotlib warned on stderr)."""
MAX_MAP_LABEL_CHARS = 24
"""A goal's name on the map is cut here (drawn beside the goal, clipped to the map)."""
TITLE_LINE_CHARS = 80
"""A title is wrapped at this many characters per line (a word longer than that is split)."""
MAX_TITLE_CHARS = 300
"""A title (the scenario's description) is cut short past this many characters."""


def goal_label_texts(scenario: Scenario) -> list[str]:
    """The goals' labels (true goal and decoy marked), each name cut short but not its mark."""
    return [short(g.name) + label[len(g.name):]
            for g, label in zip(scenario.goals, goal_labels(scenario), strict=True)]


def map_label(name: str, label: str) -> str:
    """A goal's label on the map: its name cut to `MAX_MAP_LABEL_CHARS`, then its mark."""
    mark = label[len(short(name)):]
    return short(name, MAX_MAP_LABEL_CHARS) + mark


def short(text: str, limit: int = MAX_LABEL_CHARS) -> str:
    """`text` cut to `limit` characters, the cut marked with "…"."""
    return text if len(text) <= limit else text[:limit - 1] + "…"


def map_height(scenario: Scenario, map_width_in: float, column_in: float) -> float:
    """Height of a map panel, labels included [in].

    The height of a map `map_width_in` wide with equal axes, kept between `MIN_MAP_TALLNESS`
    and `MAX_MAP_TALLNESS` times `column_in`, the width of the figure's column that holds it:
    a very tall map is then drawn narrower, a very flat one with room around it.
    """
    xmin, ymin, xmax, ymax = scenario.bounds
    height = map_width_in * (ymax - ymin) / (xmax - xmin)
    return float(np.clip(height, MIN_MAP_TALLNESS * column_in, MAX_MAP_TALLNESS * column_in)) + 0.6


def observers_with_beliefs(scenario: Scenario, beliefs: dict[str, np.ndarray],
                            shape: tuple[int, int]) -> list[Observer | Team]:
    """The scenario's observers, then its teams (docs/method.md section 18), that have
    beliefs, in scenario order; checks names and shapes."""
    parties: list[Observer | Team] = [*scenario.observers, *scenario.teams]
    names = [o.name for o in parties]
    for name, belief in beliefs.items():
        if name not in names:
            raise ValueError(f"beliefs: unknown observer {name!r} (observers: {', '.join(names)})")
        checked_array(belief, f"beliefs[{name!r}]", shape)
    return [o for o in parties if o.name in beliefs]


def out_of_view_spans(times: np.ndarray, visible: np.ndarray) -> list[tuple[float, float]]:
    """The spans of time in which an observer does not see the robot, one per run of False in
    `visible` (shape (T,), at `times`): a run of samples a..b covers [t_a, t_(b+1)], up to the
    sample at which the robot is seen again (to t_b when the run is the last one), so that a
    single unseen sample still shows and a span meets the first sample seen after it."""
    unseen = ~np.asarray(visible, dtype=bool)
    t = np.asarray(times, dtype=float)
    if unseen.shape != t.shape:
        raise ValueError(f"visible: shape {unseen.shape}; expected {t.shape}, one per time")
    edges = np.diff(np.r_[0, unseen.astype(np.int8), 0])
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)  # stop: b + 1
    return [(float(t[a]), float(t[min(b, t.size - 1)])) for a, b in zip(starts, stops,
                                                                          strict=True)]
