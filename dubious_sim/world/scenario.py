"""What the world is: frozen Scenario, Goal and Observer records, and loading them (SPEC 10)."""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import shapely

from dubious_sim.errors import ScenarioError

STRATEGIES = ("decoy", "ambiguous", "auto")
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
    from dubious_sim.world.scenario_file import printable_label

    path = Path(source)
    label = printable_label(str(source))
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
    from dubious_sim.world.scenario_file import ScenarioParser  # it builds this module's records

    return ScenarioParser(label).scenario(data)
