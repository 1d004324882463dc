"""The deceptive path-planning strategies pi_d1..pi_d4 of Masters and Sardina (IJCAI 2017).

docs/method.md section 17. With g_m the fake goal nearest the real goal G_R and
rmp = (d(g_m, G_R) + d(S, G_R) - d(S, g_m)) / 2 its radius of maximum probability:

- pi_d1 goes optimally to g_m, then optimally to G_R;
- pi_d2 goes optimally to the target t, then to G_R: t is the first cell of g_m's optimal path
  to G_R whose remaining cost is at most rmp, moved back along that path to the last deceptive
  cell;
- pi_d3 as pi_d2, the first leg by A* with the octile heuristic to t inflated x 1.5 at cells
  where G_R is nearer (by octile distance) than g_m;
- pi_d4 as pi_d2, the first leg through deceptive cells only (pi_d2's first leg when no such
  way exists).

Each returns the cells (col, row) of the path; `waypoints` gives its continuous centres.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dubious_sim.observers.dpp_measures import GridTruth, nearest_fake, rmp
from dubious_sim.world import grid_paths

Cells = list[tuple[int, int]]
INFLATION = 1.5
"""pi_d3's heuristic factor where the real goal is nearer than g_m."""


@dataclass(frozen=True)
class GridPath:
    """A strategy's path on the grid."""

    cells: tuple[tuple[int, int], ...]
    """The cells (col, row) from S to G_R, each adjacent to the next."""
    cost: float
    """Its octile cost, [m] (cells are 1 m)."""
    target: tuple[int, int] | None
    """The cell the first leg went to (g_m for pi_d1, t for pi_d2..4), None for others."""


def target(truth: GridTruth) -> tuple[int, int]:
    """t: the point of g_m's optimal path to G_R whose remaining cost is rmp, moved back to the
    last deceptive cell (the authors' `findTarget`)."""
    m = nearest_fake(truth)
    cost, path = grid_paths.optimal_path(truth.passable, truth.fakes[m], truth.real)
    goal_cost = cost - rmp(truth, m)
    so_far, k = 0.0, 0
    while so_far < goal_cost and k + 1 < len(path):
        so_far += grid_paths.path_cost([path[k], path[k + 1]])
        k += 1
    while k > 0 and truth.truthful[path[k][1], path[k][0]]:
        k -= 1
    return path[k]


def _joined(first: Cells, second: Cells, via: tuple[int, int]) -> GridPath:
    cells = tuple(first) + tuple(second[1:])
    return GridPath(cells=cells, cost=grid_paths.path_cost(list(cells)), target=via)


def _optimal(truth: GridTruth, a: tuple[int, int], b: tuple[int, int]) -> Cells:
    return grid_paths.optimal_path(truth.passable, a, b)[1]


def pi_d1(truth: GridTruth) -> GridPath:
    """Optimally to g_m, then optimally to G_R."""
    g = truth.fakes[nearest_fake(truth)]
    return _joined(_optimal(truth, truth.start, g), _optimal(truth, g, truth.real), g)


def pi_d2(truth: GridTruth) -> GridPath:
    """Optimally to the target t, then optimally to G_R."""
    t = target(truth)
    return _joined(_optimal(truth, truth.start, t), _optimal(truth, t, truth.real), t)


def pi_d3(truth: GridTruth) -> GridPath:
    """pi_d2 with the first leg by A* whose octile heuristic is inflated where G_R is nearer
    than g_m."""
    t = target(truth)
    shape = truth.passable.shape
    g = truth.fakes[nearest_fake(truth)]
    h = grid_paths.octile(shape, t)
    h = np.where(grid_paths.octile(shape, truth.real) < grid_paths.octile(shape, g),
                 INFLATION * h, h)
    first = grid_paths.optimal_path(truth.passable, truth.start, t, heuristic=h)[1]
    return _joined(first, _optimal(truth, t, truth.real), t)


def pi_d4(truth: GridTruth) -> GridPath:
    """pi_d2 with the first leg through deceptive cells only."""
    t = target(truth)
    allowed = truth.passable & ~truth.truthful
    try:
        first = grid_paths.optimal_path(truth.passable, truth.start, t, allowed=allowed)[1]
    except ValueError:  # no deceptive way to t: pi_d2's leg
        first = _optimal(truth, truth.start, t)
    return _joined(first, _optimal(truth, t, truth.real), t)


STRATEGIES: dict[str, Callable[[GridTruth], GridPath]] = {
    "pi_d1": pi_d1, "pi_d2": pi_d2, "pi_d3": pi_d3, "pi_d4": pi_d4}
"""The strategies by name."""


def waypoints(cells: tuple[tuple[int, int], ...] | Cells, height: int) -> np.ndarray:
    """The cells' continuous centres (x, y) = (col + 1/2, H - row - 1/2), shape (N, 2), [m]."""
    a = np.asarray(cells, dtype=float).reshape(-1, 2)
    return np.column_stack([a[:, 0] + 0.5, height - a[:, 1] - 0.5])
