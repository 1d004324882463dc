"""Starting paths in several homotopy classes, for a search that cannot cross obstacles
(docs/method.md section 9): a search that starts from the shortest path, local or sampling,
does not reach a route on the far side of an obstacle."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import shapely

from dubious_sim.world import precomputed, shortest_paths
from dubious_sim.world.precomputed import WorldData
from dubious_sim.world.scenario import Scenario


@dataclass(frozen=True)
class StartPath:
    """A collision-free starting path for a planner, in one homotopy class."""

    label: str
    """"shortest", or "<obstacle>:left" / "<obstacle>:right": the side of that obstacle the
    path passes on, seen from S looking towards G_R."""
    waypoints: np.ndarray
    """Waypoints, shape (N, 2), [m]; q_0 = S, q_{N-1} = G_R."""
    length: float
    """Length of the polyline, [m]."""


def homotopy_starts(scenario: Scenario, *, world: WorldData | None = None
                    ) -> tuple[StartPath, ...]:
    """Starting paths in several homotopy classes, for a search that cannot cross obstacles.

    The shortest path, then for each obstacle and each side (left, right, seen from S towards
    G_R) the shortest path forced through that obstacle's outermost node on that side: it
    passes the obstacle on that side. Each is resampled to N waypoints like
    `precomputed.initial_path` and kept only when collision-free with
    `free_space.EXECUTION_MARGIN`; one per homotopy class (`homotopy_class`). Ordered by
    length, the shortest path first. Without obstacles: the straight line.

    Args:
        world: the scenario's record (default: the store's).

    Raises:
        ScenarioError: no collision-free path at all.
    """
    world = precomputed.given(scenario, world)
    space = world.space
    first = precomputed.initial_path(scenario, world=world)
    starts = [StartPath("shortest", first, shortest_paths.polyline_length(first))]
    if space.empty:
        return tuple(starts)
    n = scenario.planner.waypoints
    start = np.asarray(scenario.start, dtype=float)
    goal = scenario.goal_position
    g = world.graph(space.radius + shortest_paths.PATH_MARGIN)
    from_start = shortest_paths.tree_from(space, g, start)
    from_goal = shortest_paths.tree_from(space, g, goal)
    left = np.array([-(goal - start)[1], (goal - start)[0]])
    anchors = anchors_of(scenario)
    seen = {homotopy_class(first, anchors)}
    for k, obstacle in enumerate(scenario.obstacles):
        mine = np.flatnonzero((g.owners == k) & np.isfinite(from_start[0] + from_goal[0]))
        if not len(mine):
            continue
        reach = (g.nodes[mine] - start) @ left
        for side, node in (("left", mine[np.argmax(reach)]), ("right", mine[np.argmin(reach)])):
            polyline = np.vstack([shortest_paths.path_along(g, from_start, node, start)[:-1],
                                  shortest_paths.path_along(g, from_goal, node, goal)[::-1]])
            path = shortest_paths.resample(polyline, n)
            if shortest_paths.shortfall(space, path) > 0.0 and len(polyline) <= n:
                path = shortest_paths.resample_keeping_corners(polyline, n)
            key = homotopy_class(path, anchors)
            if key in seen or shortest_paths.shortfall(space, path) > 0.0:
                continue
            seen.add(key)
            starts.append(StartPath(f"{obstacle.name}:{side}", path,
                                    shortest_paths.polyline_length(path)))
    return (starts[0], *sorted(starts[1:], key=lambda s: s.length))


def anchors_of(scenario: Scenario) -> np.ndarray:
    """A point inside each obstacle, shape (M, 2), [m]: where its ray of `homotopy_class`
    starts."""
    return np.array([shapely.Polygon(o.polygon).point_on_surface().coords[0]
                     for o in scenario.obstacles]).reshape(-1, 2)


def homotopy_class(path: np.ndarray, anchors: np.ndarray) -> tuple[tuple[int, int], ...]:
    """Which way a path winds among the obstacles: its reduced word of ray crossings.

    From a point inside each obstacle a ray goes up (tilted slightly, so that no two rays
    overlap); every crossing of the path with obstacle k's ray adds (k, +1) or (k, -1) by the
    side it crosses from, and a crossing undone at once cancels. Two collision-free paths with
    the same endpoints are homotopic in free space exactly when their words are equal.

    Args:
        path: waypoints, shape (N, 2), [m].
        anchors: ray origins, shape (M, 2), [m].
    """
    direction = np.array([math.sin(0.1), math.cos(0.1)])
    word: list[tuple[int, int]] = []
    p = np.asarray(path, dtype=float)
    for a, b in itertools.pairwise(p):
        step = b - a
        for k, o in enumerate(anchors):
            # a + s (b - a) = o + t d with s in [0, 1), t >= 0, solved by 2 x 2 cross products.
            denom = step[0] * direction[1] - step[1] * direction[0]
            if denom == 0.0:
                continue
            rel = o - a
            s = (rel[0] * direction[1] - rel[1] * direction[0]) / denom
            t = (rel[0] * step[1] - rel[1] * step[0]) / denom
            if 0.0 <= s < 1.0 and t >= 0.0:
                sign = 1 if denom > 0.0 else -1
                if word and word[-1] == (k, -sign):
                    word.pop()
                else:
                    word.append((k, sign))
    return tuple(word)
