"""Checks a parsed scenario TOML document field by field (SPEC 10, 11) into `scenario` records.

Split from `scenario.py` (which holds the records and the `load` entry points) because the
checks are most of the code: one method per section, each message naming the field.
"""

from __future__ import annotations

import math
from typing import Any

import shapely

from dubious_sim.errors import ScenarioError
from dubious_sim.planning.stomp import WEIGHTINGS
from dubious_sim.world.scenario import (
    MAX_COORDINATE,
    MAX_GOALS,
    MAX_ITERATIONS,
    MAX_NAME_LENGTH,
    MAX_OBSERVERS,
    MAX_REGION_VERTICES,
    MAX_ROLLOUT_CELLS,
    MAX_ROLLOUTS,
    MAX_WAYPOINTS,
    NORMALIZATIONS,
    SCENARIO_ID,
    STRATEGIES,
    Goal,
    Observer,
    PlannerSettings,
    RobotLimits,
    Scenario,
)


class ScenarioParser:
    """Checks one parsed TOML document field by field (SPEC 11), once, before any loop."""

    def __init__(self, label: str) -> None:
        self.label = label

    def fail(self, where: str, value: Any, expected: str) -> ScenarioError:
        return ScenarioError(f"{self.label}: {where} = {_show(value)}: {expected}")

    def missing(self, where: str, expected: str) -> ScenarioError:
        return ScenarioError(f"{self.label}: {where}: missing; expected {expected}")

    # --- generic field readers --------------------------------------------------------------

    def table(self, data: Any, where: str, keys: tuple[str, ...]) -> dict[str, Any]:
        if not isinstance(data, dict):
            raise self.fail(where, data, "expected a table")
        unknown = [k for k in data if k not in keys]
        if unknown:
            prefix = f"{where}." if where else ""
            raise ScenarioError(f"{self.label}: unknown key '{prefix}{_key(unknown[0])}' "
                                f"(valid keys: {', '.join(keys)})")
        return data

    def string(self, data: dict[str, Any], key: str, where: str, *, default: str | None = None,
               choices: tuple[str, ...] | None = None) -> str:
        if key not in data:
            if default is not None:
                return default
            raise self.missing(where, "a string")
        value = data[key]
        if not isinstance(value, str):
            raise self.fail(where, value, "expected a string")
        if choices is not None and value not in choices:
            raise self.fail(where, value, f"expected one of {', '.join(choices)}")
        return value

    def name(self, data: dict[str, Any], where: str) -> str:
        value = self.string(data, "name", where)
        if not value.strip():
            raise self.fail(where, value, "expected a non-empty name")
        if not value.isprintable():
            raise self.fail(where, value, "expected a name without control characters")
        if len(value) > MAX_NAME_LENGTH:
            raise self.fail(where, value, f"expected at most {MAX_NAME_LENGTH} characters")
        return value

    def number(self, value: Any, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(where, value, "expected a number")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.fail(where, value, "expected a finite number")
        if abs(value) > MAX_COORDINATE:
            raise self.fail(where, value, f"expected a magnitude of at most {MAX_COORDINATE:g}")
        return float(value)

    def positive(self, data: dict[str, Any], key: str, where: str, default: float) -> float:
        if key not in data:
            return default
        value = self.number(data[key], where)
        if value <= 0:
            raise self.fail(where, data[key], "must be > 0")
        return value

    def integer(self, data: dict[str, Any], key: str, where: str, default: int, *,
                low: int, high: int) -> int:
        if key not in data:
            return default
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(where, value, "expected an integer")
        if value < low:
            raise self.fail(where, value, f"must be >= {low}")
        if value > high:
            raise self.fail(where, value, f"must be <= {high} (hard cap)")
        return value

    def vector(self, data: dict[str, Any], key: str, where: str, length: int) -> tuple[float, ...]:
        if key not in data:
            raise self.missing(where, f"a list of {length} numbers")
        value = data[key]
        if not isinstance(value, list) or len(value) != length:
            raise self.fail(where, value, f"expected a list of {length} numbers")
        return tuple(self.number(v, f"{where}[{i}]") for i, v in enumerate(value))

    def point(self, data: dict[str, Any], key: str, where: str) -> tuple[float, float]:
        x, y = self.vector(data, key, where, 2)
        return (x, y)

    def items(self, data: dict[str, Any], key: str, where: str) -> list[Any]:
        if key not in data:
            raise self.missing(where, f"one or more [[{key}]] tables")
        value = data[key]
        if not isinstance(value, list):
            raise self.fail(where, value, f"expected one or more [[{key}]] tables")
        return value

    # --- sections ---------------------------------------------------------------------------

    def scenario(self, data: dict[str, Any]) -> Scenario:
        top = self.table(data, "", ("name", "description", "environment", "goals", "task",
                                    "observers", "planner", "robot"))
        name = self.name(top, "name")
        if not SCENARIO_ID.fullmatch(name):
            raise self.fail("name", name, "expected an id of letters, digits, '.', '_' and '-' "
                            "(it names the output folder runs/<name>)")
        description = self.string(top, "description", "description", default="")
        if "environment" not in top:
            raise self.missing("environment", "an [environment] table with bounds and start")
        env = self.table(top["environment"], "environment", ("bounds", "start"))
        bounds = self.bounds(env)
        start = self.point(env, "start", "environment.start")
        self.inside(bounds, start, "environment.start")
        goals = self.goals(top, bounds)
        if "task" not in top:
            raise self.missing("task", "a [task] table with true_goal")
        task = self.table(top["task"], "task", ("true_goal", "decoy_goal", "strategy"))
        names = tuple(g.name for g in goals)
        true_goal = self.goal_name(task, "true_goal", names)
        decoy_goal = self.goal_name(task, "decoy_goal", names) if "decoy_goal" in task else None
        if decoy_goal is not None and decoy_goal == true_goal:
            raise self.fail("task.decoy_goal", decoy_goal, "must differ from task.true_goal")
        if start == goals[names.index(true_goal)].position:
            raise self.fail("environment.start", list(start),
                            f"must differ from the true goal {true_goal}'s position")
        strategy = self.string(task, "strategy", "task.strategy", default="decoy",
                               choices=STRATEGIES)
        observers = self.observers(top)
        if decoy_goal is None:
            for i, obs in enumerate(observers):
                if not obs.positive:
                    raise self.missing(
                        "task.decoy_goal",
                        f"a goal name, since observers[{i}] ({obs.name}) has a negative motive",
                    )
        planner = self.planner(top.get("planner", {}), len(observers))
        robot = self.robot(top.get("robot", {}))
        return Scenario(name=name, description=description, bounds=bounds, start=start,
                        goals=goals, true_goal=true_goal, decoy_goal=decoy_goal,
                        strategy=strategy, observers=observers, planner=planner, robot=robot)

    def bounds(self, env: dict[str, Any]) -> tuple[float, float, float, float]:
        xmin, ymin, xmax, ymax = self.vector(env, "bounds", "environment.bounds", 4)
        if xmin >= xmax:
            raise self.fail("environment.bounds", [xmin, ymin, xmax, ymax],
                            "expected xmin < xmax in [xmin, ymin, xmax, ymax]")
        if ymin >= ymax:
            raise self.fail("environment.bounds", [xmin, ymin, xmax, ymax],
                            "expected ymin < ymax in [xmin, ymin, xmax, ymax]")
        return (xmin, ymin, xmax, ymax)

    def inside(self, bounds: tuple[float, ...], p: tuple[float, float], where: str) -> None:
        xmin, ymin, xmax, ymax = bounds
        if not (xmin <= p[0] <= xmax and ymin <= p[1] <= ymax):
            raise self.fail(where, list(p), f"must lie inside environment.bounds {list(bounds)}")

    def goals(self, top: dict[str, Any], bounds: tuple[float, ...]) -> tuple[Goal, ...]:
        raw = self.items(top, "goals", "goals")
        if len(raw) < 2:
            raise ScenarioError(f"{self.label}: goals: {len(raw)} given; expected at least 2")
        if len(raw) > MAX_GOALS:
            raise ScenarioError(f"{self.label}: goals: {len(raw)} given; at most {MAX_GOALS}"
                                " (hard cap)")
        goals: list[Goal] = []
        for i, item in enumerate(raw):
            where = f"goals[{i}]"
            g = self.table(item, where, ("name", "position", "prior"))
            name = self.name(g, f"{where}.name")
            position = self.point(g, "position", f"{where}.position")
            self.inside(bounds, position, f"{where}.position")
            prior = self.positive(g, "prior", f"{where}.prior", 1.0)
            for j, other in enumerate(goals):
                if other.name == name:
                    raise self.fail(f"{where}.name", name, f"duplicate of goals[{j}].name")
                if other.position == position:
                    raise self.fail(f"{where}.position", list(position),
                                    f"must differ from goals[{j}] ({other.name})")
            goals.append(Goal(name=name, position=position, prior=prior))
        return tuple(goals)

    def goal_name(self, task: dict[str, Any], key: str, names: tuple[str, ...]) -> str:
        if key not in task:
            raise self.missing(f"task.{key}", f"a goal name (goals: {', '.join(names)})")
        value = self.string(task, key, f"task.{key}")
        if value not in names:
            raise self.fail(f"task.{key}", value, f"unknown goal (goals: {', '.join(names)})")
        return value

    def observers(self, top: dict[str, Any]) -> tuple[Observer, ...]:
        raw = self.items(top, "observers", "observers")
        if not raw:
            raise ScenarioError(f"{self.label}: observers: none given; expected at least 1")
        if len(raw) > MAX_OBSERVERS:
            raise ScenarioError(f"{self.label}: observers: {len(raw)} given; at most "
                                f"{MAX_OBSERVERS} (hard cap)")
        observers: list[Observer] = []
        for i, item in enumerate(raw):
            where = f"observers[{i}]"
            o = self.table(item, where, ("name", "motive", "box", "region"))
            name = self.name(o, f"{where}.name")
            for j, other in enumerate(observers):
                if other.name == name:
                    raise self.fail(f"{where}.name", name, f"duplicate of observers[{j}].name")
            if "motive" not in o:
                raise self.missing(f"{where}.motive", "a number in [-1, 1]")
            motive = self.number(o["motive"], f"{where}.motive")
            if not -1.0 <= motive <= 1.0:
                raise self.fail(f"{where}.motive", o["motive"], "must lie in [-1, 1]")
            observers.append(Observer(name=name, motive=motive, region=self.region(o, where)))
        return tuple(observers)

    def region(self, o: dict[str, Any], where: str) -> tuple[tuple[float, float], ...]:
        if ("box" in o) == ("region" in o):
            raise ScenarioError(f"{self.label}: {where}: expected exactly one of box = [xmin, "
                                "ymin, xmax, ymax] or region = [[x, y], ...]")
        if "box" in o:
            xmin, ymin, xmax, ymax = self.vector(o, "box", f"{where}.box", 4)
            if xmin >= xmax or ymin >= ymax:
                raise self.fail(f"{where}.box", o["box"],
                                "expected xmin < xmax and ymin < ymax (a box with area)")
            return ((xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax))
        raw = o["region"]
        field_name = f"{where}.region"
        if not isinstance(raw, list) or not raw:
            raise self.fail(field_name, raw, "expected a list of [x, y] vertices (at least 3)")
        if len(raw) > MAX_REGION_VERTICES:
            raise ScenarioError(f"{self.label}: {field_name}: {len(raw)} vertices given; at most "
                                f"{MAX_REGION_VERTICES} (hard cap)")
        pts: list[tuple[float, float]] = []
        for k, v in enumerate(raw):
            if not isinstance(v, list) or len(v) != 2:
                raise self.fail(f"{field_name}[{k}]", v, "expected [x, y]")
            pts.append((self.number(v[0], f"{field_name}[{k}][0]"),
                        self.number(v[1], f"{field_name}[{k}][1]")))
        if len(pts) > 1 and pts[0] == pts[-1]:
            pts.pop()  # an explicitly closed ring is fine
        if len(pts) < 3:
            raise self.fail(field_name, raw, "expected at least 3 distinct vertices")
        if len(set(pts)) != len(pts):
            raise self.fail(field_name, raw, "repeated vertex; expected a simple polygon")
        xmin, ymin, xmax, ymax = shapely.MultiPoint(pts).bounds
        tiny = 1e-12 * max(xmax - xmin, ymax - ymin, 1.0) ** 2
        # Collinear vertices first: their ring doubles back on itself, which is not the
        # self-intersection a user should be told about.
        if shapely.MultiPoint(pts).convex_hull.area <= tiny:
            raise self.fail(field_name, raw, "degenerate (no area); expected a simple polygon")
        if not shapely.LinearRing(pts).is_simple:
            raise self.fail(field_name, raw, "self-intersecting; expected a simple polygon")
        if shapely.Polygon(pts).area <= tiny:
            raise self.fail(field_name, raw, "degenerate (no area); expected a simple polygon")
        return tuple(pts)

    def planner(self, raw: Any, n_observers: int) -> PlannerSettings:
        keys = ("waypoints", "iterations", "rollouts", "temperature", "noise_divisor",
                "weighting", "normalize", "seed", "tolerance")
        p = self.table(raw, "planner", keys)
        d = PlannerSettings()
        settings = PlannerSettings(
            waypoints=self.integer(p, "waypoints", "planner.waypoints", d.waypoints,
                                   low=3, high=MAX_WAYPOINTS),
            iterations=self.integer(p, "iterations", "planner.iterations", d.iterations,
                                    low=1, high=MAX_ITERATIONS),
            rollouts=self.integer(p, "rollouts", "planner.rollouts", d.rollouts,
                                  low=1, high=MAX_ROLLOUTS),
            temperature=self.positive(p, "temperature", "planner.temperature", d.temperature),
            noise_divisor=self.positive(p, "noise_divisor", "planner.noise_divisor",
                                        d.noise_divisor),
            weighting=self.string(p, "weighting", "planner.weighting", default=d.weighting,
                                  choices=WEIGHTINGS),
            normalize=self.string(p, "normalize", "planner.normalize", default=d.normalize,
                                  choices=NORMALIZATIONS),
            seed=self.integer(p, "seed", "planner.seed", d.seed, low=0, high=2**63 - 1),
            tolerance=self.non_negative(p, "tolerance", "planner.tolerance", d.tolerance),
        )
        cells = settings.rollouts * settings.waypoints * (n_observers + 2)
        if cells > MAX_ROLLOUT_CELLS:
            raise self.fail("planner.rollouts", settings.rollouts,
                            f"rollouts x waypoints x (observers + 2) = {cells} exceeds the hard "
                            f"cap {MAX_ROLLOUT_CELLS}")
        return settings

    def non_negative(self, data: dict[str, Any], key: str, where: str, default: float) -> float:
        if key not in data:
            return default
        value = self.number(data[key], where)
        if value < 0:
            raise self.fail(where, data[key], "must be >= 0")
        return value

    def robot(self, raw: Any) -> RobotLimits:
        r = self.table(raw, "robot", ("max_velocity", "max_acceleration", "max_jerk"))
        d = RobotLimits()
        values = {}
        for key in ("max_velocity", "max_acceleration", "max_jerk"):
            if key not in r:
                values[key] = getattr(d, key)
                continue
            vec = self.point(r, key, f"robot.{key}")
            if min(vec) <= 0:
                raise self.fail(f"robot.{key}", r[key], "every limit must be > 0")
            values[key] = vec
        return RobotLimits(**values)


def printable_label(text: str) -> str:
    """A file name for a message: as given, or escaped when it would break the line."""
    return text if text.isprintable() else repr(text)


def _key(key: str) -> str:
    """A TOML key for a message: escaped when not printable (a quoted key may hold a newline)."""
    text = key if key.isprintable() else repr(key)[1:-1]
    return text if len(text) <= 60 else text[:57] + "..."


def _show(value: Any, depth: int = 0) -> str:
    """A short rendering of a user value for a message (TOML-like, one line).

    Bounded work whatever the value: lists deeper than a few levels show as [...], and a list
    stops rendering once the line is long (a region may hold 1000 vertices, and TOML arrays
    nest as deep as the parser's stack allows).
    """
    if isinstance(value, str):
        return repr(value) if len(value) <= 60 else repr(value[:57] + "...")
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return f"{value:.1f}"
    if isinstance(value, int) and abs(value) >= 10**24:  # TOML integers may have 4300 digits
        digits = len(str(abs(value)))
        return f"{str(value)[:12]}...({digits} digits)"
    if isinstance(value, list):
        if depth >= 4:
            return "[...]"
        parts: list[str] = []
        size = 0
        for v in value:
            parts.append(_show(v, depth + 1))
            size += len(parts[-1]) + 2
            if size > 80:
                break
        text = "[" + ", ".join(parts) + "]"
        return text if len(text) <= 80 else text[:77] + "..."
    if isinstance(value, dict):
        return "{...}"
    return str(value)
