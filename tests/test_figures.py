"""Tests of the paper-style PNG figures: valid, of the documented size, not blank, reproducible."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest
from matplotlib import cbook
from matplotlib import image as mpimg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.text import Text

from dubious_sim.review import figures
from dubious_sim.review.figures import (
    BELIEF_PANEL_IN,
    DPI,
    MAX_SNAPSHOT_PANELS,
    NEGATIVE_COLOR,
    POSITIVE_COLOR,
    WIDTH_IN,
)
from dubious_sim.world.scenario import Goal, Observer, Scenario
from dubious_sim.world.scenario_file import load

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def plan_figure(path: Path, *args, **kwargs) -> None:
    """figures.plan_figure, its PNG bytes written to `path`."""
    path.write_bytes(figures.plan_figure(*args, **kwargs))


def snapshot_figure(path: Path, *args, **kwargs) -> None:
    """figures.snapshot_figure, its PNG bytes written to `path`."""
    path.write_bytes(figures.snapshot_figure(*args, **kwargs))


def synthetic_plan(scenario: Scenario) -> tuple[dict, dict, np.ndarray, dict]:
    """Straight and bent paths, snapshots, and fake beliefs (sum to 1 once seen) over 12 s."""
    start, goal = np.asarray(scenario.start), scenario.goal_position
    s = np.linspace(0.0, 1.0, 40)[:, None]
    straight = start + s * (goal - start)
    bend = np.sin(np.pi * s) * np.array([0.0, 2.5])
    paths = {"dubious": straight + bend, "straight": straight, "max-decoy": straight + 1.5 * bend}
    snapshots = {k: straight + bend * k / 1000 for k in (80, 480, 700, 1000)}
    times = np.linspace(0.0, 12.0, 601)
    n = len(scenario.goals)
    beliefs = {}
    for k, obs in enumerate(scenario.observers):
        logits = 3.0 * (times / 12.0)[:, None] * (np.arange(n) - k)
        belief = np.exp(logits) / np.exp(logits).sum(axis=1, keepdims=True)
        belief[times < 2.0] = 0.0
        beliefs[obs.name] = belief
    return paths, snapshots, times, beliefs


def read_png(path: Path) -> np.ndarray:
    """The decoded image (H, W, 3 or 4) in [0, 1], after checking the PNG signature."""
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    return mpimg.imread(path)


def has_colour(image: np.ndarray, hex_color: str, *, tol: float = 0.08) -> bool:
    """True if some pixel is close to `hex_color` (outline pixels are drawn at full strength)."""
    rgb = np.array([int(hex_color[i:i + 2], 16) / 255 for i in (1, 3, 5)])
    return bool(np.any(np.all(np.abs(image[..., :3] - rgb) < tol, axis=-1)))


@pytest.fixture(scope="module")
def fig4() -> Scenario:
    return load("fig4-decoy")


def test_plan_figure_is_a_valid_png_of_the_documented_width(tmp_path: Path,
                                                            fig4: Scenario) -> None:
    paths, _, times, beliefs = synthetic_plan(fig4)
    out = tmp_path / "figure.png"
    plan_figure(out, fig4, paths, beliefs, times)
    image = read_png(out)
    height, width = image.shape[:2]
    assert width == round(WIDTH_IN * DPI)
    # The map is at least as tall as the two belief panels together, and they are all there.
    assert height > 2 * 2 * BELIEF_PANEL_IN * DPI
    assert image[..., :3].std() > 0.1  # not blank
    assert has_colour(image, POSITIVE_COLOR) and has_colour(image, NEGATIVE_COLOR)
    assert [p.name for p in tmp_path.iterdir()] == ["figure.png"]  # no temporary left


def test_plan_figure_grows_one_panel_per_observer(tmp_path: Path) -> None:
    one = load("fig3a")
    two = load("fig4-decoy")
    heights = []
    for scenario in (one, two):
        # Same map size in both: both scenarios share the paper's bounds.
        paths, _, times, beliefs = synthetic_plan(scenario)
        out = tmp_path / f"{scenario.name}.png"
        plan_figure(out, scenario, paths, beliefs, times)
        heights.append(read_png(out).shape[0])
    assert heights[1] - heights[0] == pytest.approx(BELIEF_PANEL_IN * DPI, abs=2)


def test_plan_figure_is_reproducible(tmp_path: Path, fig4: Scenario) -> None:
    paths, _, times, beliefs = synthetic_plan(fig4)
    first, second = tmp_path / "a.png", tmp_path / "b.png"
    plan_figure(first, fig4, paths, beliefs, times, title="fig. 4a")
    plan_figure(second, fig4, paths, beliefs, times, title="fig. 4a")
    assert first.read_bytes() == second.read_bytes()
    assert b"Software" not in first.read_bytes()  # no tool or date stamp in the metadata


def test_plan_figure_overwrites_an_existing_file(tmp_path: Path, fig4: Scenario) -> None:
    paths, _, times, beliefs = synthetic_plan(fig4)
    out = tmp_path / "figure.png"
    out.write_bytes(b"old")
    plan_figure(out, fig4, paths, beliefs, times)
    read_png(out)


def test_snapshot_figure_has_one_panel_per_iteration(tmp_path: Path, fig4: Scenario) -> None:
    _, snapshots, _, _ = synthetic_plan(fig4)
    sizes = {}
    for count in (1, 3, 4):
        out = tmp_path / f"snapshots{count}.png"
        snapshot_figure(out, fig4, dict(list(snapshots.items())[:count]))
        image = read_png(out)
        sizes[count] = image.shape[:2]
        assert image.shape[1] == round(WIDTH_IN * DPI)
        assert image[..., :3].std() > 0.1
        assert has_colour(image, POSITIVE_COLOR) and has_colour(image, NEGATIVE_COLOR)
    # Three side by side are a row of thirds; four are 2 x 2, two rows of halves, taller than
    # one full-width panel.
    assert sizes[3][0] < sizes[1][0] < sizes[4][0]


@pytest.mark.slow
def test_snapshot_figure_caps_the_panels(tmp_path: Path, fig4: Scenario) -> None:
    _, snapshots, _, _ = synthetic_plan(fig4)
    path = snapshots[1000]
    many, capped = tmp_path / "many.png", tmp_path / "capped.png"
    snapshot_figure(many, fig4, {k: path for k in range(0, 1001, 20)})  # 51 snapshots
    snapshot_figure(capped, fig4, {k: path for k in range(MAX_SNAPSHOT_PANELS)})
    assert read_png(many).shape == read_png(capped).shape  # 3 x 3 panels, not 17 rows


def test_snapshot_figure_needs_a_snapshot(tmp_path: Path, fig4: Scenario) -> None:
    with pytest.raises(ValueError, match="snapshots: none given"):
        snapshot_figure(tmp_path / "s.png", fig4, {})
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(("change", "message"), [
    ({"beliefs": {"blue": np.zeros((601, 3))}},
     r"unknown observer 'blue' \(observers: green, red\)"),
    ({"beliefs": {"green": np.zeros((600, 3))}},
     r"beliefs\['green'\]: shape \(600, 3\); expected \(601, 3\)"),
    ({"paths": {"dubious": np.zeros((40, 3))}}, r"paths\['dubious'\]: shape \(40, 3\)"),
    ({"times": np.full(601, np.inf)}, r"times: expected finite numbers"),
])
def test_plan_figure_rejects_bad_input(tmp_path: Path, fig4: Scenario, change: dict,
                                       message: str) -> None:
    paths, _, times, beliefs = synthetic_plan(fig4)
    args = {"paths": paths, "beliefs": beliefs, "times": times, **change}
    with pytest.raises(ValueError, match=message):
        plan_figure(tmp_path / "f.png", fig4, **args)
    assert not list(tmp_path.iterdir())


def test_subset_of_observers_and_many_goals(tmp_path: Path) -> None:
    scenario = load("fig5-decoy")  # 4 goals, one full-observability observer
    paths, _, times, beliefs = synthetic_plan(scenario)
    out = tmp_path / "fig5.png"
    plan_figure(out, scenario, paths, beliefs, times)
    no_beliefs = tmp_path / "fig5-map-only.png"
    plan_figure(no_beliefs, dataclasses.replace(scenario), paths, {}, times)
    assert read_png(out).shape[0] - read_png(no_beliefs).shape[0] == pytest.approx(
        BELIEF_PANEL_IN * DPI, abs=2)


MARKUP = r"$\undefinedcmd$"
"""A name in matplotlib's math markup that its parser rejects (a multi-line exception)."""


def renamed(scenario: Scenario, observer: str, goal: str) -> Scenario:
    """`scenario` with its first observer and its true goal renamed."""
    first = dataclasses.replace(scenario.observers[0], name=observer)
    goals = tuple(dataclasses.replace(g, name=goal) if g.name == scenario.true_goal else g
                  for g in scenario.goals)
    return dataclasses.replace(scenario, observers=(first, *scenario.observers[1:]), goals=goals,
                               true_goal=goal)


@pytest.fixture
def drawn(monkeypatch: pytest.MonkeyPatch) -> list[Figure]:
    """The figures saved while the test runs (saved as usual)."""
    saved: list[Figure] = []
    save = figures._saved

    def keep(fig: Figure, file_format: str) -> bytes:
        saved.append(fig)
        return save(fig, file_format)

    monkeypatch.setattr(figures, "_saved", keep)
    return saved


def shown_texts(fig: Figure) -> list[str]:
    """Every non-empty text of `fig` as drawn; fails if one would be parsed as math."""
    shown = []
    for text in fig.findobj(Text):
        raw = text.get_text()
        if not raw:
            continue
        assert not (text.get_parse_math() and cbook.is_math_text(raw)), raw
        shown.append(raw.replace(r"\$", "$") if text.get_parse_math() else raw)
    return shown


@pytest.mark.slow
@pytest.mark.parametrize("name", [MARKUP, "$x$ and $y$", "cost $5", r"a\$b"])
def test_user_text_is_drawn_literally(tmp_path: Path, fig4: Scenario, drawn: list[Figure],
                                      name: str) -> None:
    scenario = renamed(dataclasses.replace(fig4, description=name), f"obs {name}",
                       f"goal {name}")
    paths, snapshots, times, beliefs = synthetic_plan(scenario)
    paths[f"path {name}"] = paths.pop("max-decoy")
    plan_figure(tmp_path / "plan.png", scenario, paths, beliefs, times, title=f"title {name}")
    snapshot_figure(tmp_path / "snapshots.png", scenario, snapshots, title=f"title {name}")
    snapshot_figure(tmp_path / "default.png", scenario, snapshots)
    plan, snaps, default = (shown_texts(fig) for fig in drawn)
    for expected in (f"title {name}", f"obs {name} (M=+1.00)", f"goal {name} (true)",
                     f"path {name}"):
        assert expected in plan, expected
    assert sum(text == f"obs {name} (M=+1.00)" for text in plan) == 2  # map legend, panel title
    assert f"title {name}" in snaps and f"goal {name} (true)" in snaps
    assert f"{scenario.name}: STOMP iterations" in default
    for out in ("plan.png", "snapshots.png", "default.png"):
        assert read_png(tmp_path / out)[..., :3].std() > 0.1


@pytest.mark.slow
def test_markup_in_a_name_is_no_parse_error(tmp_path: Path, fig4: Scenario) -> None:
    scenario = renamed(fig4, MARKUP, MARKUP)
    paths, snapshots, times, beliefs = synthetic_plan(scenario)
    plan_figure(tmp_path / "plan.png", scenario, paths, beliefs, times)
    snapshot_figure(tmp_path / "snapshots.png", scenario, snapshots)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.png", "snapshots.png"]


def test_names_starting_with_an_underscore_stay_in_the_legends(tmp_path: Path, fig4: Scenario,
                                                               drawn: list[Figure]) -> None:
    # matplotlib leaves a label that starts with "_" out of a legend it collects itself.
    scenario = renamed(fig4, "_north", "_exit")
    paths, _, times, beliefs = synthetic_plan(scenario)
    paths["_detour"] = paths.pop("max-decoy")
    plan_figure(tmp_path / "plan.png", scenario, paths, beliefs, times)
    (fig,) = drawn
    legends = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes]
    assert legends[0] == ["_north (M=+1.00)", "red (M=-1.00)", "start", "dubious", "straight",
                          "_detour"]
    for legend in legends[1:]:
        assert legend == ["out of view", "G1 (decoy)", "G2", "_exit (true)"]


def squeezed(scenario: Scenario, bounds: tuple[float, float, float, float]) -> Scenario:
    """`scenario` mapped affinely onto `bounds` (start, goals and regions alike)."""
    x0, y0, x1, y1 = scenario.bounds
    u0, v0, u1, v1 = bounds

    def move(p: tuple[float, float]) -> tuple[float, float]:
        return (u0 + (p[0] - x0) / (x1 - x0) * (u1 - u0), v0 + (p[1] - y0) / (y1 - y0) * (v1 - v0))

    return dataclasses.replace(
        scenario, bounds=bounds, start=move(scenario.start),
        goals=tuple(dataclasses.replace(g, position=move(g.position)) for g in scenario.goals),
        observers=tuple(dataclasses.replace(o, region=tuple(move(p) for p in o.region))
                        for o in scenario.observers))


MAX_PIXELS = 2500
"""Most pixels a figure may have in either direction, whatever the map's shape."""


@pytest.mark.slow
@pytest.mark.parametrize("bounds", [(0.0, 0.0, 1.0, 1000.0), (0.0, 0.0, 1000.0, 1.0),
                                    (0.0, 0.0, 1.0, 1e7), (0.0, 0.0, 1e7, 1.0)])
def test_very_tall_or_wide_maps_give_sensible_figures(tmp_path: Path, fig4: Scenario,
                                                      drawn: list[Figure],
                                                      bounds: tuple[float, ...]) -> None:
    scenario = squeezed(fig4, bounds)
    paths, snapshots, times, beliefs = synthetic_plan(scenario)
    plan_figure(tmp_path / "plan.png", scenario, paths, beliefs, times)
    shapes = [read_png(tmp_path / "plan.png").shape]
    for count in (1, 4, 9):
        out = tmp_path / f"snapshots{count}.png"
        snapshot_figure(out, scenario, {k: snapshots[1000] for k in range(count)})
        shapes.append(read_png(out).shape)
    for height, width, *_ in shapes:
        assert width == round(WIDTH_IN * DPI)
        assert 0.25 * width <= height <= MAX_PIXELS
    # The map keeps equal axes (it just gets narrower or flatter): one metre is as many pixels
    # across as up.
    for fig in drawn:
        ax = fig.axes[0]
        box = ax.get_window_extent()
        (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
        assert box.width / (x1 - x0) == pytest.approx(box.height / (y1 - y0), rel=0.02)


def test_usual_maps_keep_their_size(tmp_path: Path, fig4: Scenario) -> None:
    # The paper's 16 m x 12 m map: the clamp on the map's height does not touch it.
    paths, _, times, beliefs = synthetic_plan(fig4)
    plan_figure(tmp_path / "plan.png", fig4, paths, beliefs, times)
    map_in = WIDTH_IN * 0.62 * 12.0 / 16.0 + 0.6
    expected = (map_in + 2 * BELIEF_PANEL_IN) * DPI
    assert read_png(tmp_path / "plan.png").shape[0] == pytest.approx(expected, abs=2)


def crowded(goals: int, observers: int, name: str = "") -> Scenario:
    """A 600 m x 20 m map with many goals and observers, `name` in every name."""
    goal_list = tuple(Goal(f"{name}G{i}", (565.0 if i == 0 else 300.0 + 4.0 * i,
                                           0.0 if i == 0 else -9.0 + (7 * i) % 18))
                      for i in range(goals))
    watchers = tuple(Observer(f"{name}o{k}", 1.0 if k % 2 else -1.0,
                              ((9.0 * k, -10.0), (9.0 * k + 14.0, -10.0), (9.0 * k + 14.0, 8.0),
                               (9.0 * k, 8.0))) for k in range(observers))
    return Scenario(name="crowded", bounds=(0.0, -10.0, 600.0, 10.0), start=(1.0, 0.0),
                    goals=goal_list, true_goal=goal_list[0].name, decoy_goal=goal_list[1].name,
                    observers=watchers, description="d" * 2000)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["", "漢字 😀 ", "x" * 90])
def test_many_goals_and_odd_names_draw_without_a_warning(name, drawn):
    """Issue 14: no matplotlib warning on stderr (missing glyphs, collapsed layouts), and a
    figure that stays legible: with 64 goals each panel draws the true goal, the decoy and the
    most likely other goal; the map legend names a dozen observers, then counts the rest."""
    scenario = crowded(64, 64, name)
    times = np.linspace(0.0, 590.0, 500)
    belief = np.full((500, 64), 1 / 64)
    line = np.array([scenario.start, scenario.goal_position])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        png = figures.plan_figure(scenario, {"dubious": line}, {o.name: belief for o in
                                                                scenario.observers}, times,
                                  title=f"{scenario.name}: {scenario.description}")
    assert png[:8] == PNG_SIGNATURE
    (fig,) = drawn
    legends = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes]
    assert len(legends[0]) == figures.MAX_LEGEND_OBSERVERS + 3  # + "more", start, dubious
    assert legends[0][figures.MAX_LEGEND_OBSERVERS] == "+ 52 more observers"
    assert [len(legend) for legend in legends[1:]] == [3] * 64
    assert legends[1][0] == "most likely of the 62 other goals"
    assert legends[1][1].endswith(" (true)") and legends[1][2].endswith(" (decoy)")
    # The names (not the "most likely of the ... other goals" line) are cut short.
    assert all(len(text) <= figures.MAX_LABEL_CHARS + len(" (decoy)") for text in legends[1][1:])
    for text in shown_texts(fig):
        assert len(text) <= figures.MAX_TITLE_CHARS + 3


def test_characters_the_font_lacks_are_drawn_as_their_codes(drawn, fig4):
    scenario = renamed(fig4, "漢字", "goal 目標 😀")  # DejaVu Sans has this emoji
    paths, _, times, beliefs = synthetic_plan(scenario)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        figures.plan_figure(scenario, paths, beliefs, times)
    texts = shown_texts(drawn[0])
    assert r"\u6f22\u5b57 (M=+1.00)" in texts and r"goal \u76ee\u6a19 😀 (true)" in texts


def test_a_long_belief_series_is_drawn_from_evenly_spaced_samples(drawn, fig4):
    paths, _, _, _ = synthetic_plan(fig4)
    times = np.arange(300_001) * 0.002
    belief = np.full((times.size, 3), 1 / 3)
    belief[:1234] = 0.0  # first seen at sample 1234
    figures.plan_figure(fig4, paths, {"green": belief}, times)
    lines = [line for line in drawn[0].axes[1].get_lines()]
    assert all(len(line.get_xdata()) <= figures.MAX_LINE_POINTS + 1 for line in lines)
    assert 1234 * 0.002 in set(lines[0].get_xdata())  # where the observer first sees it


# ----------------------------------------------------------------------------------------------
# What the figures say (docs/method.md section 12): no belief before first sight, identical
# paths named, one hue per observer, three file formats.


def goal_lines(ax) -> list:
    """The belief panel's lines, one per goal, in goal order."""
    return [line for line in ax.get_lines() if not line.get_label().startswith("_")]


def test_no_belief_line_before_the_observer_first_sees_the_robot(fig4, drawn):
    paths, _, times, beliefs = synthetic_plan(fig4)  # both observers first see it at t = 2 s
    figures.plan_figure(fig4, paths, beliefs, times)
    first = int(np.argmax(times >= 2.0))
    for panel, obs in zip(drawn[0].axes[1:], fig4.observers, strict=True):
        lines = goal_lines(panel)
        assert len(lines) == len(fig4.goals)
        for i, line in enumerate(lines):
            y = np.asarray(line.get_ydata(), dtype=float)
            assert np.all(np.isnan(y[:first]))  # a gap, not zeros
            np.testing.assert_array_equal(y[first:], beliefs[obs.name][first:, i])
        assert panel.get_legend().get_texts()[0].get_text() == "out of view"


def test_a_lone_sample_between_unseen_ones_is_drawn_as_a_dot(fig4, drawn):
    paths, _, times, beliefs = synthetic_plan(fig4)
    late = beliefs["green"].copy()
    late[:-1] = 0.0  # seen at the last sample only: a line of one point would not show
    figures.plan_figure(fig4, paths, {"green": late, "red": beliefs["red"]}, times)
    green, red = drawn[0].axes[1:]
    for line in goal_lines(green):
        assert line.get_marker() == "o" and list(line.get_markevery()) == [times.size - 1]
    assert all(line.get_marker() in ("None", None, "") for line in goal_lines(red))


def path_legend(fig: Figure) -> list[str]:
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    return texts[texts.index("start") + 1:]


def test_a_path_identical_to_another_says_so_in_the_legend(fig4, drawn):
    paths, _, times, beliefs = synthetic_plan(fig4)
    # As reproduce draws fig. 1: the baselines first, "dubious" last, max-decoy the same path.
    same = {"straight": paths["straight"], "max-legible": paths["straight"].copy(),
            "max-decoy": paths["dubious"].copy(), "dubious": paths["dubious"]}
    figures.plan_figure(fig4, same, beliefs, times)
    assert path_legend(drawn[0]) == ["straight", "max-legible (= straight)",
                                     "max-decoy (= dubious)", "dubious"]
    # Off by one ulp is another path: only the same waypoints, bit for bit, are named.
    near = dict(same, **{"max-decoy": np.nextafter(paths["dubious"], np.inf)})
    figures.plan_figure(fig4, near, beliefs, times)
    assert path_legend(drawn[1])[2] == "max-decoy"
    # Of three copies of dubious, each baseline points at dubious, not at the other.
    figures.plan_figure(fig4, {"dubious": paths["dubious"], "max-legible": paths["dubious"],
                               "max-decoy": paths["dubious"]}, beliefs, times)
    assert path_legend(drawn[2]) == ["dubious", "max-legible (= dubious)",
                                     "max-decoy (= dubious)"]


def hue_deg(rgb) -> float:
    r, g, b = (np.asarray(rgb[:3], dtype=float) / (255.0 if max(rgb[:3]) > 1 else 1.0))
    return float(np.degrees(np.arctan2(np.sqrt(3) * (g - b), 2 * r - g - b)) % 360)


def six_observers(fig4: Scenario) -> Scenario:
    """fig4 with three positive and three negative observers, signs interleaved."""
    square = ((-3.0, -3.0), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0))
    watchers = tuple(Observer(f"o{k}", m, square)
                     for k, m in enumerate((1.0, -1.0, 0.5, -0.5, 1.0, -0.25)))
    return dataclasses.replace(fig4, observers=watchers)


def test_observers_of_one_sign_have_distinct_hues_of_their_sign(fig4, drawn):
    scenario = six_observers(fig4)
    hues = figures.palette.observer_hues(scenario)
    assert len(set(hues)) == 6
    assert hues[0] == figures.palette.POSITIVE_COLOR and hues[1] == figures.palette.NEGATIVE_COLOR
    for obs, rgb in zip(scenario.observers, hues, strict=True):
        angle = hue_deg(rgb)
        if obs.positive:  # green-ish
            assert 75 <= angle <= 175, (obs.name, rgb, angle)
        else:  # red-ish: crimson to orange
            assert angle >= 320 or angle <= 25, (obs.name, rgb, angle)
    paths, _, times, beliefs = synthetic_plan(scenario)
    figures.plan_figure(scenario, paths, beliefs, times)
    fig = drawn[0]
    patches = [p for p in fig.axes[0].patches if p.get_label().startswith("o")]
    edges = [tuple(np.round(p.get_edgecolor()[:3], 3)) for p in patches]
    assert len(set(edges)) == 6
    # Each belief panel's title is in its observer's colour.
    for panel, rgb in zip(fig.axes[1:], hues, strict=True):
        title = panel.title if panel.title.get_text() else panel._left_title
        np.testing.assert_allclose(to_rgb(title.get_color()), np.array(rgb) / 255, atol=1e-3)


def test_one_observer_of_each_sign_keeps_plain_green_and_red(fig4):
    assert figures.palette.observer_hues(fig4) == [figures.palette.POSITIVE_COLOR,
                                                   figures.palette.NEGATIVE_COLOR]


@pytest.mark.slow
@pytest.mark.parametrize(("file_format", "magic"), [("png", PNG_SIGNATURE), ("svg", b"<?xml"),
                                                    ("pdf", b"%PDF-")])
def test_every_format_is_written_and_reproducible(fig4, file_format, magic):
    paths, snapshots, times, beliefs = synthetic_plan(fig4)
    files = []
    for _ in range(2):
        files.append(figures.plan_figure(fig4, paths, beliefs, times, file_format=file_format))
        files.append(figures.snapshot_figure(fig4, snapshots, file_format=file_format))
    assert files[0] == files[2] and files[1] == files[3]
    for content in files[:2]:
        assert content.startswith(magic)
        for stamp in (b"CreationDate", b"<dc:date>", b"Software", b"Producer"):
            assert stamp not in content, stamp
    if file_format == "svg":
        assert b"<svg" in files[0] and b"</svg>" in files[0]
    if file_format == "pdf":
        assert files[0].rstrip().endswith(b"%%EOF")


def test_an_unknown_format_is_refused_before_drawing(fig4):
    paths, snapshots, times, beliefs = synthetic_plan(fig4)
    with pytest.raises(ValueError, match=r"file_format = 'jpg': expected one of png, svg, pdf"):
        figures.plan_figure(fig4, paths, beliefs, times, file_format="jpg")
    with pytest.raises(ValueError, match=r"file_format = 'PNG'"):
        figures.snapshot_figure(fig4, snapshots, file_format="PNG")


def test_a_decoy_is_named_only_where_the_strategy_uses_one():
    """fig3a (one +1 observer) labelled G1 "(decoy)", and an ambiguous plan of
    hide-behind-wall printed "decoy G1": neither uses a decoy."""
    from types import SimpleNamespace

    from dubious_sim import cli
    from dubious_sim.commands.common import as_drawn
    from dubious_sim.review.palette import goal_labels
    from dubious_sim.world.scenario_file import load as load_scenario

    assert goal_labels(load_scenario("fig3a")) == ["G1", "G2", "G3 (true)"]
    assert goal_labels(load_scenario("fig3b-ambiguous")) == ["G1", "G2", "G3 (true)"]
    assert goal_labels(load_scenario("fig4-decoy")) == ["G1 (decoy)", "G2", "G3 (true)"]
    wall = load_scenario("hide-behind-wall")
    for strategy, labels, text in [
            ("ambiguous", ["G1", "G2 (true)", "G3"], "ambiguous: auto's best of 4 candidates"),
            ("decoy", ["G1 (decoy)", "G2 (true)", "G3"],
             "decoy, decoy G1: auto's best of 4 candidates")]:
        found = SimpleNamespace(label="dubious", strategy=strategy, decoy_goal="G1",
                                candidates=(1, 2, 3, 4))
        assert goal_labels(as_drawn(wall, found)) == labels
        assert cli._strategy_text(wall, found) == text


def test_long_names_and_titles_fit_the_figure_without_a_warning():
    """99-character names and a 300-character title without spaces made matplotlib warn
    "constrained_layout not applied" on stderr and the labels run off the figure."""
    from conftest import BASE_TOML

    from dubious_sim.world.scenario_file import loads

    long = "W" * 99
    text = (BASE_TOML.replace('"G1"', f'"{long}1"').replace('"G3"', f'"{long}3"')
            .replace('name = "green"', f'name = "{long}g"')
            .replace('name = "red"', f'name = "{long}r"'))
    s = loads(text, label="s.toml")
    t = np.linspace(0.0, 10.0, 50)
    line = np.array([s.start, s.goal_position])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        figures.plan_figure(s, {"dubious": line, "straight": line},
                            {o.name: np.full((50, 3), 1 / 3) for o in s.observers}, t,
                            title="T" * 300)
        figures.snapshot_figure(s, {0: line, 10: line}, title="T" * 300)
    assert figures._wrapped("T" * 300).count("\n") == 3
    assert figures._map_label(f"{long}1", f"{long[:23]}… (decoy)") == f"{long[:23]}… (decoy)"


def test_palette_colours_are_distinct():
    """The direct plan's purple (106, 61, 154) was the third goal's (148, 103, 189)."""
    from dubious_sim.review import palette

    direct = np.array(palette.PLAN_COLORS["direct"], dtype=float)
    others = [*palette.GOAL_COLORS, *palette.POSITIVE_HUES, *palette.NEGATIVE_HUES,
              palette.OTHER_PLAN_COLOR, palette.OBSTACLE_COLOR,
              *(c for k, c in palette.PLAN_COLORS.items() if k != "direct")]
    assert min(np.linalg.norm(np.array(others, dtype=float) - direct, axis=1)) > 100


def test_the_sweep_summary_has_a_key_for_its_marks(monkeypatch):
    """summary.png drew boxes, lines, dots and diamonds with nothing saying which is which."""
    drawn = []
    save = figures._saved
    monkeypatch.setattr(figures, "_saved", lambda fig, fmt: drawn.append(fig) or save(fig, fmt))
    rng = np.random.default_rng(0)
    png = figures.sweep_figure({"a": rng.normal(size=20)}, {"a": rng.normal(size=20)}, title="t")
    assert png.startswith(b"\x89PNG")
    (fig,) = drawn
    (key,) = fig.legends
    assert [t.get_text() for t in key.get_texts()] == [
        "quartiles", "median", "whiskers (1.5 box lengths)", "mean", "a job", "no gain"]


# ----------------------------------------------------------------------------------------------
# Every spell out of view is shaded, not only the time before the first sight.


def test_out_of_view_spans_are_the_runs_of_false_each_up_to_the_next_seen_sample():
    from dubious_sim.review.figure_layout import out_of_view_spans

    t = np.arange(7.0) * 0.5
    mask = np.array([False, False, True, True, False, True, False])
    assert out_of_view_spans(t, mask) == [(0.0, 1.0), (2.0, 2.5), (3.0, 3.0)]
    assert out_of_view_spans(t, np.ones(7, bool)) == []
    assert out_of_view_spans(t, np.zeros(7, bool)) == [(0.0, 3.0)]
    with pytest.raises(ValueError, match="visible: shape"):
        out_of_view_spans(t, mask[:-1])


def shaded_spans(ax) -> list[tuple[float, float]]:
    """The x ranges of the panel's "out of view" shading, in order."""
    (shade,) = [c for c in ax.collections if c.get_label() == "out of view"]
    spans = []
    for path in shade.get_paths():
        xs = path.vertices[:, 0]
        spans.append((float(xs.min()), float(xs.max())))
    return sorted(spans)


def test_every_spell_out_of_view_is_shaded_with_one_legend_entry(fig4, drawn):
    from dubious_sim.observers import scores

    # Back and forth along y = 0 through both boxes (green x in [-3, 1], red x in [-1, 3]):
    # the robot leaves each view and enters it again.
    s = np.linspace(0.0, 3.0, 121)
    x = -6.0 + 8.0 * (1.0 - np.abs((s % 2.0) - 1.0))  # -6 -> 2 -> -6 -> 2
    path = np.c_[x, np.zeros_like(x)]
    evaluation = scores.evaluate(fig4, path)
    names = [o.name for o in fig4.observers]
    beliefs = {n: evaluation.beliefs[k] for k, n in enumerate(names)}
    visible = {n: evaluation.visible[k] for k, n in enumerate(names)}
    times = np.arange(path.shape[0], dtype=float)
    figures.plan_figure(fig4, {"dubious": path}, beliefs, times, visible=visible,
                        time_label="waypoint step")
    for panel, name in zip(drawn[0].axes[1:], names, strict=True):
        mask = visible[name]
        runs, start = [], None  # the False runs, found by walking the mask
        for j, seen in enumerate(mask):
            if not seen and start is None:
                start = j
            if seen and start is not None:
                runs.append((times[start], times[j]))
                start = None
        if start is not None:
            runs.append((times[start], times[-1]))
        # Before the first sight, and at least once after it: not only "not seen yet".
        assert len(runs) >= 2 and runs[1][0] > times[np.argmax(mask)]
        assert shaded_spans(panel) == runs
        legend = [t.get_text() for t in panel.get_legend().get_texts()]
        assert legend.count("out of view") == 1
        # Out of view after a sight the belief is held, so its line goes on through the shade.
        later = np.flatnonzero(~mask & (np.cumsum(mask) > 0))
        y = np.asarray(goal_lines(panel)[0].get_ydata(), dtype=float)
        assert later.size and np.all(np.isfinite(y[later]))


def test_a_visibility_mask_of_the_wrong_length_or_name_is_refused(fig4):
    paths, _, times, beliefs = synthetic_plan(fig4)
    with pytest.raises(ValueError, match=r"visible\['green'\]: shape"):
        figures.plan_figure(fig4, paths, beliefs, times,
                            visible={"green": np.ones(times.size - 1, bool)})
    with pytest.raises(ValueError, match="visible: 'blue' has no beliefs"):
        figures.plan_figure(fig4, paths, beliefs, times, visible={"blue": np.ones(times.size)})
