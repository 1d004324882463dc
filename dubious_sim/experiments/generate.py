"""Generated scenario suites: random but valid MMLO-LMP problems, the same for the same seed
(docs/method.md section 14).

Each scenario is drawn from its own generator, `numpy.random.default_rng([seed, index])`, so
scenario k of a suite is the same whatever the suite's size. A draw is written as TOML, read
back through the scenario file's own checks (`scenario_file.loads`), and kept only if the
scenario it describes has a collision-free shortest path S -> G_R that at least one observer
sees; otherwise the same generator draws again. What is checked is therefore exactly what is
written.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dubious_sim.errors import InputError, ScenarioError
from dubious_sim.observers import visibility
from dubious_sim.world import files, precomputed, scenario_file
from dubious_sim.world.scenario import Scenario

MAX_COUNT = 10_000
"""Most scenarios one suite holds (a sweep over more is better made of several suites)."""
MAX_GOALS = 12
"""Most goals a generated scenario has: more no longer fit at `GOAL_SPACING` on the goal side
of the smallest map."""
MAX_OBSERVERS = 16
"""Most observers a generated scenario has."""
MAX_OBSTACLES = 12
"""Most obstacles a generated scenario has: more leave the smallest map without a way through
too often for rejection sampling to be quick."""
MAX_DRAWS = 500
"""Draws per scenario before giving up (a few usually suffice; see `generate`)."""
GOAL_SPACING = 1.5
"""Smallest distance between two goals, [m]."""
CLEARANCE = 0.3
"""Room kept between the robot's grown body at the start or a goal and any obstacle, and
between obstacles, [m], so that generated worlds have no slivers of free space."""
DIGITS = 2
"""Every coordinate is written rounded to this many decimals (centimetres)."""
MOTIVES = (0.25, 0.5, 0.75, 1.0)
"""Magnitudes an observer's motive is drawn from."""
ROBOT_RADIUS = 0.15
"""The robot's radius the checks assume: the scenario file's default (it writes no [robot])."""


@dataclass(frozen=True)
class SuiteSettings:
    """What a generated suite holds (the options of `dubious-sim generate`)."""

    count: int
    """Number of scenarios, 1 to `MAX_COUNT`."""
    seed: int = 0
    """Seed of the suite: scenario k is drawn from default_rng([seed, k])."""
    goals: int = 3
    """Goals per scenario, 2 to `MAX_GOALS`."""
    observers: int = 2
    """Observers per scenario, 1 to `MAX_OBSERVERS`; with two or more, at least one positive
    and one negative."""
    obstacles: int = 0
    """Box obstacles per scenario, 0 to `MAX_OBSTACLES`."""
    sensors: bool = False
    """Field-of-view sensors (occluded by obstacles) instead of box regions."""

    def __post_init__(self) -> None:
        for name in ("count", "seed", "goals", "observers", "obstacles"):
            problem = setting_problem(name, getattr(self, name))
            if problem is not None:
                raise InputError(f"SuiteSettings.{name} = {getattr(self, name)!r}: {problem}")


LIMITS = {"count": (1, MAX_COUNT), "seed": (0, 2**63 - 1), "goals": (2, MAX_GOALS),
          "observers": (1, MAX_OBSERVERS), "obstacles": (0, MAX_OBSTACLES)}
"""The integer settings of a suite: inclusive [low, high]."""


def setting_problem(name: str, value: object) -> str | None:
    """What is wrong with one integer setting of a suite, or None."""
    low, high = LIMITS[name]
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        return f"expected an integer in [{low}, {high}]"
    return None


@dataclass(frozen=True)
class GeneratedScenario:
    """One scenario of a suite."""

    name: str
    """Its id, e.g. "gen-0-0001" (also the file's stem)."""
    text: str
    """The scenario file's TOML text, as written."""
    scenario: Scenario
    """The text as `scenario_file.loads` reads it."""
    draws: int
    """Draws it took (1 when the first draw was valid)."""


def generate(settings: SuiteSettings) -> list[GeneratedScenario]:
    """The suite's scenarios, in order.

    Raises:
        InputError: a scenario found no valid draw in `MAX_DRAWS` (too many obstacles or goals
            for the map, which the caps make unlikely).
    """
    return [scenario(settings, k) for k in range(1, settings.count + 1)]


def scenario(settings: SuiteSettings, index: int) -> GeneratedScenario:
    """Scenario `index` (1-based) of the suite, from default_rng([seed, index])."""
    rng = np.random.default_rng([settings.seed, index])
    name = f"gen-{settings.seed}-{index:04d}"
    for draw in range(1, MAX_DRAWS + 1):
        text = _draw(rng, settings, name)
        if text is None:
            continue
        s = scenario_file.loads(text, label=f"{name}.toml")
        if _usable(s):
            return GeneratedScenario(name=name, text=text, scenario=s, draws=draw)
    raise InputError(f"dubious-sim generate: scenario {name}: no valid scenario in {MAX_DRAWS} "
                     f"draws with {settings.goals} goals and {settings.obstacles} obstacles; "
                     "ask for fewer")


def existing_suite(folder: Path, settings: SuiteSettings) -> list[str] | None:
    """The names of the suite's scenarios, if `folder` already holds exactly its files, byte
    for byte, and nothing else (a suite kept in a repository: a clone has the files but no
    manifest, so `--force` could not replace it); else None. Only regular files are read
    (never a symlink, FIFO or device), each no larger than a scenario file may be; a folder
    that differs anywhere is not this suite, and is left to `--force`'s own rules."""
    expected = [f"gen-{settings.seed}-{k:04d}.toml" for k in range(1, settings.count + 1)]
    try:
        if os.path.islink(folder) or not folder.is_dir():
            return None
        names = sorted(e.name for e in folder.iterdir())
    except OSError:
        return None
    if names != sorted(expected):
        return None
    found = []
    for index, name in enumerate(expected, start=1):
        try:
            held = files.read_bounded(folder / name, scenario_file.MAX_FILE_BYTES, follow=False)
        except (OSError, files.ReadRefused):
            return None
        made = scenario(settings, index)
        if held != made.text.encode("utf-8"):
            return None
        found.append(made.name)
    return found


def _usable(s: Scenario) -> bool:
    """A shortest collision-free path S -> G_R exists and some observer sees part of it."""
    try:
        path = precomputed.initial_path(s)
    except ScenarioError:
        return False
    return bool(visibility.masks(s, path).any())


def _draw(rng: np.random.Generator, settings: SuiteSettings, name: str) -> str | None:
    """One draw as TOML text, or None when a placement failed (the caller draws again)."""
    width = round(rng.uniform(24.0, 40.0)) / 2  # 12 to 20 m by half metres
    height = round(rng.uniform(16.0, 28.0)) / 2  # 8 to 14 m
    bounds = (-width / 2, -height / 2, width / 2, height / 2)
    # The start on one side, the goals across the map on the other (the paper's layout),
    # mirrored at random so that suites do not all run left to right.
    flip = np.where(rng.random(2) < 0.5, -1.0, 1.0)
    start = flip * np.array([rng.uniform(-0.45, -0.35) * width,
                             rng.uniform(-0.3, 0.3) * height])
    goals = _goals(rng, settings.goals, width, height, flip)
    if goals is None:
        return None
    obstacles = _obstacles(rng, settings.obstacles, bounds, [start, *goals])
    if obstacles is None:
        return None
    true = int(rng.integers(settings.goals))
    decoy = int(rng.choice([g for g in range(settings.goals) if g != true]))
    motives = _motives(rng, settings.observers)
    lines = [f'name = "{name}"',
             f'description = "{_description(settings)}"',
             "", "[environment]",
             f"bounds = {_list(bounds)}",
             f"start = {_list(start)}"]
    for g, position in enumerate(goals):
        lines += ["", "[[goals]]", f'name = "G{g + 1}"', f"position = {_list(position)}"]
    lines += ["", "[task]", f'true_goal = "G{true + 1}"', f'decoy_goal = "G{decoy + 1}"',
              'strategy = "decoy"']
    counts = {True: 0, False: 0}
    for motive in motives:
        counts[motive >= 0] += 1
        who = "ally" if motive >= 0 else "adversary"
        lines += ["", "[[observers]]", f'name = "{who}-{counts[motive >= 0]}"',
                  f"motive = {_number(motive)}"]
        if settings.sensors:
            aim = goals[true] if rng.random() < 0.5 else start
            lines.append(f"sensor = {_sensor(rng, bounds, obstacles, aim)}")
        else:
            lines.append(f"box = {_list(_region(rng, bounds))}")
    for k, box in enumerate(obstacles):
        lines += ["", "[[obstacles]]", f'name = "block-{k + 1}"', f"box = {_list(box)}"]
    return "\n".join(lines) + "\n"


def _goals(rng: np.random.Generator, n: int, width: float, height: float,
           flip: np.ndarray) -> list[np.ndarray] | None:
    """n goals on the far side, at least `GOAL_SPACING` apart, or None."""
    goals: list[np.ndarray] = []
    for _ in range(50 * n):
        if len(goals) == n:
            break
        g = flip * np.array([rng.uniform(0.2, 0.42) * width, rng.uniform(-0.42, 0.42) * height])
        g = np.round(g, DIGITS)
        if all(np.hypot(*(g - h)) >= GOAL_SPACING for h in goals):
            goals.append(g)
    return goals if len(goals) == n else None


def _obstacles(rng: np.random.Generator, n: int, bounds: tuple[float, ...],
               keep_free: list[np.ndarray]) -> list[tuple[float, ...]] | None:
    """n boxes between the start and the goals, clear of the start, the goals and each other
    by `CLEARANCE` (beyond the robot's radius), or None."""
    xmin, ymin, xmax, ymax = bounds
    boxes: list[tuple[float, ...]] = []
    for _ in range(50 * n):
        if len(boxes) == n:
            break
        w, h = rng.uniform(0.6, 3.0), rng.uniform(0.6, 3.0)
        cx = rng.uniform(0.6 * xmin, 0.6 * xmax)
        cy = rng.uniform(ymin + h / 2, ymax - h / 2)
        box = tuple(_round(v) for v in (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2))
        if box[0] < xmin or box[2] > xmax or box[1] < ymin or box[3] > ymax:
            continue
        room = ROBOT_RADIUS + CLEARANCE
        if any(_box_distance(box, p) < room for p in keep_free):
            continue
        if any(_boxes_gap(box, other) < 2 * room for other in boxes):
            continue  # no slot too narrow for the robot between two blocks
        boxes.append(box)
    return boxes if len(boxes) == n else None


def _motives(rng: np.random.Generator, n: int) -> list[float]:
    """n motives; with two or more, the first positive and the second negative (mixed
    motives are what the method is for), the rest of either sign."""
    signs = [1.0, -1.0][:n] + list(np.where(rng.random(max(n - 2, 0)) < 0.5, 1.0, -1.0))
    if n == 1:
        signs = [1.0 if rng.random() < 0.5 else -1.0]
    return [float(sign * MOTIVES[int(rng.integers(len(MOTIVES)))]) for sign in signs]


def _region(rng: np.random.Generator, bounds: tuple[float, ...]) -> tuple[float, ...]:
    """A box inside E of 20 to 60 % of its width and height."""
    xmin, ymin, xmax, ymax = bounds
    w, h = rng.uniform(0.2, 0.6) * (xmax - xmin), rng.uniform(0.2, 0.6) * (ymax - ymin)
    x0, y0 = rng.uniform(xmin, xmax - w), rng.uniform(ymin, ymax - h)
    return tuple(_round(v) for v in (x0, y0, min(x0 + w, xmax), min(y0 + h, ymax)))


def _sensor(rng: np.random.Generator, bounds: tuple[float, ...],
            obstacles: list[tuple[float, ...]], aim: np.ndarray) -> str:
    """A sensor in the open somewhere in E, looking about towards `aim` (the true goal or the
    start), as a TOML inline table."""
    xmin, ymin, xmax, ymax = bounds
    diagonal = math.hypot(xmax - xmin, ymax - ymin)
    while True:  # the obstacles cover well under half of E: this ends after a few tries
        p = np.array([rng.uniform(xmin, xmax), rng.uniform(ymin, ymax)])
        if all(_box_distance(box, p) >= CLEARANCE for box in obstacles):
            break
    towards = aim - p
    heading = math.degrees(math.atan2(towards[1], towards[0])) + rng.uniform(-30.0, 30.0)
    heading = (heading + 180.0) % 360.0 - 180.0
    fov = rng.uniform(60.0, 150.0)
    reach = rng.uniform(0.35, 0.7) * diagonal
    return (f"{{ position = {_list(p)}, heading_deg = {_number(heading)}, "
            f"fov_deg = {_number(fov)}, range = {_number(reach)} }}")


def _description(settings: SuiteSettings) -> str:
    views = "sensors" if settings.sensors else "box regions"
    obstacles = f", {settings.obstacles} obstacles" if settings.obstacles else ""
    return (f"Generated (dubious-sim generate --seed {settings.seed}): {settings.goals} goals, "
            f"{settings.observers} observers ({views}){obstacles}.")


def _box_distance(box: tuple[float, ...], p: np.ndarray) -> float:
    """Distance from point p to the box [x0, y0, x1, y1] (0 inside)."""
    dx = max(box[0] - p[0], 0.0, p[0] - box[2])
    dy = max(box[1] - p[1], 0.0, p[1] - box[3])
    return math.hypot(dx, dy)


def _boxes_gap(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    """Distance between two boxes (0 when they overlap)."""
    dx = max(a[0] - b[2], 0.0, b[0] - a[2])
    dy = max(a[1] - b[3], 0.0, b[1] - a[3])
    return math.hypot(dx, dy)


def _round(value: float) -> float:
    return round(float(value), DIGITS) + 0.0  # + 0.0: never "-0.0"


def _number(value: float) -> str:
    """A TOML float, rounded to `DIGITS` decimals: repr keeps the decimal point ("4.0")."""
    return repr(_round(value))


def _list(values) -> str:
    return "[" + ", ".join(_number(v) for v in values) + "]"
