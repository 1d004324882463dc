"""What the world is: frozen Scenario records and the names of their valid choices.

docs/formats.md section 1 describes the file these records come from (`scenario_file` parses
and checks it); numpy only, so every stage can import the records cheaply.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from numbers import Integral, Real

import numpy as np

from dubious_sim import plugins

STRATEGIES = ("decoy", "ambiguous", "auto")
"""task.strategy: the decoy (alpha = +1) or ambiguous (alpha = -1) cost, or every one (auto)."""
METHODS = ("dubious", "direct", "pi_d1", "pi_d2", "pi_d3", "pi_d4")
"""planner.method, built in: DUBIOUS's per-waypoint cost (the paper), or the objective itself;
plug-ins add theirs (`method_names`)."""
BASELINES = ("straight", "max-legible", "max-decoy")
"""Baselines of a scenario without obstacles (docs/method.md section 7)."""
WORLD_BASELINES = ("shortest", "max-legible", "max-decoy")
"""Baselines around obstacles: the shortest path in free space replaces the straight line."""
WEIGHTINGS = ("softmax", "minmax")
"""planner.weighting: STOMP's rollout weights (the authors' code, or Kalakrishnan's form)."""
NORMALIZATIONS = ("count", "motive")
"""planner.normalize: the DUBIOUS cost's divisor D(j) (paper eq. 11, or the authors' code)."""
KNOWLEDGE = ("full", "current", "forecast")
"""task.observer_knowledge: what the planner knows of moving observers' future poses."""
ROBUST = ("worst", "mean")
"""planner.robust: how the direct planner combines the objectives under several observer
models (docs/method.md section 15)."""
MAX_OBSERVER_MODELS = 8
"""planner.observer_models: at most this many models (each multiplies the scoring work)."""

# Hard caps (docs/formats.md section 6): beyond them a clear error instead of exhausting memory
# or time. The planner holds K x N x (2 + observers) floats per iteration.
MAX_COORDINATE = 1e9
MAX_GOALS = 64
MAX_OBSERVERS = 64
MAX_OBSTACLES = 64
MAX_REGION_VERTICES = 1000
MAX_KEYFRAMES = 1000
MAX_REACT_TURN_RATE = 3600.0  # deg/s: a reactive sensor's turn (10 turns a second)
MAX_WAYPOINTS = 1000
MAX_ROLLOUTS = 5000
MAX_ITERATIONS = 1_000_000
MAX_ROLLOUT_CELLS = 20_000_000  # rollouts * waypoints * (observers + 2)
MAX_NAME_LENGTH = 100  # names are quoted in messages, labels and entity paths
MAX_DESCRIPTION_LENGTH = 2000  # drawn as a figure title and printed by `scenarios`
MAX_OBSTACLE_WORK = 270_000
"""Hard cap on corner nodes x obstacle vertices (docs/formats.md section 6): a goal's geodesic
field tests the way from each of its grid points to every corner node against the obstacles'
edges (method.md section 9); 64 boxes are 1024 nodes x 256 vertices. One 1000-vertex polygon
(about 10^6) took 97 s to plan at 30 iterations, four at the vertex cap over 280 s."""
ARC_STEP_DEG = 22.5
"""Largest angle one side of a corner's circumscribed arc polygon spans, [deg]: a convex
corner turning by phi becomes ceil(phi / ARC_STEP_DEG) corner nodes (`shortest_paths`)."""

# The scenario name is an id: it names the default output folder runs/<name>, so no "/", "..",
# spaces or a leading dot (an absolute name would make runs/<name> point anywhere).
SCENARIO_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")

Polygon = tuple[tuple[float, float], ...]
"""Vertices of a simple polygon, shape (V, 2), [m]; the ring is not repeated at the end."""


@dataclass(frozen=True)
class Goal:
    """A candidate goal."""

    name: str
    """Unique name, e.g. "G1"."""
    position: tuple[float, float]
    """Position (2,), [m]."""
    prior: float = 1.0
    """Unnormalised prior weight P(G), > 0 (uniform unless given)."""
    heading_deg: float | None = None
    """Heading the diff-drive robot ends in at this goal, [deg] (counter-clockwise from +x);
    None: as it arrives (docs/method.md section 11)."""


@dataclass(frozen=True)
class Keyframe:
    """A moving sensor's pose at one time (docs/method.md section 10)."""

    t: float
    """Time from the start of the motion, [s]."""
    position: tuple[float, float]
    """Sensor position (2,), [m]."""
    heading_deg: float
    """Direction of the centre of the field of view, [deg], counter-clockwise from +x."""


@dataclass(frozen=True)
class Reaction:
    """How a reactive sensor turns toward the robot (docs/method.md section 10)."""

    turn_rate_deg_s: float
    """How fast it turns, toward the robot or back to its path's heading, > 0, [deg/s]."""
    after_s: float
    """It turns toward the robot once it has seen it this long without a break, >= 0, [s]."""


@dataclass(frozen=True)
class Sensor:
    """A field-of-view observer: a cone of `fov_deg` and `range` that obstacles occlude.

    Static unless `path` holds keyframes; then the pose is interpolated linearly in time
    (heading along the shorter arc) and held after the last keyframe.
    """

    position: tuple[float, float]
    """Position c (2,), [m] (the first keyframe's when `path` is given)."""
    heading_deg: float
    """Heading, [deg], counter-clockwise from +x (the first keyframe's when `path` is given)."""
    fov_deg: float
    """Full opening angle of the cone, in (0, 360], [deg]."""
    range: float
    """Sensing range, > 0, [m]."""
    path: tuple[Keyframe, ...] = ()
    """Keyframes, t strictly increasing from 0; empty (or one keyframe) for a static sensor."""
    react: Reaction | None = None
    """A reactive sensor's reaction (it needs a path); None: it follows its path."""

    @property
    def moving(self) -> bool:
        """True when the sensor's keyframes move it (two or more; one keyframe is a fixed pose)."""
        return len(self.path) > 1

    def poses(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The pose at each time.

        Args:
            times: shape (T,), [s].

        Returns:
            Positions (T, 2) [m] and headings (T,) [rad].
        """
        t = np.asarray(times, dtype=float).reshape(-1)
        if not self.moving:
            return (np.broadcast_to(np.asarray(self.position, dtype=float), (len(t), 2)).copy(),
                    np.full(len(t), math.radians(self.heading_deg)))
        key_t = np.array([k.t for k in self.path])
        xy = np.array([k.position for k in self.path], dtype=float)
        heading = np.radians([k.heading_deg for k in self.path])
        # Unwrapped: consecutive headings differ by at most pi, so interpolation takes the
        # shorter arc between keyframes.
        heading = np.unwrap(heading)
        x = np.interp(t, key_t, xy[:, 0])
        y = np.interp(t, key_t, xy[:, 1])
        return np.column_stack([x, y]), np.interp(t, key_t, heading)


@dataclass(frozen=True)
class Observer:
    """An observer with a motive and a visibility model: a region, or a sensor.

    Exactly one of `region` (the paper's model: the region is what it sees, obstacles
    notwithstanding) and `sensor` (a field-of-view cone occluded by obstacles) is set.
    """

    name: str
    """Unique name, e.g. "green"."""
    motive: float
    """Motive M_o in [-1, 1]; >= 0 is positive (friend), < 0 negative (adversary)."""
    region: Polygon | None = None
    """Visibility region, a simple polygon inside E, (V, 2), [m]; None for a sensor."""
    sensor: Sensor | None = None
    """Field-of-view sensor; None for a region observer."""
    model: str = "dragan"
    """The observer model it infers goals with (docs/method.md section 15): "dragan" (the
    paper's), "cost_difference", "heading", "last_k" or a plug-in's name."""
    model_params: tuple[tuple[str, float], ...] = ()
    """The model's parameters as (name, value) pairs, sorted by name; the rest default."""
    edge_m: float = 0.0
    """w >= 0, [m]: a point at depth d inside the view is seen with probability min(1, d / w)
    (docs/method.md section 20); 0: the certain view, every point of it seen."""

    def __post_init__(self) -> None:
        if (self.region is None) == (self.sensor is None):
            raise ValueError(f"Observer {self.name!r}: expected exactly one of region, sensor")
        if isinstance(self.model_params, dict):  # hashable, as a frozen record must be
            object.__setattr__(self, "model_params", tuple(sorted(self.model_params.items())))

    @property
    def positive(self) -> bool:
        """True for M_o >= 0."""
        return self.motive >= 0.0

    @property
    def moving(self) -> bool:
        """True for a sensor with a keyframe path."""
        return self.sensor is not None and self.sensor.moving

    @property
    def reactive(self) -> bool:
        """True for a sensor that turns toward the robot (`Sensor.react`)."""
        return self.sensor is not None and self.sensor.react is not None

    @property
    def region_array(self) -> np.ndarray:
        """Region vertices, shape (V, 2), [m] (region observers only)."""
        if self.region is None:
            raise ValueError(f"observer {self.name!r} is a sensor; it has no fixed region")
        return np.asarray(self.region, dtype=float)


@dataclass(frozen=True)
class Obstacle:
    """A static obstacle: the robot may not enter it; a view-blocking one occludes sensors."""

    name: str
    """Unique name, e.g. "wall"."""
    polygon: Polygon
    """A simple polygon inside E, (V, 2), [m] (a box becomes its four corners)."""
    blocks_view: bool = True
    """False for an obstacle that sensors see over (a low table, say)."""

    @property
    def array(self) -> np.ndarray:
        """Vertices, shape (V, 2), [m]."""
        return np.asarray(self.polygon, dtype=float)


POOLING_RULES = ("log_linear", "linear")
"""teams.rule: how a team pools its members' beliefs (docs/method.md section 18)."""
MAX_TEAMS = 16


@dataclass(frozen=True)
class Team:
    """Observers who pool what they saw and are scored as one observer (docs/method.md
    section 20): its belief is the pool of its members' beliefs, it sees the union of their
    steps, and its members count only through it."""

    name: str
    """Unique among observers and teams, e.g. "guards"."""
    members: tuple[str, ...]
    """Names of its observers (two or more, each in at most one team)."""
    motive: float
    """The team's motive M in [-1, 1]."""
    rule: str = "log_linear"
    """"log_linear" (normalised product of belief^trust) or "linear" (trust-weighted mean)."""
    trust: tuple[float, ...] = ()
    """Trust weight per member, >= 0 with a positive sum, in member order; empty: all 1."""

    @property
    def weights(self) -> np.ndarray:
        """Trust weights, shape (M,) (1 each when none were given)."""
        return (np.ones(len(self.members)) if not self.trust
                else np.asarray(self.trust, dtype=float))


# --- planner settings: one record, one set of rules --------------------------------------------

_INTEGER_RULES = {"waypoints": (3, MAX_WAYPOINTS), "iterations": (1, MAX_ITERATIONS),
                  "rollouts": (1, MAX_ROLLOUTS), "seed": (0, 2**63 - 1)}
"""Integer planner fields: inclusive [low, high]; `high` is a hard cap."""
_NUMBER_RULES = {"temperature": (0, True), "noise_divisor": (0, True), "tolerance": (0, False),
                 "max_length_ratio": (1, True), "path_length_weight": (0, False)}
"""Real planner fields: (bound, strict): value > bound when strict, else value >= bound."""
_CHOICE_RULES = {"weighting": WEIGHTINGS, "normalize": NORMALIZATIONS, "robust": ROBUST}
"""Planner fields that name a choice, and the valid names."""
_BOOLEAN_RULES = ("require_outcomes",)
"""Planner fields that are true or false."""


def method_names() -> tuple[str, ...]:
    """Every valid planner.method: the built-in `METHODS`, then those of the installed
    plug-ins (entry-point group `plugins.PLANNERS`)."""
    return plugins.names(plugins.PLANNERS, METHODS)


def planner_problem(name: str, value: object) -> str | None:
    """What is wrong with one planner field's value, or None: the rules every path (a TOML file,
    the command line, a Python caller) is held to.

    Args:
        name: a field of `PlannerSettings`.
        value: its value.

    Returns:
        The expectation the value fails, e.g. "must be >= 3", or None.
    """
    if name in _INTEGER_RULES:
        low, high = _INTEGER_RULES[name]
        if isinstance(value, bool) or not isinstance(value, Integral):
            return "expected an integer"
        if int(value) < low:
            return f"must be >= {low}"
        if int(value) > high:
            return f"must be <= {high} (hard cap)"
        return None
    if name in _NUMBER_RULES:
        if isinstance(value, bool) or not isinstance(value, Real):
            return "expected a number"
        try:
            number = float(value)
        except OverflowError:  # an int past float range
            return "expected a finite number"
        if not math.isfinite(number):
            return "expected a finite number"
        bound, strict = _NUMBER_RULES[name]
        if number > bound or (not strict and number == bound):
            return None
        return f"must be {'>' if strict else '>='} {bound}"
    if name == "method":
        if not isinstance(value, str):
            return "expected a string"
        return plugins.choice_problem(plugins.PLANNERS, METHODS, value)
    if name in _BOOLEAN_RULES:
        return None if isinstance(value, bool) else "expected true or false"
    if name in _CHOICE_RULES:
        choices = _CHOICE_RULES[name]
        return None if value in choices else f"expected one of {', '.join(choices)}"
    if name == "observer_models":
        # The names themselves are checked against the model registry where the scenario
        # enters (observers.models.registry.check_scenario).
        if not isinstance(value, list | tuple) or \
                not all(isinstance(v, str) and v for v in value):
            return 'expected a list of model names, e.g. ["dragan", "cost_difference"]'
        if len(value) > MAX_OBSERVER_MODELS:
            return f"expected at most {MAX_OBSERVER_MODELS} models (hard cap)"
        if len(set(value)) != len(value):
            return "expected each model once"
        return None
    raise KeyError(name)


@dataclass(frozen=True)
class PlannerSettings:
    """How to plan: the paper's STOMP settings by default (docs/method.md sections 6, 8).

    The one record of planner settings: STOMP reads its fields directly. Validated on
    construction by `planner_problem`, the rules the scenario file is checked with.
    """

    waypoints: int = 40
    """Number of waypoints N, start and goal included."""
    iterations: int = 1000
    """STOMP iterations (for "direct": the budget of its search, see docs/method.md)."""
    rollouts: int = 100
    """Noisy rollouts K per iteration."""
    temperature: float = 0.1
    """STOMP temperature lambda."""
    noise_divisor: float = 10000.0
    """The noise covariance is R^-1 / noise_divisor."""
    weighting: str = "softmax"
    """Rollout weighting: "softmax" (authors' code) or "minmax" (Kalakrishnan)."""
    normalize: str = "count"
    """Cost normalisation D(j): "count" (paper eq. 11) or "motive" (authors' code)."""
    seed: int = 0
    """Seed of numpy.random.default_rng."""
    tolerance: float = 0.0
    """Stop early when the path moves less than this between iterations, [m]; 0 disables."""
    method: str = "dubious"
    """The planner, by its registered name (`method_names`): "dubious" (the paper's
    per-waypoint cost), "direct" (the strategy's objective) or a plug-in's."""
    max_length_ratio: float = 1.6
    """Length budget of a plan: L / L_0 <= this (L_0 the shortest path's length), > 1."""
    require_outcomes: bool = True
    """For "direct": maximise the objective over the paths whose outcomes hold
    (docs/method.md section 16); false: the objective alone."""
    observer_models: tuple[str, ...] = ()
    """Direct planner: the observer models ("NAME" or "NAME:k=v,...") it is robust to, every
    observer taking each in turn; empty: each observer's own model only."""
    robust: str = "worst"
    """How the objectives under `observer_models` combine: "worst" (their minimum) or
    "mean"."""
    path_length_weight: float = 0.0
    """Weight of the path-length term added to every waypoint's DUBIOUS cost (the authors'
    alpha_pathlength, docs/method.md section 5), >= 0; 0 leaves the cost as the paper's."""

    def __post_init__(self) -> None:
        if isinstance(self.observer_models, list):  # hashable, as a frozen record must be
            object.__setattr__(self, "observer_models", tuple(self.observer_models))
        for name in self.__dataclass_fields__:
            problem = planner_problem(name, getattr(self, name))
            if problem is not None:
                raise ValueError(f"planner.{name} = {getattr(self, name)!r}: {problem}")


ROBOT_MODELS = ("point", "diff_drive")
"""Valid values of [robot] model."""
DIFF_DRIVE_LIMITS = ("max_forward_speed", "max_forward_acceleration", "max_turn_rate_deg")
"""The [robot] limits of the diff-drive robot."""


@dataclass(frozen=True)
class RobotLimits:
    """The robot: collision radius and per-axis limits (docs/method.md sections 9, 11)."""

    max_velocity: tuple[float, float] = (1.0, 1.0)
    """Velocity limits (x, y), [m/s]."""
    max_acceleration: tuple[float, float] = (2.0, 2.0)
    """Acceleration limits (x, y), [m/s^2]."""
    max_jerk: tuple[float, float] = (10.0, 10.0)
    """Jerk limits (x, y), [m/s^3]."""
    radius: float = 0.15
    """Radius of the robot's body, [m]: free space is E minus the obstacles grown by it."""
    model: str = "point"
    """"point" (the holonomic point robot) or "diff_drive" (two driven wheels and a caster:
    it moves only along its heading; docs/method.md section 11)."""
    max_forward_speed: float = 1.0
    """Diff drive: limit on the forward speed, [m/s] (the per-axis velocity limits are then
    max_forward_speed / sqrt(2))."""
    max_forward_acceleration: float = 1.0
    """Diff drive: limit on the acceleration, [m/s^2] (per axis: / sqrt(2))."""
    max_turn_rate_deg: float = 120.0
    """Diff drive: limit on the turn rate, [deg/s]."""

    @property
    def diff_drive(self) -> bool:
        """True for the differential-drive robot."""
        return self.model == "diff_drive"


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
    """"decoy", "ambiguous" or "auto" (docs/method.md section 7)."""
    description: str = ""
    """Free text."""
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    """Planner settings."""
    robot: RobotLimits = field(default_factory=RobotLimits)
    """The robot's radius and kinematic limits."""
    obstacles: tuple[Obstacle, ...] = ()
    """Static obstacles, in file order."""
    duration: float | None = None
    """task.duration T, [s]: waypoint j is planned at t_j = j T / (N - 1); None: 1.3 x the
    minimum-time duration of the initial path (used when an observer moves)."""
    observer_knowledge: str = "full"
    """"full" (the planner knows every keyframe), "current" (it assumes each observer holds
    its pose at planning time) or "forecast" (it fits each observer's motion from the poses
    seen so far, docs/method.md section 10)."""
    replan_period: float | None = None
    """task.replan_period, [s]: replan in the closed loop this often; None: open loop."""
    teams: tuple[Team, ...] = ()
    """Teams of observers scored as one (docs/method.md section 18), in file order."""
    start_heading_deg: float | None = None
    """environment.start_heading_deg: the diff-drive robot's heading at the start, [deg]
    (counter-clockwise from +x); None: facing the path's first direction."""
    friend_confidence: float = 0.5
    """task.friend_confidence: a positive observer's outcome asks P(G_R) >= this at its last
    sight, in (0, 1] (docs/method.md section 16)."""
    goal_prior: tuple[float, ...] | None = None
    """task.goal_prior: how often each goal is the true one over repeated episodes, weights
    >= 0 in goal order (docs/method.md section 19); None: uniform."""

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
        logs = np.log(np.array([g.prior for g in self.goals], dtype=float))
        return logs - np.logaddexp.reduce(logs)  # finite even when p / sum(p) would underflow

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

    @property
    def motives(self) -> np.ndarray:
        """M_o per observer, shape (O,)."""
        return np.array([o.motive for o in self.observers], dtype=float)

    @property
    def uses_decoy(self) -> bool:
        """True when the decoy goal enters the plan: strategy "decoy" and a negative observer
        (with only positive ones neither alpha nor G_D enters the cost, docs/method.md section
        7; "ambiguous" has no decoy). Labels and messages name a decoy only then."""
        return (self.decoy_goal is not None and self.strategy == "decoy"
                and not all(o.positive for o in self.observers))

    @property
    def moving_observers(self) -> bool:
        """True when any observer moves: the plan then keeps a schedule (t_j = j dt)."""
        return any(o.moving for o in self.observers)

    @property
    def on_schedule(self) -> bool:
        """True when the plan keeps a schedule (docs/method.md section 10): an observer moves
        and the duration T is known (the prepare step sets its default)."""
        return self.moving_observers and self.duration is not None

    @property
    def waypoint_step(self) -> float | None:
        """The schedule's step dt = T / (N - 1), [s], waypoint j at t_j = j dt; None when the
        plan keeps no schedule (`on_schedule`)."""
        if not self.on_schedule:
            return None
        assert self.duration is not None
        return self.duration / (self.planner.waypoints - 1)

def corner_node_bound(polygons: tuple[tuple[tuple[float, float], ...], ...]) -> int:
    """How many corner nodes the shortest-path graph of these obstacle polygons has at most
    (before those outside E or too near another obstacle are dropped): ceil(phi /
    ARC_STEP_DEG) for each convex corner turning by phi. numpy only, before any work."""
    total = 0
    step = math.radians(ARC_STEP_DEG)
    for polygon in polygons:
        ring = np.asarray(polygon, dtype=float)
        x, y = ring[:, 0], ring[:, 1]
        if float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)) < 0.0:
            ring = ring[::-1]  # counter-clockwise
        e_in = ring - np.roll(ring, 1, axis=0)
        e_out = np.roll(ring, -1, axis=0) - ring
        cross = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
        turn = np.arctan2(cross, np.einsum("ij,ij->i", e_in, e_out))[cross > 0.0]
        total += int(np.maximum(1, np.ceil(turn / step - 1e-9)).sum())
    return total
