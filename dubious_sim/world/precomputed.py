"""Every per-world precomputation of a scenario, in one record, and the one store of records
(docs/architecture.md, "Per-world precomputations").

A world is the environment E, the obstacles and the robot's radius r: what the free space, the
visibility graphs, the shortest paths, the geodesic fields and the observers' view models are
computed from. `WorldData` holds them all: the free space (with its packed obstacle arrays)
made with the record, the rest made on first use and kept in bounded tables on the record.
`of(scenario)` maps a world to its record through one bounded store (`MAX_WORLDS`, least
recently used out first); `clear()` forgets every record. A prepared problem carries its record
(`planning.problem.Problem.world`) and the planners use that one; functions given only a
scenario take theirs from the store.

Also here, the questions asked of a scenario that need its record: the shortest path S -> G_R
and the planners' starting path (`shortest_path`, `initial_path`), the geodesic field of its
goals (`field`) and the goal distances from it (`field_sq_distances`, `exact_distances`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import Any, Generic, TypeVar

import numpy as np

from dubious_sim.errors import ScenarioError
from dubious_sim.world import free_space as fs
from dubious_sim.world import geodesic, shortest_paths
from dubious_sim.world.free_space import FreeSpace
from dubious_sim.world.geodesic import GeodesicField
from dubious_sim.world.scenario import Observer, Obstacle, Scenario
from dubious_sim.world.shortest_paths import PATH_MARGIN, Graph

MAX_WORLDS = 32
"""Records the store keeps; the least recently used one goes first."""
MAX_GRAPHS = 16
"""Visibility graphs a record keeps (one per distance kept: r, r + `PATH_MARGIN`, and the
larger margins `initial_path` tries)."""
MAX_ROUTES = 32
"""Shortest paths a record keeps (one per start, goal and margin)."""
MAX_FIELDS = 4
"""Geodesic fields a record keeps (one per goal set; up to about 4 MB each at 8 goals)."""
MAX_VIEWS = 32
"""Observers' view models a record keeps (one per observer set: a closed loop that forecasts
its observers packs a new one at every replan)."""

WorldKey = tuple[tuple[float, float, float, float], tuple[Obstacle, ...], float]
"""What a world is: E as [xmin, ymin, xmax, ymax] [m], the obstacles, r [m]."""
GoalsKey = tuple[tuple[float, float], ...]
"""A goal set: the goal positions in order, [m]."""
Point = tuple[float, float]
"""A position (x, y), [m]."""

V = TypeVar("V")


class Table(Generic[V]):
    """A bounded table of values made on first use: `get(*key)` is `make(*key)`, made once
    and kept, at most `size` of them, the least recently used one dropped first (a
    `functools.lru_cache` of `make`: its lookups cost what the key's hash costs). Safe across
    threads: two threads that miss at once may both make the value (every maker here is
    deterministic)."""

    def __init__(self, size: int, make: Callable[..., V]) -> None:
        self.get: Callable[..., V] = functools.lru_cache(maxsize=size)(make)

    def clear(self) -> None:
        """Forget every value."""
        self.get.cache_clear()  # type: ignore[attr-defined]

    def __len__(self) -> int:
        return int(self.get.cache_info().currsize)  # type: ignore[attr-defined]


@dataclass(frozen=True, eq=False)  # identity: one record per world in the store
class WorldData:
    """Every per-world precomputation: the free space now, the rest on first use."""

    key: WorldKey
    """The world: E, the obstacles and r."""
    space: FreeSpace
    """The free space F, with the obstacles packed for the compiled kernels."""
    _graphs: Table[Graph] = dataclass_field(init=False, repr=False)
    _routes: Table[tuple[np.ndarray, float] | None] = dataclass_field(init=False, repr=False)
    _fields: Table[GeodesicField] = dataclass_field(init=False, repr=False)
    _views: Table[Any] = dataclass_field(init=False, repr=False)

    def __post_init__(self) -> None:
        # The makers hold the free space and the graph table, never the record: no cycle, so
        # a record the store drops is freed at once.
        space = self.space
        obstacles = self.key[1]
        graphs: Table[Graph] = Table(MAX_GRAPHS,
                                     lambda d: shortest_paths.visibility_graph(space, d))

        def route(start: Point, goal: Point, margin: float) -> tuple[np.ndarray, float] | None:
            found = shortest_paths.route(space, graphs.get(space.radius + margin),
                                         np.asarray(start, dtype=float),
                                         np.asarray(goal, dtype=float))
            if found is None:
                return None
            found.flags.writeable = False
            return found, shortest_paths.polyline_length(found)

        tables = {
            "_graphs": graphs,
            "_routes": Table(MAX_ROUTES, route),
            "_fields": Table(MAX_FIELDS, lambda goals: geodesic.build_field(
                space, graphs.get(space.radius), np.array(goals, dtype=float))),
            "_views": Table(MAX_VIEWS, lambda observers, pack: pack(observers, obstacles)),
        }
        for name, table in tables.items():
            object.__setattr__(self, name, table)

    @classmethod
    def of_key(cls, key: WorldKey) -> WorldData:
        """A new record of the world `key` (its free space made now)."""
        return cls(key=key, space=fs.build(*key))

    def __reduce__(self) -> tuple[Callable[[WorldKey], WorldData], tuple[WorldKey]]:
        """Pickled as its world: another process unpickles its own store's record of it."""
        return of_world, (self.key,)

    def graph(self, distance: float) -> Graph:
        """The visibility graph keeping `distance` (>= r) from the obstacles."""
        return self._graphs.get(float(distance))

    def route(self, start: Point, goal: Point, margin: float) -> np.ndarray | None:
        """The shortest path start -> goal keeping r + margin from the obstacles (its end
        segments keep only what the endpoints themselves have), or None if there is none.

        Returns:
            Vertices, shape (P, 2), [m] (a copy: the kept one is never handed out).
        """
        found = self._routes.get(start, goal, margin)
        return None if found is None else found[0].copy()

    def route_length(self, start: Point, goal: Point, margin: float) -> float | None:
        """The length of `route`, [m], or None if there is none."""
        found = self._routes.get(start, goal, margin)
        return None if found is None else found[1]

    def field(self, goals: GoalsKey) -> GeodesicField:
        """The geodesic field of the goals at `goals` (its arrays shared: never written)."""
        return self._fields.get(goals)

    def view_model(self, observers: tuple[Observer, ...],
                   pack: Callable[[tuple[Observer, ...], tuple[Obstacle, ...]], V]) -> V:
        """The observers' view model among this world's obstacles, made by `pack` (the
        observers layer's `view_model.pack`, which this layer may not import) on first use;
        shared, never written."""
        return self._views.get(observers, pack)


def world_key(scenario: Scenario) -> WorldKey:
    """The world of a scenario: E, the obstacles and r."""
    return scenario.bounds, scenario.obstacles, scenario.robot.radius


_store: Table[WorldData] = Table(MAX_WORLDS, WorldData.of_key)
"""The one store of records, by world."""


def of(scenario: Scenario) -> WorldData:
    """The record of the scenario's world, from the store (made on first use)."""
    return _store.get(world_key(scenario))


def of_world(key: WorldKey) -> WorldData:
    """The record of the world `key`, from the store (made on first use)."""
    return _store.get(key)


def clear() -> None:
    """Forget every record (every per-world precomputation)."""
    _store.clear()


def stored() -> int:
    """How many records the store holds."""
    return len(_store)


# ----------------------------------------------------------------------------------------------
# The questions asked of a scenario through its record


def given(scenario: Scenario, world: WorldData | None) -> WorldData:
    """The record a caller passed, else the store's for `scenario` (`of`)."""
    return of(scenario) if world is None else world


def goals_key(scenario: Scenario) -> GoalsKey:
    """The scenario's goal positions as a table key."""
    return tuple(tuple(map(float, g.position)) for g in scenario.goals)


def shortest_length(scenario: Scenario, *, margin: float = PATH_MARGIN,
                    world: WorldData | None = None) -> float:
    """The length of `shortest_path`, [m] (made with the path, once).

    Raises:
        ScenarioError: no such path (the obstacles separate S from G_R).
    """
    w = given(scenario, world)
    length = w.route_length(scenario.start, scenario.goals[scenario.true_index].position,
                            margin)
    if length is None:
        shortest_path(scenario, margin=margin, world=w)  # raises
    assert length is not None
    return length


def shortest_path(scenario: Scenario, *, margin: float = PATH_MARGIN,
                  world: WorldData | None = None) -> np.ndarray:
    """The shortest path S -> G_R keeping r + margin from the obstacles: a polyline through
    the graph's nodes (its segments at S and G_R keep only what S and G_R themselves have).

    Args:
        world: the scenario's record (default: the store's).

    Returns:
        Vertices, shape (P, 2), [m], P >= 2; [S, G_R] without obstacles.

    Raises:
        ScenarioError: no such path (the obstacles separate S from G_R).
    """
    w = given(scenario, world)
    route = w.route(scenario.start, scenario.goals[scenario.true_index].position, margin)
    if route is None:
        raise ScenarioError(
            f"scenario {scenario.name}: no collision-free path from environment.start to the "
            f"true goal {scenario.true_goal} keeping robot.radius + {margin:g} m from the "
            f"obstacles; expected a way between them at least "
            f"{2 * (w.space.radius + margin):g} m wide")
    return route


def initial_path(scenario: Scenario, *, world: WorldData | None = None) -> np.ndarray:
    """The shortest path S -> G_R resampled to the scenario's N waypoints evenly by arc
    length, collision-free with `EXECUTION_MARGIN` (docs/method.md section 9).

    Even spacing cuts the polyline's corners; where a cut comes too close to an obstacle the
    margin grows and the path is found again; past `shortest_paths.MARGIN_TRIES` the corners
    themselves become waypoints.

    Raises:
        ScenarioError: no collision-free path of N waypoints exists.
    """
    w = given(scenario, world)
    n = scenario.planner.waypoints
    margin = PATH_MARGIN
    for _ in range(shortest_paths.MARGIN_TRIES):
        path = shortest_paths.resample(shortest_path(scenario, margin=margin, world=w), n)
        short = shortest_paths.shortfall(w.space, path)
        if short <= 0.0:
            return path
        margin += short + 0.01
    polyline = shortest_path(scenario, world=w)
    if len(polyline) <= n:
        path = shortest_paths.resample_keeping_corners(polyline, n)
        if shortest_paths.shortfall(w.space, path) <= 0.0:
            return path
    raise ScenarioError(f"scenario {scenario.name}: no collision-free path of "
                        f"planner.waypoints = {n} waypoints from environment.start to "
                        f"{scenario.true_goal}; expected more waypoints or a wider way")


def field(scenario: Scenario, *, world: WorldData | None = None) -> GeodesicField:
    """The geodesic field of the scenario's goals in its world."""
    return given(scenario, world).field(goals_key(scenario))


def field_sq_distances(scenario: Scenario, points: np.ndarray, *,
                       world: WorldData | None = None) -> np.ndarray:
    """d_G(q)^2 from the field, compiled: what goal inference uses around obstacles.

    Args:
        scenario: the world and goals.
        points: shape (..., N, 2), [m].
        world: the scenario's record (default: the store's).

    Returns:
        Shape (..., N, n), [m^2].
    """
    w = given(scenario, world)
    return geodesic.field_sq_distances(w.space, w.field(goals_key(scenario)), points)


def exact_distances(scenario: Scenario, points: np.ndarray, *,
                    world: WorldData | None = None) -> np.ndarray:
    """d_G(q) from the visibility graph itself, no grid: the reference the field is tested
    against (too slow for the planner's loop).

    Args:
        scenario: the world and goals.
        points: shape (..., 2), [m].
        world: the scenario's record (default: the store's).

    Returns:
        Shape (..., n), [m]; inside a grown obstacle the distance to the nearest point of F
        plus d_G there.
    """
    w = given(scenario, world)
    return geodesic.exact_distances(w.space, w.field(goals_key(scenario)), points)
