"""What the world is: frozen Scenario, Goal and Observer records; TOML loading (SPEC 10, 11)."""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from dubious_sim.errors import ScenarioError

STRATEGIES = ("decoy", "ambiguous", "auto")
WEIGHTINGS = ("softmax", "minmax")
NORMALIZATIONS = ("count", "motive")

# Hard caps (documented in the README): beyond them a clear error instead of exhausting memory
# or time. The planner holds K x N x (2 + observers) floats per iteration.
MAX_COORDINATE = 1e9
MAX_GOALS = 64
MAX_OBSERVERS = 64
MAX_REGION_VERTICES = 1000
MAX_WAYPOINTS = 1000
MAX_ROLLOUTS = 5000
MAX_ITERATIONS = 1_000_000
MAX_ROLLOUT_CELLS = 20_000_000  # rollouts * waypoints * (observers + 2)
MAX_NAME_LENGTH = 100  # names are quoted in messages, labels and entity paths

# The scenario name is an id: it names the default output folder runs/<name>, so no "/", "..",
# spaces or a leading dot (an absolute name would make runs/<name> point anywhere).
SCENARIO_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


@dataclass(frozen=True)
class Goal:
    """A candidate goal."""

    name: str
    """Unique name, e.g. "G1"."""
    position: tuple[float, float]
    """Position (2,), [m]."""
    prior: float = 1.0
    """Unnormalised prior weight P(G), > 0 (uniform unless given)."""


@dataclass(frozen=True)
class Observer:
    """An observer with a motive and a closed polygonal visibility region (SPEC 1)."""

    name: str
    """Unique name, e.g. "green"."""
    motive: float
    """Motive M_o in [-1, 1]; >= 0 is positive (friend), < 0 negative (adversary)."""
    region: tuple[tuple[float, float], ...]
    """Vertices of a simple polygon, shape (V, 2), [m]; the ring is not repeated at the end."""

    @property
    def positive(self) -> bool:
        """True for M_o >= 0."""
        return self.motive >= 0.0

    @property
    def region_array(self) -> np.ndarray:
        """Region vertices, shape (V, 2), [m]."""
        return np.asarray(self.region, dtype=float)


@dataclass(frozen=True)
class PlannerSettings:
    """STOMP settings; the defaults are the paper's (SPEC 5)."""

    waypoints: int = 40
    """Number of waypoints N, start and goal included."""
    iterations: int = 1000
    """STOMP iterations."""
    rollouts: int = 100
    """Noisy rollouts K per iteration."""
    temperature: float = 0.1
    """STOMP temperature lambda."""
    noise_divisor: float = 10000.0
    """The noise covariance is R^-1 / noise_divisor."""
    weighting: str = "softmax"
    """Rollout weighting: "softmax" (authors' code) or "minmax" (Kalakrishnan)."""
    normalize: str = "count"
    """Cost normalisation D(j): "count" (paper eq. 13) or "motive" (authors' code)."""
    seed: int = 0
    """Seed of numpy.random.default_rng."""
    tolerance: float = 0.0
    """Stop early when the path moves less than this between iterations, [m]; 0 disables."""


@dataclass(frozen=True)
class RobotLimits:
    """Per-axis kinematic limits for the time parameterisation (SPEC 8)."""

    max_velocity: tuple[float, float] = (1.0, 1.0)
    """Velocity limits (x, y), [m/s]."""
    max_acceleration: tuple[float, float] = (2.0, 2.0)
    """Acceleration limits (x, y), [m/s^2]."""
    max_jerk: tuple[float, float] = (10.0, 10.0)
    """Jerk limits (x, y), [m/s^3]."""


@dataclass(frozen=True)
class Scenario:
    """A complete MMLO-LMP problem: map, start, goals, observers and settings."""

    name: str
    """Scenario id, e.g. "fig4-decoy"."""
    bounds: tuple[float, float, float, float]
    """Environment E as [xmin, ymin, xmax, ymax], [m]."""
    start: tuple[float, float]
    """Start S, shape (2,), [m]."""
    goals: tuple[Goal, ...]
    """Candidate goals G_1..G_n in file order, n >= 2."""
    true_goal: str
    """Name of the true goal G_R."""
    observers: tuple[Observer, ...]
    """Observers in file order."""
    decoy_goal: str | None = None
    """Name of the decoy goal G_D (required when any observer is negative)."""
    strategy: str = "decoy"
    """"decoy", "ambiguous" or "auto" (SPEC 6)."""
    description: str = ""
    """Free text."""
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    """STOMP settings."""
    robot: RobotLimits = field(default_factory=RobotLimits)
    """Kinematic limits."""

    @property
    def goal_names(self) -> tuple[str, ...]:
        """Goal names in order."""
        return tuple(g.name for g in self.goals)

    @property
    def goal_positions(self) -> np.ndarray:
        """Goal positions, shape (n, 2), [m]."""
        return np.array([g.position for g in self.goals], dtype=float)

    @property
    def log_prior(self) -> np.ndarray:
        """log P(G), normalised, shape (n,)."""
        p = np.array([g.prior for g in self.goals], dtype=float)
        return np.log(p / p.sum())

    @property
    def true_index(self) -> int:
        """Index of G_R in `goals`."""
        return self.goal_names.index(self.true_goal)

    @property
    def decoy_index(self) -> int | None:
        """Index of G_D in `goals`, or None."""
        return None if self.decoy_goal is None else self.goal_names.index(self.decoy_goal)

    @property
    def goal_position(self) -> np.ndarray:
        """Position of the true goal G_R, shape (2,), [m]."""
        return np.asarray(self.goals[self.true_index].position, dtype=float)

    def is_full_observability(self, observer: Observer) -> bool:
        """True when the observer's region covers all of E (SPEC 3)."""
        return bool(shapely.Polygon(observer.region).covers(shapely.box(*self.bounds)))


# ----------------------------------------------------------------------------------------------
# Loading


def shipped_ids() -> list[str]:
    """Ids of the scenarios shipped inside the package, sorted."""
    folder = resources.files("dubious_sim") / "scenarios"
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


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
    label = _label(str(source))
    try:
        is_file, is_dir, exists = path.is_file(), path.is_dir(), path.exists()
    except OSError as exc:  # e.g. a name too long; is_file() only swallows "not found" errors
        raise ScenarioError(f"{label}: cannot read: {exc.strerror}") from None
    if is_file:
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise ScenarioError(f"{label}: cannot read: {exc.strerror}") from None
        try:
            text = raw.decode("utf-8-sig")  # a byte-order mark (Windows editors) is harmless
        except UnicodeDecodeError:
            raise ScenarioError(f"{label}: not UTF-8 text; expected a TOML scenario") from None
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


def loads(text: str, *, label: str = "<string>") -> Scenario:
    """Parse and validate scenario TOML text; `label` names the file in messages."""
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
    return _Parser(label).scenario(data)


class _Parser:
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


def _label(text: str) -> str:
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
