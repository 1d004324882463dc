"""Reading a scenario file: parse the TOML, check it field by field, build `scenario` records.

docs/formats.md section 1 is the schema, section 5 the error messages: one line naming the file,
the field and what was expected, before any work is done.
"""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import shapely

from dubious_sim.errors import ScenarioError
from dubious_sim.world import files, team_file
from dubious_sim.world.scenario import (
    DIFF_DRIVE_LIMITS,
    KNOWLEDGE,
    MAX_COORDINATE,
    MAX_DESCRIPTION_LENGTH,
    MAX_GOALS,
    MAX_KEYFRAMES,
    MAX_NAME_LENGTH,
    MAX_OBSERVERS,
    MAX_OBSTACLE_WORK,
    MAX_OBSTACLES,
    MAX_REACT_TURN_RATE,
    MAX_REGION_VERTICES,
    MAX_ROLLOUT_CELLS,
    ROBOT_MODELS,
    SCENARIO_ID,
    STRATEGIES,
    Goal,
    Keyframe,
    Observer,
    Obstacle,
    PlannerSettings,
    Polygon,
    Reaction,
    RobotLimits,
    Scenario,
    Sensor,
    corner_node_bound,
    planner_problem,
)

MAX_FILE_BYTES = 8 * 2**20
"""A scenario file larger than this is refused before it is parsed (every cap together stays
well below it: 64 observers of 1000 vertices take about 2 MB)."""


def shipped_ids() -> list[str]:
    """Ids of the scenarios shipped inside the package, sorted."""
    folder = resources.files("dubious_sim") / "scenarios"
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir()
                  if p.name.endswith(".toml") and p.is_file())  # a folder named x.toml: no


def shipped_text(scenario_id: str) -> str:
    """The TOML text of a shipped scenario."""
    return (resources.files("dubious_sim") / "scenarios" / f"{scenario_id}.toml").read_text("utf-8")


def load(source: str | Path) -> Scenario:
    """Load and validate a scenario from a file path or a shipped id.

    Args:
        source: a path to a TOML file, or the id of a shipped scenario (see `shipped_ids`).

    Raises:
        ScenarioError: one line naming the file, the field and what was expected.
    """
    path = Path(source)
    label = printable_label(str(source))
    try:
        is_file, is_dir, exists = path.is_file(), path.is_dir(), path.exists()
    except OSError as exc:  # e.g. a name too long; is_file() only swallows "not found" errors
        raise ScenarioError(f"{label}: cannot read: {exc.strerror}") from None
    if is_file:
        text = read_text(path)
        if path.suffix.lower() == ".json":  # the DUBIOUS authors' files (formats.md section 10)
            from dubious_sim.world import authors_json
            return authors_json.loads(text, ScenarioParser(label), stem=path.stem)
        return loads(text, label=label)
    if is_dir:
        raise ScenarioError(f"{label}: is a folder; expected a TOML scenario file")
    if exists:
        raise ScenarioError(f"{label}: not a regular file; expected a TOML scenario file")
    if str(source) in shipped_ids():
        return loads(shipped_text(str(source)), label=f"{source}.toml")
    raise ScenarioError(
        f"{label}: no such file or shipped scenario (shipped: {', '.join(shipped_ids())})"
    )


def read_text(path: str | Path) -> str:
    """The text of a scenario file: a regular file of at most `MAX_FILE_BYTES`, UTF-8 (a
    byte-order mark is dropped), read once by the bounded reader (`files.read_bounded`: a
    FIFO or a device there is refused, never waited on or read without end).

    Raises:
        ScenarioError: one line naming the file.
    """
    label = printable_label(str(path))
    try:
        raw = files.read_bounded(path, MAX_FILE_BYTES)
    except OSError as exc:
        raise ScenarioError(f"{label}: cannot read: {exc.strerror}") from None
    except files.ReadRefused as exc:
        if exc.size is None:
            raise ScenarioError(f"{label}: {exc}; expected a TOML scenario file") from None
        raise ScenarioError(f"{label}: {exc.size}; a scenario file may hold at most "
                            f"{MAX_FILE_BYTES} bytes (hard cap)") from None
    try:
        return raw.decode("utf-8-sig")  # a byte-order mark (Windows editors) is harmless
    except UnicodeDecodeError:
        raise ScenarioError(f"{label}: not UTF-8 text; expected a TOML scenario") from None


def loads(text: str, *, label: str = "<string>") -> Scenario:
    """Parse and validate scenario TOML text; `label` names the file in messages."""
    if len(text) > MAX_FILE_BYTES:
        raise ScenarioError(f"{label}: {len(text)} characters; a scenario may hold at most "
                            f"{MAX_FILE_BYTES} (hard cap)")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{label}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{label}: not valid TOML: arrays or tables nested too "
                            "deeply") from None
    except ValueError:  # int() refuses literals past sys.get_int_max_str_digits()
        raise ScenarioError(f"{label}: not valid TOML: an integer has too many "
                            "digits") from None
    return ScenarioParser(label).scenario(data)


class ScenarioParser:
    """Checks one parsed TOML document field by field, once, before any loop."""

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
        if not printable_name(value):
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
                                    "observers", "obstacles", "planner", "robot", "teams"))
        name = self.name(top, "name")
        if not SCENARIO_ID.fullmatch(name):
            raise self.fail("name", name, "expected an id of letters, digits, '.', '_' and '-' "
                            "(it names the output folder runs/<name>)")
        description = self.string(top, "description", "description", default="")
        if len(description) > MAX_DESCRIPTION_LENGTH:
            raise ScenarioError(f"{self.label}: description: {len(description)} characters; at "
                                f"most {MAX_DESCRIPTION_LENGTH} (hard cap)")
        if "environment" not in top:
            raise self.missing("environment", "an [environment] table with bounds and start")
        env = self.table(top["environment"], "environment", ("bounds", "start",
                                                             "start_heading_deg"))
        bounds = self.bounds(env)
        robot = self.robot(top.get("robot", {}))
        obstacles = self.obstacles(top, bounds)
        start = self.point(env, "start", "environment.start")
        self.inside(bounds, start, "environment.start")
        self.in_free_space(obstacles, robot.radius, start, "environment.start")
        goals = self.goals(top, bounds, obstacles, robot.radius)
        if "task" not in top:
            raise self.missing("task", "a [task] table with true_goal")
        task = self.table(top["task"], "task", ("true_goal", "decoy_goal", "strategy",
                                                "duration", "observer_knowledge",
                                                "replan_period", "friend_confidence",
                                                "goal_prior"))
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
        observers = self.observers(top, bounds, obstacles)
        teams = team_file.teams(self, top, observers, decoy_goal)
        if decoy_goal is None:
            for i, obs in enumerate(observers):
                if not obs.positive:
                    raise self.missing(
                        "task.decoy_goal",
                        f"a goal name, since observers[{i}] ({obs.name}) has a negative motive",
                    )
        planner = self.planner(top.get("planner", {}), len(observers))
        duration = self.optional_positive(task, "duration", "task.duration")
        knowledge = self.string(task, "observer_knowledge", "task.observer_knowledge",
                                default="full", choices=KNOWLEDGE)
        # Against the schedule's step, once the duration is known: the prepare step
        # (execution.prepare) checks it, for the file's period and --replan alike.
        replan = self.optional_positive(task, "replan_period", "task.replan_period")
        if robot.diff_drive and replan is not None:
            raise self.fail("task.replan_period", task["replan_period"],
                            'the closed loop drives the point robot only; remove it or set '
                            'robot.model = "point"')
        confidence = 0.5
        if "friend_confidence" in task:
            confidence = self.number(task["friend_confidence"], "task.friend_confidence")
            if not 0.0 < confidence <= 1.0:
                raise self.fail("task.friend_confidence", task["friend_confidence"],
                                "expected a probability in (0, 1]")
        goal_prior = None
        if "goal_prior" in task:  # the episodes' draw (docs/method.md section 19)
            goal_prior = self.vector(task, "goal_prior", "task.goal_prior", len(goals))
            if min(goal_prior) < 0.0 or sum(goal_prior) <= 0.0:
                raise self.fail("task.goal_prior", task["goal_prior"],
                                "expected one weight >= 0 per goal, in file order, with a "
                                "positive sum")
        return Scenario(name=name, description=description, bounds=bounds, start=start,
                        goals=goals, true_goal=true_goal, decoy_goal=decoy_goal,
                        strategy=strategy, observers=observers, planner=planner, robot=robot,
                        obstacles=obstacles, duration=duration, observer_knowledge=knowledge,
                        replan_period=replan, teams=teams,
                        start_heading_deg=self.heading(env, "environment.start_heading_deg"),
                        friend_confidence=confidence, goal_prior=goal_prior)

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

    def in_free_space(self, obstacles: tuple[Obstacle, ...], radius: float,
                      p: tuple[float, float], where: str) -> None:
        """The robot's body at p (a disc of `radius`) overlaps no obstacle."""
        point = shapely.Point(p)
        for k, obstacle in enumerate(obstacles):
            gap = shapely.Polygon(obstacle.polygon).distance(point)
            if gap < radius:
                raise self.fail(where, list(p), f"inside obstacles[{k}] ({obstacle.name}) grown "
                                f"by robot.radius = {radius:g} m; expected a point in free "
                                f"space (it is {gap:.3g} m from the obstacle)")

    def goals(self, top: dict[str, Any], bounds: tuple[float, ...],
              obstacles: tuple[Obstacle, ...], radius: float) -> tuple[Goal, ...]:
        raw = self.items(top, "goals", "goals")
        if len(raw) < 2:
            raise ScenarioError(f"{self.label}: goals: {len(raw)} given; expected at least 2")
        if len(raw) > MAX_GOALS:
            raise ScenarioError(f"{self.label}: goals: {len(raw)} given; at most {MAX_GOALS}"
                                " (hard cap)")
        goals: list[Goal] = []
        for i, item in enumerate(raw):
            where = f"goals[{i}]"
            g = self.table(item, where, ("name", "position", "prior", "heading_deg"))
            name = self.name(g, f"{where}.name")
            position = self.point(g, "position", f"{where}.position")
            self.inside(bounds, position, f"{where}.position")
            self.in_free_space(obstacles, radius, position, f"{where}.position")
            prior = self.positive(g, "prior", f"{where}.prior", 1.0)
            for j, other in enumerate(goals):
                if other.name == name:
                    raise self.fail(f"{where}.name", name, f"duplicate of goals[{j}].name")
                if other.position == position:
                    raise self.fail(f"{where}.position", list(position),
                                    f"must differ from goals[{j}] ({other.name})")
            goals.append(Goal(name=name, position=position, prior=prior,
                              heading_deg=self.heading(g, f"{where}.heading_deg")))
        return tuple(goals)

    def goal_name(self, task: dict[str, Any], key: str, names: tuple[str, ...]) -> str:
        if key not in task:
            raise self.missing(f"task.{key}", f"a goal name (goals: {', '.join(names)})")
        value = self.string(task, key, f"task.{key}")
        if value not in names:
            raise self.fail(f"task.{key}", value, f"unknown goal (goals: {', '.join(names)})")
        return value

    def obstacles(self, top: dict[str, Any], bounds: tuple[float, ...]) -> tuple[Obstacle, ...]:
        if "obstacles" not in top:
            return ()
        raw = top["obstacles"]
        if not isinstance(raw, list):
            raise self.fail("obstacles", raw, "expected zero or more [[obstacles]] tables")
        if len(raw) > MAX_OBSTACLES:
            raise ScenarioError(f"{self.label}: obstacles: {len(raw)} given; at most "
                                f"{MAX_OBSTACLES} (hard cap)")
        environment = shapely.box(*bounds)
        obstacles: list[Obstacle] = []
        for i, item in enumerate(raw):
            where = f"obstacles[{i}]"
            o = self.table(item, where, ("name", "box", "polygon", "blocks_view"))
            name = self.name(o, f"{where}.name")
            for j, other in enumerate(obstacles):
                if other.name == name:
                    raise self.fail(f"{where}.name", name, f"duplicate of obstacles[{j}].name")
            if ("box" in o) == ("polygon" in o):
                raise ScenarioError(f"{self.label}: {where}: expected exactly one of box = "
                                    "[xmin, ymin, xmax, ymax] or polygon = [[x, y], ...]")
            key = "box" if "box" in o else "polygon"
            vertices = self.box(o, where) if key == "box" else self.polygon(o["polygon"],
                                                                            f"{where}.polygon")
            if not shapely.Polygon(vertices).covered_by(environment):
                raise self.fail(f"{where}.{key}", o[key],
                                f"must lie inside environment.bounds {list(bounds)}")
            blocks = o.get("blocks_view", True)
            if not isinstance(blocks, bool):
                raise self.fail(f"{where}.blocks_view", blocks, "expected true or false")
            obstacles.append(Obstacle(name=name, polygon=vertices, blocks_view=blocks))
        self.obstacle_work(obstacles)
        return tuple(obstacles)

    def obstacle_work(self, obstacles: list[Obstacle]) -> None:
        """Refuse obstacles whose geodesic fields would take unbounded time: corner nodes x
        obstacle vertices past `MAX_OBSTACLE_WORK` (docs/formats.md section 6)."""
        nodes = corner_node_bound(tuple(o.polygon for o in obstacles))
        vertices = sum(len(o.polygon) for o in obstacles)
        if nodes * vertices > MAX_OBSTACLE_WORK:
            raise ScenarioError(f"{self.label}: obstacles: {nodes} corner nodes x {vertices} "
                                f"vertices = {nodes * vertices}; at most {MAX_OBSTACLE_WORK} "
                                "(hard cap, the work of the shortest paths and geodesic "
                                "fields): use fewer or simpler obstacles")

    def observers(self, top: dict[str, Any], bounds: tuple[float, ...],
                  obstacles: tuple[Obstacle, ...]) -> tuple[Observer, ...]:
        raw = self.items(top, "observers", "observers")
        if not raw:
            raise ScenarioError(f"{self.label}: observers: none given; expected at least 1")
        if len(raw) > MAX_OBSERVERS:
            raise ScenarioError(f"{self.label}: observers: {len(raw)} given; at most "
                                f"{MAX_OBSERVERS} (hard cap)")
        observers: list[Observer] = []
        for i, item in enumerate(raw):
            where = f"observers[{i}]"
            o = self.table(item, where, ("name", "motive", "box", "region", "sensor", "model",
                                         "model_params"))
            name = self.name(o, f"{where}.name")
            for j, other in enumerate(observers):
                if other.name == name:
                    raise self.fail(f"{where}.name", name, f"duplicate of observers[{j}].name")
            if "motive" not in o:
                raise self.missing(f"{where}.motive", "a number in [-1, 1]")
            motive = self.number(o["motive"], f"{where}.motive")
            if not -1.0 <= motive <= 1.0:
                raise self.fail(f"{where}.motive", o["motive"], "must lie in [-1, 1]")
            if sum(k in o for k in ("box", "region", "sensor")) != 1:
                raise ScenarioError(f"{self.label}: {where}: expected exactly one of box = "
                                    "[xmin, ymin, xmax, ymax], region = [[x, y], ...] or "
                                    "sensor = {position, heading_deg, fov_deg, range}")
            model = self.string(o, "model", f"{where}.model", default="dragan")
            params = self.model_params(o, where)
            if "sensor" in o:
                sensor = self.sensor(o["sensor"], f"{where}.sensor", bounds, obstacles)
                observers.append(Observer(name=name, motive=motive, sensor=sensor, model=model,
                                          model_params=params))
            else:
                region = self.region(o, where, bounds)
                observers.append(Observer(name=name, motive=motive, region=region, model=model,
                                          model_params=params))
        return tuple(observers)

    def model_params(self, o: dict[str, Any], where: str) -> tuple[tuple[str, float], ...]:
        """An observer's model_params: a table of numbers, as sorted (name, value) pairs (the
        model registry checks the names and values, docs/formats.md section 1)."""
        if "model_params" not in o:
            return ()
        raw = o["model_params"]
        if not isinstance(raw, dict):
            raise self.fail(f"{where}.model_params", raw, "expected a table of numbers, e.g. "
                            "{beta = 2}")
        return tuple(sorted((str(k), self.number(v, f"{where}.model_params.{_key(k)}"))
                            for k, v in raw.items()))

    def box(self, o: dict[str, Any], where: str) -> Polygon:
        xmin, ymin, xmax, ymax = self.vector(o, "box", f"{where}.box", 4)
        if xmin >= xmax or ymin >= ymax:
            raise self.fail(f"{where}.box", o["box"],
                            "expected xmin < xmax and ymin < ymax (a box with area)")
        return ((xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax))

    def region(self, o: dict[str, Any], where: str, bounds: tuple[float, ...]) -> Polygon:
        """A region observer's polygon, clipped to E (docs/formats.md section 1).

        A region that covers no area of E is an error. One that reaches outside E is cut to
        E where the cut leaves one polygon; a non-convex region that E cuts into several parts
        is kept as given, which sees exactly the same points of E.
        """
        key = "box" if "box" in o else "region"
        vertices = self.box(o, where) if key == "box" else self.polygon(o["region"],
                                                                        f"{where}.region")
        environment = shapely.box(*bounds)
        polygon = shapely.Polygon(vertices)
        if polygon.covered_by(environment):
            return vertices
        seen = polygon.intersection(environment)
        if seen.area <= 1e-12 * environment.area:
            raise self.fail(f"{where}.{key}", o[key], "covers no part of environment.bounds "
                            f"{list(bounds)}; an observer must see some of the map")
        if isinstance(seen, shapely.Polygon):
            ring = shapely.remove_repeated_points(seen.exterior)
            return tuple((float(x), float(y)) for x, y in ring.coords[:-1])
        return vertices

    def polygon(self, raw: Any, field_name: str) -> Polygon:
        """A simple polygon with area from a list of [x, y] (a closing vertex is dropped)."""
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

    def sensor(self, raw: Any, where: str, bounds: tuple[float, ...],
               obstacles: tuple[Obstacle, ...]) -> Sensor:
        s = self.table(raw, where, ("position", "heading_deg", "fov_deg", "range", "path",
                                    "react"))
        if "fov_deg" not in s:
            raise self.missing(f"{where}.fov_deg", "a number in (0, 360]")
        fov = self.number(s["fov_deg"], f"{where}.fov_deg")
        if not 0.0 < fov <= 360.0:
            raise self.fail(f"{where}.fov_deg", s["fov_deg"], "must lie in (0, 360]")
        if "range" not in s:
            raise self.missing(f"{where}.range", "a number > 0 [m]")
        reach = self.number(s["range"], f"{where}.range")
        if reach <= 0:
            raise self.fail(f"{where}.range", s["range"], "must be > 0")
        if "path" in s:
            for key in ("position", "heading_deg"):
                if key in s:
                    raise ScenarioError(f"{self.label}: {where}.{key}: not allowed with "
                                        f"{where}.path (its first keyframe is the start pose)")
            path = self.keyframes(s["path"], f"{where}.path")
        else:
            position = self.point(s, "position", f"{where}.position")
            if "heading_deg" not in s:
                raise self.missing(f"{where}.heading_deg", "a number [deg]")
            heading = self.number(s["heading_deg"], f"{where}.heading_deg")
            path = (Keyframe(0.0, position, heading),)
        if "path" in s:
            self.path_in_the_open(path, s["path"], f"{where}.path", bounds, obstacles)
        else:
            self.inside(bounds, path[0].position, f"{where}.position")
            inside = self.obstacle_containing(path[0].position, obstacles)
            if inside is not None:
                raise self.fail(f"{where}.position", list(path[0].position),
                                f"inside {inside}; a sensor must stand in the open")
        react = None
        if "react" in s:
            if len(path) < 2:
                raise ScenarioError(f"{self.label}: {where}.react: needs {where}.path (two "
                                    "keyframes or more): a reactive sensor goes back to its "
                                    "path when it loses the robot")
            react = self.reaction(s["react"], f"{where}.react")
        sensor = Sensor(position=path[0].position, heading_deg=path[0].heading_deg,
                        fov_deg=fov, range=reach, path=path if "path" in s else (), react=react)
        return sensor

    def reaction(self, raw: Any, where: str) -> Reaction:
        r = self.table(raw, where, ("turn_rate_deg_s", "after_s"))
        for key in ("turn_rate_deg_s", "after_s"):
            if key not in r:
                raise self.missing(f"{where}.{key}", "a number")
        rate = self.number(r["turn_rate_deg_s"], f"{where}.turn_rate_deg_s")
        if not 0.0 < rate <= MAX_REACT_TURN_RATE:
            raise self.fail(f"{where}.turn_rate_deg_s", r["turn_rate_deg_s"],
                            f"must lie in (0, {MAX_REACT_TURN_RATE:g}] [deg/s]")
        after = self.number(r["after_s"], f"{where}.after_s")
        if after < 0:
            raise self.fail(f"{where}.after_s", r["after_s"], "must be >= 0 [s]")
        return Reaction(turn_rate_deg_s=rate, after_s=after)

    def path_in_the_open(self, path: tuple[Keyframe, ...], raw: list[Any], where: str,
                         bounds: tuple[float, ...], obstacles: tuple[Obstacle, ...]) -> None:
        """Every pose a moving sensor takes lies in E and outside every obstacle: the keyframes,
        and the straight way between consecutive ones, along which the position is
        interpolated (docs/method.md section 10). A message names the keyframe as written."""
        xmin, ymin, xmax, ymax = bounds
        for k, key in enumerate(path):
            at, (x, y) = f"{where}[{k}]", key.position
            if not (xmin <= x <= xmax and ymin <= y <= ymax):
                raise self.fail(at, raw[k], f"must lie inside environment.bounds {list(bounds)}")
            inside = self.obstacle_containing(key.position, obstacles)
            if inside is not None:
                raise self.fail(at, raw[k], f"inside {inside}; a sensor must stand in the open")
            if k == 0 or key.position == path[k - 1].position:
                continue
            way = shapely.LineString([path[k - 1].position, key.position])
            for m, obstacle in enumerate(obstacles):
                # Through the interior: a sensor may move along an obstacle's edge.
                if shapely.relate_pattern(way, shapely.Polygon(obstacle.polygon), "T********"):
                    raise self.fail(at, raw[k], f"the way from {where}[{k - 1}] crosses "
                                    f"obstacles[{m}] ({obstacle.name}); a sensor must stand in "
                                    "the open")

    @staticmethod
    def obstacle_containing(p: tuple[float, float], obstacles: tuple[Obstacle, ...]) -> str | None:
        """'obstacles[m] (name)' for the first obstacle whose interior holds p, or None (a
        sensor on an obstacle's edge, a camera on a wall, stands in the open)."""
        for m, obstacle in enumerate(obstacles):
            if shapely.Polygon(obstacle.polygon).contains(shapely.Point(p)):
                return f"obstacles[{m}] ({obstacle.name})"
        return None

    def keyframes(self, raw: Any, where: str) -> tuple[Keyframe, ...]:
        expected = "expected a list of [t, x, y, heading_deg] keyframes"
        if not isinstance(raw, list) or not raw:
            raise self.fail(where, raw, expected)
        if len(raw) > MAX_KEYFRAMES:
            raise ScenarioError(f"{self.label}: {where}: {len(raw)} keyframes given; at most "
                                f"{MAX_KEYFRAMES} (hard cap)")
        frames: list[Keyframe] = []
        for k, item in enumerate(raw):
            if not isinstance(item, list) or len(item) != 4:
                raise self.fail(f"{where}[{k}]", item, "expected [t, x, y, heading_deg]")
            t, x, y, heading = (self.number(v, f"{where}[{k}][{m}]") for m, v in enumerate(item))
            if k == 0 and t != 0.0:
                raise self.fail(f"{where}[0][0]", item[0], "the first keyframe must be at t = 0")
            if k > 0 and t <= frames[-1].t:
                raise self.fail(f"{where}[{k}][0]", item[0], f"must be later than the "
                                f"previous keyframe's t = {frames[-1].t:g} (strictly increasing)")
            frames.append(Keyframe(t, (x, y), heading))
        return tuple(frames)

    def planner(self, raw: Any, n_observers: int) -> PlannerSettings:
        keys = tuple(PlannerSettings.__dataclass_fields__)
        p = self.table(raw, "planner", keys)
        values: dict[str, Any] = {}
        defaults = PlannerSettings()
        for key in keys:
            if key not in p:
                continue
            where, value = f"planner.{key}", p[key]
            if isinstance(getattr(defaults, key), str):
                value = self.string(p, key, where)
            elif isinstance(getattr(defaults, key), tuple):
                problem = planner_problem(key, value)
                if problem is not None:
                    raise self.fail(where, p[key], problem)
                value = tuple(value)
            elif isinstance(getattr(defaults, key), float):
                value = self.number(value, where)
            problem = planner_problem(key, value)
            if problem is not None:
                raise self.fail(where, p[key], problem)
            values[key] = value
        settings = PlannerSettings(**values)
        cells = settings.rollouts * settings.waypoints * (n_observers + 2)
        if cells > MAX_ROLLOUT_CELLS:
            raise self.fail("planner.rollouts", settings.rollouts,
                            f"rollouts x waypoints x (observers + 2) = {cells} exceeds the hard "
                            f"cap {MAX_ROLLOUT_CELLS}")
        return settings

    def optional_positive(self, data: dict[str, Any], key: str, where: str) -> float | None:
        if key not in data:
            return None
        value = self.number(data[key], where)
        if value <= 0:
            raise self.fail(where, data[key], "must be > 0")
        return value

    def heading(self, data: dict[str, Any], where: str) -> float | None:
        """An optional heading [deg]: a finite number, kept as given (any turn is fine)."""
        key = where.rsplit(".", 1)[-1]
        return None if key not in data else self.number(data[key], where)

    def robot(self, raw: Any) -> RobotLimits:
        r = self.table(raw, "robot", ("max_velocity", "max_acceleration", "max_jerk", "radius",
                                      "model", *DIFF_DRIVE_LIMITS))
        d = RobotLimits()
        values: dict[str, Any] = {}
        model = self.string(r, "model", "robot.model", default="point", choices=ROBOT_MODELS)
        if model == "diff_drive":
            return self.diff_drive(r, d)
        for key in DIFF_DRIVE_LIMITS:
            if key in r:
                raise self.fail(f"robot.{key}", r[key],
                                'a diff-drive limit: expected robot.model = "diff_drive"')
        for key in ("max_velocity", "max_acceleration", "max_jerk"):
            if key not in r:
                continue
            vec = self.point(r, key, f"robot.{key}")
            if min(vec) <= 0:
                raise self.fail(f"robot.{key}", r[key], "every limit must be > 0")
            values[key] = vec
        values["radius"] = self.positive(r, "radius", "robot.radius", d.radius)
        return RobotLimits(**values)

    def diff_drive(self, r: dict[str, Any], d: RobotLimits) -> RobotLimits:
        """The diff-drive robot: its limits give the per-axis ones the timing uses
        (docs/method.md section 11), so per-axis velocity and acceleration are not given."""
        for key in ("max_velocity", "max_acceleration"):
            if key in r:
                raise self.fail(f"robot.{key}", r[key], "a per-axis limit of the point robot; "
                                "the diff drive takes max_forward_speed, "
                                "max_forward_acceleration and max_turn_rate_deg")
        speed, acceleration, turn = (
            self.positive(r, key, f"robot.{key}", getattr(d, key)) for key in DIFF_DRIVE_LIMITS)
        jerk = d.max_jerk
        if "max_jerk" in r:
            jerk = self.point(r, "max_jerk", "robot.max_jerk")
            if min(jerk) <= 0:
                raise self.fail("robot.max_jerk", r["max_jerk"], "every limit must be > 0")
        axis = math.sqrt(0.5)
        return RobotLimits(max_velocity=(speed * axis, speed * axis),
                           max_acceleration=(acceleration * axis, acceleration * axis),
                           max_jerk=jerk, radius=self.positive(r, "radius", "robot.radius",
                                                                d.radius),
                           model="diff_drive", max_forward_speed=speed,
                           max_forward_acceleration=acceleration, max_turn_rate_deg=turn)


ZERO_WIDTH_JOINER = "\u200d"
"""Joins emoji into one (a family, a flag): invisible by itself, so Python does not count it
printable, but part of what is drawn."""


def printable_name(text: str) -> bool:
    """Whether a name holds only printable characters, counting a zero-width joiner between
    two of them as printable (emoji sequences such as "\U0001f469\u200d\U0001f52c")."""
    if ZERO_WIDTH_JOINER * 2 in text or text.startswith(ZERO_WIDTH_JOINER) \
            or text.endswith(ZERO_WIDTH_JOINER):
        return False
    return text.replace(ZERO_WIDTH_JOINER, "").isprintable()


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
