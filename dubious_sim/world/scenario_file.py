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
from dubious_sim.world.field_reader import ZERO_WIDTH_JOINER as ZERO_WIDTH_JOINER
from dubious_sim.world.field_reader import printable_name as printable_name
from dubious_sim.world.observer_file import ObserverReader
from dubious_sim.world.scenario import (
    DIFF_DRIVE_LIMITS,
    KNOWLEDGE,
    MAX_DESCRIPTION_LENGTH,
    MAX_GOALS,
    MAX_OBSTACLE_WORK,
    MAX_OBSTACLES,
    MAX_ROLLOUT_CELLS,
    ROBOT_MODELS,
    SCENARIO_ID,
    STRATEGIES,
    Goal,
    Obstacle,
    PlannerSettings,
    RobotLimits,
    Scenario,
    corner_node_bound,
    planner_problem,
)

# The records and caps the observer checks use, still importable from here as before the split.
from dubious_sim.world.scenario import MAX_COORDINATE as MAX_COORDINATE
from dubious_sim.world.scenario import MAX_KEYFRAMES as MAX_KEYFRAMES
from dubious_sim.world.scenario import MAX_NAME_LENGTH as MAX_NAME_LENGTH
from dubious_sim.world.scenario import MAX_OBSERVERS as MAX_OBSERVERS
from dubious_sim.world.scenario import MAX_REACT_TURN_RATE as MAX_REACT_TURN_RATE
from dubious_sim.world.scenario import MAX_REGION_VERTICES as MAX_REGION_VERTICES
from dubious_sim.world.scenario import Keyframe as Keyframe
from dubious_sim.world.scenario import Observer as Observer
from dubious_sim.world.scenario import Polygon as Polygon
from dubious_sim.world.scenario import Reaction as Reaction
from dubious_sim.world.scenario import Sensor as Sensor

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


class ScenarioParser(ObserverReader):
    """Checks one parsed TOML document field by field, once, before any loop."""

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


def printable_label(text: str) -> str:
    """A file name for a message: as given, or escaped when it would break the line."""
    return text if text.isprintable() else repr(text)


