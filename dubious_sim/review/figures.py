"""Paper-style static figures, PNG, SVG or PDF (docs/method.md section 12); the only matplotlib
import.

Each function returns the file's bytes; `outputs.write_atomic` writes them."""

from __future__ import annotations

import dataclasses
import functools
import io
import textwrap
import unicodedata
from typing import Any

import matplotlib
import numpy as np
from matplotlib import font_manager
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.ft2font import FT2Font
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, PathPatch, Polygon
from matplotlib.path import Path as MplPath
from shapely.geometry.polygon import orient

from dubious_sim.observers.visible_set import visible_set
from dubious_sim.review import palette
from dubious_sim.review.figure_layout import (  # the caps, named here too (the tests read them)
    MAX_GOAL_LINES,
    MAX_LABEL_CHARS,  # noqa: F401
    MAX_LEGEND_OBSERVERS,
    MAX_MAP_LABEL_CHARS,  # noqa: F401
    MAX_SNAPSHOT_PANELS,
    MAX_TITLE_CHARS,
    TITLE_LINE_CHARS,
)
from dubious_sim.review.figure_layout import goal_label_texts as _goal_labels
from dubious_sim.review.figure_layout import map_height as _map_height
from dubious_sim.review.figure_layout import map_label as _map_label
from dubious_sim.review.figure_layout import observers_with_beliefs as _observers_with_beliefs
from dubious_sim.review.figure_layout import out_of_view_spans as _out_of_view_spans
from dubious_sim.review.figure_layout import short as _short
from dubious_sim.review.palette import (
    FIGURE_FORMATS,
    checked_array,
    hex_color,
    observer_hues,
)
from dubious_sim.world import precomputed
from dubious_sim.world.scenario import Observer, Scenario, Team

DPI = 150
"""Resolution of every figure [dots per inch] (of a PNG; SVG and PDF are vector files)."""
WIDTH_IN = 8.0
"""Width of every figure [in]."""
BELIEF_PANEL_IN = 1.5
"""Height of one belief panel under the map [in]."""
GHOST_POSES = 4
"""A moving sensor's cone is drawn at t = 0 (filled) and at this many later times (dashed)."""
MAX_LINE_POINTS = 20_000
"""A belief line of more samples is drawn from evenly spaced ones (a figure is 1200 pixels
wide); the recording keeps every sample."""

_LINES: dict[str, dict[str, Any]] = {
    "dubious": {"lw": 2.6, "ls": "-", "zorder": 6},
    "direct": {"lw": 2.6, "ls": "-", "zorder": 7},
    "straight": {"lw": 1.3, "ls": "--", "zorder": 4},
    "shortest": {"lw": 1.3, "ls": "--", "zorder": 4},
    "max-legible": {"lw": 1.3, "ls": "--", "zorder": 4},
    "max-decoy": {"lw": 1.3, "ls": "-.", "zorder": 4},
    palette.EXECUTED: {"lw": 1.8, "ls": "-", "zorder": 8},
}
PLAN_STYLES: dict[str, dict[str, Any]] = {
    label: {"color": hex_color(palette.PLAN_COLORS[label]), **line}
    for label, line in _LINES.items()}
OTHER_PLAN_STYLE: dict[str, Any] = {"color": hex_color(palette.OTHER_PLAN_COLOR), "lw": 1.3,
                                    "ls": ":", "zorder": 4}
GOAL_COLORS = tuple(hex_color(c) for c in palette.GOAL_COLORS)
OBSTACLE_COLOR = hex_color(palette.OBSTACLE_COLOR)
OBSTACLE_EDGE_COLOR = hex_color(palette.OBSTACLE_EDGE_COLOR)
OTHER_GOALS = "#9a9a9a"  # past MAX_GOAL_LINES goals, the goals that are neither true nor decoy
POSITIVE_COLOR = hex_color(palette.POSITIVE_COLOR)
NEGATIVE_COLOR = hex_color(palette.NEGATIVE_COLOR)
# Fixed style, whatever the user's matplotlibrc says: figures are compared across machines.
# An SVG's ids come from a fixed salt, not a random one, and its text is drawn as paths (no
# font needed to view it): a re-run writes the same bytes.
RC: dict[Any, Any] = {"font.size": 8.0, "axes.titlesize": 8.5, "legend.fontsize": 7.0,
                      "axes.linewidth": 0.8, "font.family": "DejaVu Sans",
                      "figure.facecolor": "white", "savefig.facecolor": "white",
                      "svg.hashsalt": "dubious-sim", "svg.fonttype": "path",
                      "pdf.fonttype": 42,  # TrueType fonts in a PDF: its text stays text
                      "text.usetex": False}  # _literal escapes for matplotlib's own mathtext
_NO_STAMPS: dict[str, dict[str, None]] = {
    "png": {"Software": None},
    "svg": {"Date": None, "Creator": None},
    "pdf": {"CreationDate": None, "Creator": None, "Producer": None},
}
"""Metadata left out of each format: no date or tool stamp, so reruns are identical."""


def plan_figure(scenario: Scenario, paths: dict[str, np.ndarray],
                beliefs: dict[str, np.ndarray], times: np.ndarray, *, title: str | None = None,
                time_label: str = "time [s]", file_format: str = "png",
                robot_poses: tuple[np.ndarray, np.ndarray] | None = None,
                visible: dict[str, np.ndarray] | None = None) -> bytes:
    """The map with regions, goals and paths, and under it P(G_i) over time per observer.

    The figure is `WIDTH_IN` wide (at `DPI` for a PNG); its height is the map's (equal axes;
    between `MIN_MAP_TALLNESS` and `MAX_MAP_TALLNESS` times the figure's width, however tall or
    flat the map) plus `BELIEF_PANEL_IN` per observer that has beliefs. Each observer has its
    own colour, green-ish for M_o >= 0 and red-ish for M_o < 0 (`palette.observer_hues`). A
    path identical to one drawn before it, or to "dubious", says so in the legend:
    "max-decoy (= dubious)". Belief panels follow the scenario's observer order and shade in
    grey every span of time in which the observer does not see the robot (`visible`; "out of
    view" in the legend); before it first sees the robot they draw no line (an observer that
    has seen nothing believes nothing; its beliefs are all 0 in `beliefs`), later out of view
    the belief it holds. Every text (names, labels, title) is drawn as it is, never as math
    markup.

    Args:
        scenario: the map, goals and observers.
        paths: label -> waypoints (N, 2), [m]; "dubious" and "direct" are drawn bold, the rest
            thin and dashed.
        beliefs: observer name -> P(G_i) over `times` (len(times), n_goals).
        times: sample times (T,), in the unit of `time_label`.
        title: figure title; the scenario name by default.
        time_label: label of the time axis.
        file_format: one of `FIGURE_FORMATS`.
        robot_poses: the diff-drive robot's positions (K, 2) [m] and headings (K,) [rad],
            drawn as arrows where it was; None: none drawn (the point robot).
        visible: observer (or team) name -> whether it sees the robot at each of `times`
            (len(times),), bool; an observer left out (or None: all) is shaded only before
            its beliefs first differ from 0, all its beliefs tell of when it saw.

    Returns:
        The file's bytes.

    Raises:
        ValueError: an array has the wrong shape, an observer name or the format is unknown.
    """
    _check_format(file_format)
    t = checked_array(times, "times", (None,))
    for label, waypoints in paths.items():
        checked_array(waypoints, f"paths[{label!r}]", (None, 2))
    shown = _observers_with_beliefs(scenario, beliefs, (t.size, len(scenario.goals)))
    visible = {} if visible is None else visible
    for name, mask in visible.items():
        if name not in beliefs:
            raise ValueError(f"visible: {name!r} has no beliefs (beliefs of: "
                             f"{', '.join(beliefs)})")
        checked_array(mask, f"visible[{name!r}]", (t.size,))
    map_in = _map_height(scenario, WIDTH_IN * 0.62, WIDTH_IN)
    height = map_in + BELIEF_PANEL_IN * len(shown)
    with matplotlib.rc_context(RC):
        fig = Figure(figsize=(WIDTH_IN, height), dpi=DPI, layout="constrained")
        grid = fig.add_gridspec(1 + len(shown), 1,
                                height_ratios=[map_in] + [BELIEF_PANEL_IN] * len(shown))
        ax = fig.add_subplot(grid[0])
        handles = _draw_map(ax, scenario)
        legend = _path_legend(paths)
        for label, waypoints in paths.items():
            handles.append(_draw_path(ax, label, np.asarray(waypoints, dtype=float),
                                      legend[label]))
        if robot_poses is not None:
            handles.append(_draw_poses(ax, scenario, *robot_poses))
        # The handles given: matplotlib would leave out a label that starts with "_".
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                  borderaxespad=0.0)
        fig.suptitle(_wrapped(title if title is not None else scenario.name))
        first = None
        hues = dict(zip(scenario.observers, observer_hues(scenario), strict=True))
        for team in scenario.teams:  # a team in its first member's colour
            hues[team] = hues[next(o for o in scenario.observers if o.name == team.members[0])]
        for k, obs in enumerate(shown):
            panel = fig.add_subplot(grid[1 + k], sharex=first)
            first = first or panel
            belief = np.asarray(beliefs[obs.name], dtype=float)
            seen = visible.get(obs.name)
            _draw_belief(panel, scenario, obs, t, belief, hex_color(hues[obs]),
                         np.any(belief > 0, axis=1) if seen is None else np.asarray(seen, bool))
            if k == len(shown) - 1:
                panel.set_xlabel(_literal(time_label))
            else:
                panel.tick_params(labelbottom=False)
        return _saved(fig, file_format)


def snapshot_figure(scenario: Scenario, snapshots: dict[int, np.ndarray], *,
                    title: str | None = None, file_format: str = "png") -> bytes:
    """STOMP's over-optimisation: the map with the DUBIOUS path at each snapshot iteration.

    One panel per iteration in increasing order (up to 3 per row; 4 as a 2 x 2 grid), the figure
    `WIDTH_IN` wide at `DPI`, each map between `MIN_MAP_TALLNESS` and `MAX_MAP_TALLNESS` times its
    column's width tall; the path STOMP starts from (iteration 0 if given, else the straight
    line) is drawn faint for reference.
    Of more than `MAX_SNAPSHOT_PANELS` snapshots, that many evenly spaced ones are drawn, the
    first and the last included (the recording keeps them all).

    Args:
        scenario: the map, goals and observers.
        snapshots: STOMP iteration -> path (N, 2), [m]; at least one.
        title: figure title; "<scenario>: STOMP iterations" by default.
        file_format: one of `FIGURE_FORMATS`.

    Returns:
        The file's bytes.

    Raises:
        ValueError: no snapshot, one of the wrong shape, or an unknown format.
    """
    _check_format(file_format)
    if not snapshots:
        raise ValueError("snapshots: none given; expected at least one iteration -> (N, 2) path")
    iterations = sorted(snapshots)
    if len(iterations) > MAX_SNAPSHOT_PANELS:
        picks = np.round(np.linspace(0, len(iterations) - 1, MAX_SNAPSHOT_PANELS)).astype(int)
        iterations = [iterations[i] for i in picks]
    for k in iterations:
        checked_array(snapshots[k], f"snapshots[{k}]", (None, 2))
    columns = 2 if len(iterations) == 4 else min(3, len(iterations))
    rows = -(-len(iterations) // columns)
    panel_h = _map_height(scenario, WIDTH_IN / columns * 0.8, WIDTH_IN / columns) + 0.25
    # The path STOMP starts from: iteration 0 if kept (the shortest path around obstacles).
    straight = np.asarray(snapshots[0], dtype=float) if 0 in snapshots else \
        np.array([scenario.start, scenario.goal_position])
    with matplotlib.rc_context(RC):
        fig = Figure(figsize=(WIDTH_IN, panel_h * rows + 0.25), dpi=DPI, layout="constrained")
        axes = fig.subplots(rows, columns, squeeze=False, sharex=True, sharey=True)
        for ax, k in zip(axes.flat, iterations, strict=False):
            _draw_map(ax, scenario)
            ax.plot(*straight.T, color="#a0a0a0", lw=0.8, ls="--", zorder=3)
            waypoints = np.asarray(snapshots[k], dtype=float)
            ax.plot(waypoints[:, 0], waypoints[:, 1], color=PLAN_STYLES["dubious"]["color"],
                    lw=1.6, marker="o", ms=2.0, zorder=6)
            ax.set_title(f"iteration {k}")
            ax.label_outer()
        for ax in list(axes.flat)[len(iterations):]:
            ax.set_visible(False)
        fig.suptitle(_wrapped(title if title is not None
                              else f"{scenario.name}: STOMP iterations"))
        return _saved(fig, file_format)


# ----------------------------------------------------------------------------------------------
# Drawing


def _draw_map(ax: Axes, scenario: Scenario) -> list[Artist]:
    """Bounds, observer regions (each its own green / red hue, stronger with |M_o|), start and
    goals.

    Returns:
        The artists for the legend: one per observer region, and the start.
    """
    xmin, ymin, xmax, ymax = scenario.bounds
    pad = 0.03 * max(xmax - xmin, ymax - ymin)
    ax.add_patch(Polygon([(xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax)], closed=True,
                         fill=False, ec="#3c3c3c", lw=1.2, zorder=1))
    handles: list[Artist] = []
    for k, (obs, hue) in enumerate(zip(scenario.observers, observer_hues(scenario),
                                       strict=True)):
        patch = _draw_observer(ax, scenario, obs, hex_color(hue))
        if k < MAX_LEGEND_OBSERVERS:
            handles.append(patch)
    more = len(scenario.observers) - MAX_LEGEND_OBSERVERS
    if more > 0:
        handles.append(Patch(fc="none", ec="none", label=f"+ {more} more observers"))
    handles += _draw_obstacles(ax, scenario)
    handles += ax.plot(*scenario.start, marker="s", ms=6, color="black", ls="none", zorder=7,
                       label="start")
    size = max(xmax - xmin, ymax - ymin)
    many = len(scenario.goals) > MAX_GOAL_LINES
    for i, (goal, text) in enumerate(zip(scenario.goals, _goal_labels(scenario), strict=True)):
        true = i == scenario.true_index
        if many and i not in (scenario.true_index, scenario.decoy_index):
            ax.plot(*goal.position, marker="o", ms=4, mec="black", mew=0.4, color=OTHER_GOALS,
                    ls="none", zorder=7)
            continue
        ax.plot(*goal.position, marker="*" if true else "o", ms=13 if true else 7, mec="black",
                mew=0.6, color=GOAL_COLORS[i % len(GOAL_COLORS)], ls="none", zorder=7)
        # Labels to the right of the goal, or to its left near the right edge of the map (a
        # long one already right of the middle); clipped to the map, never over the legend.
        shown = _map_label(goal.name, text)
        edge = 0.2 if len(shown) <= 12 else 0.5
        left = goal.position[0] > xmax - edge * (xmax - xmin)
        ax.text(goal.position[0] + (-0.025 if left else 0.025) * size, goal.position[1],
                _literal(shown), fontsize=7.5, va="center",
                ha="right" if left else "left", zorder=8, clip_on=True)
    ax.set_xlim(xmin - pad, xmax + pad)
    ax.set_ylim(ymin - pad, ymax + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    return handles


def _draw_observer(ax: Axes, scenario: Scenario, obs: Observer, color: str) -> Artist:
    """What the observer sees, filled in its colour (`color`, stronger with |M_o|); a sensor
    also shows its position and heading, at t = 0 when it moves.

    Returns:
        The artist for the legend.
    """
    strength = abs(obs.motive)
    style = {"fc": to_rgba(color, 0.06 + 0.16 * strength),
             "ec": to_rgba(color, 0.45 + 0.55 * strength), "lw": 0.8 + 1.4 * strength,
             "zorder": 2, "label": _literal(f"{_short(obs.name)} (M={obs.motive:+.2f}"
                                            + (", moving" if obs.moving else "")
                                            + ")")}
    if obs.sensor is None:
        return ax.add_patch(Polygon(obs.region_array, closed=True, **style))
    patch = ax.add_patch(PathPatch(_shape_path(visible_set(obs, scenario)), **style))
    if obs.moving and scenario.duration:
        _draw_ghosts(ax, scenario, obs, color)
    position, heading = obs.sensor.poses(np.zeros(1))
    (x, y), angle = position[0], float(heading[0])
    xmin, ymin, xmax, ymax = scenario.bounds
    # The heading as an arrow of a tenth of the map (or of the range, if shorter).
    length = min(obs.sensor.range, 0.1 * max(xmax - xmin, ymax - ymin))
    ax.annotate("", xy=(x + length * np.cos(angle), y + length * np.sin(angle)), xytext=(x, y),
                arrowprops={"arrowstyle": "-|>", "color": to_rgba(color, 1.0), "lw": 1.4,
                            "shrinkA": 0.0, "shrinkB": 0.0}, zorder=7)
    ax.plot(x, y, marker="o", ms=6, mfc="white", mec=to_rgba(color, 1.0), mew=1.6, ls="none",
            zorder=7)
    return patch


def _draw_ghosts(ax: Axes, scenario: Scenario, obs: Observer, color: str) -> None:
    """A moving sensor's cone at `GHOST_POSES` later times, evenly spaced to the end of the
    schedule, as dashed outlines fading with time, and its path as a faint line: the figure
    shows where it looks over the run, not only at t = 0."""
    assert obs.sensor is not None and scenario.duration is not None
    times = np.linspace(0.0, scenario.duration, GHOST_POSES + 1)[1:]
    for k, t in enumerate(times):
        alpha = 0.55 - 0.35 * k / max(len(times) - 1, 1)
        ax.add_patch(PathPatch(_shape_path(visible_set(obs, scenario, t=float(t))), fc="none",
                               ec=to_rgba(color, alpha), lw=0.9, ls="--", zorder=2))
    track, _ = obs.sensor.poses(np.linspace(0.0, scenario.duration, 200))
    ax.plot(track[:, 0], track[:, 1], color=to_rgba(color, 0.5), lw=0.8, zorder=2)


def _shape_path(shape: Any) -> MplPath:
    """A shapely (Multi)Polygon as one matplotlib path: every ring closed, holes wound the
    other way round from their exterior so that they stay unfilled."""
    vertices: list[np.ndarray] = []
    codes: list[np.ndarray] = []
    for part in getattr(shape, "geoms", [shape]):
        if part.is_empty or part.geom_type != "Polygon":
            continue
        part = orient(part, sign=1.0)
        for ring in [part.exterior, *part.interiors]:
            xy = np.asarray(ring.coords)
            vertices.append(xy)
            kinds = np.full(len(xy), MplPath.LINETO, dtype=MplPath.code_type)
            kinds[0], kinds[-1] = MplPath.MOVETO, MplPath.CLOSEPOLY
            codes.append(kinds)
    if not vertices:
        return MplPath(np.zeros((0, 2)))
    return MplPath(np.concatenate(vertices), np.concatenate(codes))


def _draw_obstacles(ax: Axes, scenario: Scenario) -> list[Artist]:
    """Obstacles filled grey over the regions, and the outline of the obstacles grown by the
    robot's radius (the edge of free space) dotted (docs/method.md section 12).

    Returns:
        The artists for the legend: one for the obstacles, one for the grown outline.
    """
    if not scenario.obstacles:
        return []
    handles: list[Artist] = []
    for k, obstacle in enumerate(scenario.obstacles):
        patch = ax.add_patch(Polygon(obstacle.array, closed=True, fc=OBSTACLE_COLOR,
                                     ec=OBSTACLE_EDGE_COLOR, lw=0.8, zorder=3,
                                     label="obstacle" if k == 0 else None))
        if k == 0:
            handles.append(patch)
    grown = precomputed.of(scenario).space.grown()
    rings = [r for part in getattr(grown, "geoms", [grown]) for r in (part.exterior,
                                                                       *part.interiors)]
    for k, ring in enumerate(rings):
        (line,) = ax.plot(*np.asarray(ring.coords).T, color=OBSTACLE_EDGE_COLOR, lw=0.7, ls=":",
                          zorder=3, label=f"grown by r = {scenario.robot.radius:g} m")
        if k == 0:
            handles.append(line)
    return handles


def _path_legend(paths: dict[str, np.ndarray]) -> dict[str, str]:
    """Each path's legend text: its label cut short, with "(= other)" for a path identical to
    another one (`palette.same_paths`), which it is drawn under."""
    same = palette.same_paths(paths)
    return {label: _short(label) + (f" (= {_short(same[label])})" if label in same else "")
            for label in paths}


def _draw_path(ax: Axes, label: str, waypoints: np.ndarray, legend: str) -> Artist:
    """One plan; DUBIOUS and direct bold with their waypoints dotted, baselines thin and
    dashed; `legend` is its text in the legend.

    Returns:
        The artist for the legend.
    """
    style = PLAN_STYLES.get(label, OTHER_PLAN_STYLE)
    (line,) = ax.plot(waypoints[:, 0], waypoints[:, 1], label=_literal(legend), **style)
    if palette.main_plan(label):
        ax.plot(waypoints[:, 0], waypoints[:, 1], ls="none", marker="o", ms=2.2,
                color=style["color"], zorder=style["zorder"])
    return line


def _draw_belief(ax: Axes, scenario: Scenario, obs: Observer | Team, t: np.ndarray,
                 belief: np.ndarray, color: str, visible: np.ndarray) -> None:
    """P(G_i) over time, one line per goal (or, past `MAX_GOAL_LINES` goals, the true goal,
    the decoy and the largest other belief); grey wherever the observer does not see the robot
    (`visible` False), no line where it has seen nothing yet (a lone sample between unseen
    ones is drawn as a dot); the title in the observer's `color`."""
    handles: list[Artist] = []
    spans = _out_of_view_spans(t, visible)  # at every sample, before any is left out below
    if spans:
        handles.append(ax.broken_barh([(a, b - a) for a, b in spans], (0.0, 1.0),
                                      transform=ax.get_xaxis_transform(), color="#e6e6e6",
                                      lw=0, zorder=0.5, label="out of view"))
    unseen = ~np.any(belief > 0, axis=1)
    if t.size > MAX_LINE_POINTS:  # evenly spaced samples, the first unseen-to-seen step kept
        keep = np.unique(np.r_[np.linspace(0, t.size - 1, MAX_LINE_POINTS).round().astype(int),
                               np.flatnonzero(np.diff(unseen.astype(np.int8)))[:1] + 1])
        t, belief, unseen = t[keep], belief[keep], unseen[keep]
    # No belief is not a belief of 0: NaN leaves a gap in each line (docs/method.md section 12).
    belief = np.where(unseen[:, None], np.nan, belief)
    seen = np.r_[False, ~unseen, False]
    alone = np.flatnonzero(seen[1:-1] & ~seen[:-2] & ~seen[2:]).tolist()
    # Unclipped, so that a dot at the last sample shows whole; every line stays inside [0, 1].
    dots: dict[str, Any] = {"marker": "o", "ms": 3.0, "markevery": alone,
                            "clip_on": False} if alone else {}
    labels = _goal_labels(scenario)
    named: list[int] = list(range(len(labels)))
    if len(labels) > MAX_GOAL_LINES:
        named = [i for i in (scenario.true_index, scenario.decoy_index) if i is not None]
        others = np.delete(belief, named, axis=1).max(axis=1)
        handles += ax.plot(t, others, color=OTHER_GOALS, lw=1.0,
                           label=f"most likely of the {len(labels) - len(named)} other goals",
                           **dots)
    for i in named:
        true = i == scenario.true_index
        handles += ax.plot(t, belief[:, i], color=GOAL_COLORS[i % len(GOAL_COLORS)],
                           lw=2.0 if true else 1.3, label=_literal(labels[i]), **dots)
    ax.set_ylim(-0.03, 1.03)
    ax.set_ylabel("P(G)")
    if t.size:
        ax.set_xlim(t[0], t[-1])
    kind = f"team of {', '.join(obs.members)}, " if isinstance(obs, Team) else ""
    ax.set_title(_literal(f"{_short(obs.name)} ({kind}M={obs.motive:+.2f})"), loc="left",
                 color=color)
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax.grid(alpha=0.3, lw=0.5)


# ----------------------------------------------------------------------------------------------
# Helpers


def _check_format(file_format: str) -> None:
    if file_format not in FIGURE_FORMATS:
        raise ValueError(f"file_format = {file_format!r}: expected one of "
                         f"{', '.join(FIGURE_FORMATS)}")


def _saved(fig: Figure, file_format: str) -> bytes:
    """`fig` as the bytes of a `file_format` file; no timestamp or software tag, so reruns are
    identical."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format=file_format, dpi=DPI, metadata=_NO_STAMPS[file_format])
    return buffer.getvalue()


def _literal(text: str) -> str:
    """`text` escaped so that matplotlib draws it as it is: not as math ("$...$" markup), and
    with every character the font cannot draw, or that only steers text (a control or format
    character), written as its code, e.g. "\\u6f22" (instead of an empty box, and a warning
    on stderr for each).

    Every "$" becomes a backslash and "$", which matplotlib draws as "$" (a backslash already
    before a "$" stays drawn too).
    """
    drawable = _font_characters()
    shown = "".join(c if (ord(c) in drawable and unicodedata.category(c)[0] != "C")
                    or c == "\n" else
                    (f"\\u{ord(c):04x}" if ord(c) <= 0xFFFF else f"\\U{ord(c):08x}")
                    for c in text)
    return shown.replace("$", r"\$")


def _wrapped(title: str) -> str:
    """A title cut to `MAX_TITLE_CHARS`, wrapped at `TITLE_LINE_CHARS` (long words split),
    escaped (`_literal`): matplotlib's own wrap cannot split a word, and a title wider than
    the figure collapsed its layout."""
    lines = textwrap.wrap(_short(title, MAX_TITLE_CHARS), TITLE_LINE_CHARS,
                          break_long_words=True, replace_whitespace=True) or [""]
    return _literal("\n".join(lines))


@functools.cache
def _font_characters() -> frozenset[int]:
    """The characters the figures' font (`RC`'s font.family) has glyphs for."""
    path = font_manager.findfont(font_manager.FontProperties(family=RC["font.family"]))
    return frozenset(FT2Font(path).get_charmap())


def sweep_figure(objectives: dict[str, np.ndarray], gains: dict[str, np.ndarray], *,
                 title: str) -> bytes:
    """A sweep's summary.png (docs/formats.md section 8): per configuration, the distribution
    of the objective (left) and of its gain over the straight line on the same scenario
    (right): a box from the lower to the upper quartile with the median, whiskers to the
    furthest job within 1.5 box lengths, the mean as a diamond, and every job as a dot.

    Args:
        objectives: configuration label -> objective per job, shape (n,).
        gains: configuration label -> objective minus the straight line's, shape (n,).
        title: the figure's title.

    Returns:
        The PNG file's bytes.
    """
    labels = list(objectives)
    height = 1.9 + 0.45 * max(len(labels), 1)
    rng = np.random.default_rng(0)  # the dots' vertical jitter: the same figure every time
    with matplotlib.rc_context(RC):
        fig = Figure(figsize=(WIDTH_IN, height), dpi=DPI, layout="constrained")
        axes = fig.subplots(1, 2, sharey=True)
        for ax, data, xlabel in ((axes[0], objectives, "objective (higher is better)"),
                                 (axes[1], gains, "gain over the straight line")):
            for k, label in enumerate(labels):
                _draw_distribution(ax, np.asarray(data.get(label, []), dtype=float), k, rng)
            ax.set_xlabel(xlabel)
            ax.grid(axis="x", alpha=0.3, lw=0.5)
        axes[1].axvline(0.0, color="#777777", lw=0.8, ls="--")
        axes[0].set_yticks(range(len(labels)), [_literal(_short(label)) for label in labels])
        axes[0].set_ylim(len(labels) - 0.5, -0.5)  # the first configuration on top
        fig.suptitle(_literal(_short(title, MAX_TITLE_CHARS)), wrap=True)
        fig.legend(handles=_sweep_key(), loc="outside lower center", ncols=6, frameon=False)
        return _saved(fig, "png")


def _sweep_key() -> list[Artist]:
    """The key of summary.png's marks, as `_draw_distribution` draws them."""
    return [Patch(facecolor="#dde8f4", edgecolor="black", lw=0.8, label="quartiles"),
            Line2D([], [], color="black", lw=1.5, label="median"),
            Line2D([], [], color="black", lw=0.8, label="whiskers (1.5 box lengths)"),
            Line2D([], [], color="black", marker="D", ls="none", ms=4, label="mean"),
            Line2D([], [], color="#33557f", marker="o", ls="none", ms=3, alpha=0.5,
                   label="a job"),
            Line2D([], [], color="#777777", lw=0.8, ls="--", label="no gain")]


def _draw_distribution(ax: Axes, values: np.ndarray, y: float,
                       rng: np.random.Generator) -> None:
    """One horizontal box plot at height `y` (drawn by hand: matplotlib's own changed its
    orientation argument between the versions this package supports)."""
    values = values[np.isfinite(values)]
    if not values.size:
        return
    q1, median, q3 = np.quantile(values, [0.25, 0.5, 0.75])
    reach = 1.5 * (q3 - q1)
    low = values[values >= q1 - reach].min()
    high = values[values <= q3 + reach].max()
    ax.add_patch(_box(q1, q3, y))
    ax.plot([median, median], [y - 0.25, y + 0.25], color="black", lw=1.5, zorder=4)
    ax.plot([low, q1], [y, y], color="black", lw=0.8, zorder=2)
    ax.plot([q3, high], [y, y], color="black", lw=0.8, zorder=2)
    ax.scatter(values, y + rng.uniform(-0.18, 0.18, values.size), s=6, alpha=0.5,
               color="#33557f", lw=0, zorder=3)
    ax.scatter([values.mean()], [y], marker="D", s=18, color="black", zorder=5)


def _box(q1: float, q3: float, y: float) -> Polygon:
    return Polygon([(q1, y - 0.25), (q3, y - 0.25), (q3, y + 0.25), (q1, y + 0.25)],
                   closed=True, facecolor="#dde8f4", edgecolor="black", lw=0.8, zorder=1)


def _draw_poses(ax: Axes, scenario: Scenario, positions: np.ndarray,
                headings: np.ndarray) -> Artist:
    """The robot where it was, facing its heading: one arrow per pose, twice its radius."""
    p, h = checked_array(positions, "robot_poses", (None, 2)), np.asarray(headings, float)
    xmin, ymin, xmax, ymax = scenario.bounds
    length = max(2.0 * scenario.robot.radius, 0.03 * max(xmax - xmin, ymax - ymin))
    return ax.quiver(p[:, 0], p[:, 1], length * np.cos(h), length * np.sin(h), angles="xy",
                     scale_units="xy", scale=1.0, color="#1f50c8", width=0.006, zorder=9,
                     label="robot heading")


def video_background(scenario: Scenario, plan: np.ndarray | None, *, size: tuple[int, int],
                     map_box: tuple[int, int, int, int],
                     texts: list[tuple[float, float, str, tuple[int, int, int]]]
                     ) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """The still part of a video frame (review/video.py draws the rest on it): the map with
    bounds, obstacles, start, goals, the plan (dashed) and every observer that does not move,
    in its own colour (`palette.observer_hues` of the whole scenario), and texts. Without a
    plan it is a stimulus for a study: every goal looks the same (a grey disc and its name, no
    true goal or decoy marked) and no plan gives the destination away.

    Args:
        scenario: the world.
        plan: the planned waypoints, shape (N, 2), [m]; None: the stimulus.
        size: (width, height) of the frame, [px].
        map_box: the map's axes as (left, top, right, bottom), [px] (the map is drawn inside
            it at equal scale).
        texts: (x, y, text, RGB colour) drawn left-aligned and centred on (x, y), [px].

    Returns:
        The image, shape (height, width, 3), uint8, and the affine map from metres to pixels
        (sx, ox, sy, oy): column = sx x + ox, row = sy y + oy.
    """
    width, height = size
    left, top, right, bottom = map_box
    hues = observer_hues(scenario)
    with matplotlib.rc_context(RC):
        fig = Figure(figsize=(width / 100, height / 100), dpi=100)
        canvas = FigureCanvasAgg(fig)
        ax = fig.add_axes((left / width, 1 - bottom / height, (right - left) / width,
                           (bottom - top) / height))
        if plan is not None:
            _draw_map(ax, dataclasses.replace(scenario, observers=()))
            ax.plot(plan[:, 0], plan[:, 1], color="#555555", lw=1.0, ls="--", zorder=5)
        else:
            _draw_neutral_map(ax, scenario)
        for obs, hue in zip(scenario.observers, hues, strict=True):
            if not obs.moving:
                _draw_observer(ax, scenario, obs, hex_color(hue))
        for x, y, text, rgb in texts:
            fig.text(x / width, 1 - y / height, _literal(_short(text)), color=hex_color(rgb),
                     fontsize=9, ha="left", va="center")
        canvas.draw()
        image = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        (px0, py0), (px1, py1) = ax.transData.transform([(0.0, 0.0), (1.0, 1.0)])
    return image, (float(px1 - px0), float(px0), float(py0 - py1), float(height - py0))


def _draw_neutral_map(ax: Axes, scenario: Scenario) -> None:
    """`_draw_map` with every goal alike: a grey disc and its name (a study's stimulus)."""
    _draw_map(ax, dataclasses.replace(scenario, observers=(), goals=scenario.goals[:1],
                                      true_goal=scenario.goals[0].name, decoy_goal=None))
    for artist in [*ax.lines, *ax.texts]:
        if artist.get_label() != "start":
            artist.remove()
    xmin, _, xmax, _ = scenario.bounds
    size = max(xmax - xmin, scenario.bounds[3] - scenario.bounds[1])
    for goal in scenario.goals:
        ax.plot(*goal.position, marker="o", ms=9, mec="black", mew=0.6, color="#8c8c8c",
                ls="none", zorder=7)
        left = goal.position[0] > xmax - 0.2 * (xmax - xmin)
        ax.text(goal.position[0] + (-0.025 if left else 0.025) * size, goal.position[1],
                _literal(_short(goal.name)), fontsize=7.5, va="center",
                ha="right" if left else "left", zorder=8)


def accuracy_figure(correct: dict[str, np.ndarray], *, title: str | None = None,
                    file_format: str = "png") -> bytes:
    """The learning observer's accuracy over repeated episodes (docs/method.md section 19):
    per policy, the running mean of its correct guesses (0/1 per episode) against the episode.

    Args:
        correct: policy -> 0/1 per episode, shape (E,).
        title: figure title.
        file_format: one of `FIGURE_FORMATS`.

    Raises:
        ValueError: an array is not one-dimensional, or the format is unknown.
    """
    _check_format(file_format)
    with matplotlib.rc_context(RC):
        fig = Figure(figsize=(WIDTH_IN, WIDTH_IN * 0.45), dpi=DPI, layout="constrained")
        ax = fig.add_subplot()
        for policy, values in correct.items():
            c = checked_array(values, f"correct[{policy!r}]", (None,))
            episodes = np.arange(1, c.size + 1)
            ax.plot(episodes, np.cumsum(c) / episodes, label=_literal(policy), linewidth=1.6)
        ax.set_xlabel("episode")
        ax.set_ylabel("accuracy (running mean)")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right")
        if title is not None:
            fig.suptitle(_literal(_short(title, MAX_TITLE_CHARS)), wrap=True)
        return _saved(fig, file_format)
