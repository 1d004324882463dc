"""Shortest paths on an octile grid: 8-connected, no corner cutting, octile step costs.

docs/formats.md section 11 and docs/method.md section 17: a straight step costs 1, a diagonal
sqrt(2), and a diagonal step is allowed only when both cells it passes between are passable.
One compiled best-first search (A* with a given heuristic, closed nodes never reopened; with a
zero heuristic it is Dijkstra's) serves every use. Cells are (col, row), row 0 at the top;
arrays are indexed [row, col].
"""

from __future__ import annotations

import heapq
import math

import numba
import numpy as np

SQRT2 = math.sqrt(2.0)
_STEPS = np.array([[-1, 0], [1, 0], [0, -1], [0, 1], [-1, -1], [-1, 1], [1, -1], [1, 1]],
                  dtype=np.int64)
"""(d_row, d_col) of the 8 moves, straight ones first."""


@numba.njit(cache=True)
def _search(passable, allowed, h, source_row, source_col, target_row, target_col,
            steps):  # pragma: no cover - compiled
    height, width = passable.shape
    g = np.full((height, width), np.inf)
    parent = np.full((height, width), -1, dtype=np.int64)
    closed = np.zeros((height, width), dtype=np.bool_)
    # (f, g, col * H + row, parent): ties go to the smaller g, then the smaller (col, row).
    heap = [(h[source_row, source_col], 0.0, source_col * height + source_row, np.int64(-1))]
    while heap:
        _, cost, node, came = heapq.heappop(heap)
        col, row = node // height, node % height
        if closed[row, col]:
            continue
        closed[row, col] = True
        g[row, col] = cost
        parent[row, col] = came
        if row == target_row and col == target_col:
            break
        for k in range(8):
            r, c = row + steps[k, 0], col + steps[k, 1]
            if r < 0 or r >= height or c < 0 or c >= width:
                continue
            if not allowed[r, c] or closed[r, c]:
                continue
            step = 1.0
            if k >= 4:
                if not passable[row, c] or not passable[r, col]:
                    continue  # no corner cutting
                step = 1.4142135623730951
            heapq.heappush(heap, (cost + step + h[r, c], cost + step, c * height + r, node))
    return g, parent


def search(passable: np.ndarray, source: tuple[int, int], *, target: tuple[int, int] | None = None,
           heuristic: np.ndarray | None = None, allowed: np.ndarray | None = None
           ) -> tuple[np.ndarray, np.ndarray]:
    """Best-first search from `source`.

    Args:
        passable: bool, shape (H, W): the map's passable cells (used for corner cutting).
        source: (col, row).
        target: (col, row) to stop at, or None to settle every reachable cell.
        heuristic: per-cell estimate of the cost to `target`, shape (H, W); zeros if None.
        allowed: bool, shape (H, W): the cells the search may enter (`passable` if None).

    Returns:
        g: the settled cost of each cell, inf where not settled, shape (H, W); parent: the cell
        each was reached from as col * H + row, -1 at the source and where not settled.
    """
    passable = np.ascontiguousarray(passable, dtype=np.bool_)
    allowed = passable if allowed is None else np.ascontiguousarray(allowed, dtype=np.bool_)
    h = np.zeros(passable.shape) if heuristic is None else np.ascontiguousarray(heuristic,
                                                                               dtype=float)
    tc, tr = (-1, -1) if target is None else target
    return _search(passable, allowed, h, source[1], source[0], tr, tc, _STEPS)


def distances(passable: np.ndarray, source: tuple[int, int]) -> np.ndarray:
    """Grid path cost from `source` (col, row) to every cell, shape (H, W); inf if unreachable.

    Moves are symmetric, so this is also every cell's cost to `source`.
    """
    return search(passable, source)[0]


def octile(shape: tuple[int, int], target: tuple[int, int]) -> np.ndarray:
    """The octile distance of every cell to `target` (col, row), ignoring walls, shape (H, W)."""
    rows, cols = np.indices(shape)
    dr, dc = np.abs(rows - target[1]), np.abs(cols - target[0])
    return np.maximum(dr, dc) + (SQRT2 - 1.0) * np.minimum(dr, dc)


def optimal_path(passable: np.ndarray, source: tuple[int, int], target: tuple[int, int], *,
                 heuristic: np.ndarray | None = None, allowed: np.ndarray | None = None
                 ) -> tuple[float, list[tuple[int, int]]]:
    """A path from `source` to `target` (col, row) and its cost; A* with the octile heuristic
    unless another is given.

    Raises:
        ValueError: when `target` cannot be reached.
    """
    if source == target:
        return 0.0, [source]
    h = octile(passable.shape, target) if heuristic is None else heuristic
    g, parent = search(passable, source, target=target, heuristic=h, allowed=allowed)
    cost = float(g[target[1], target[0]])
    if not math.isfinite(cost):
        raise ValueError(f"cell {target} cannot be reached from {source}")
    height = parent.shape[0]
    cells = [target]
    node = parent[target[1], target[0]]
    while node != -1:
        cells.append((int(node // height), int(node % height)))
        node = parent[cells[-1][1], cells[-1][0]]
    return cost, cells[::-1]


def path_cost(cells: list[tuple[int, int]]) -> float:
    """The octile cost of a sequence of adjacent cells."""
    a = np.asarray(cells, dtype=float)
    if len(a) < 2:
        return 0.0
    d = np.abs(np.diff(a, axis=0))
    diagonal = (d[:, 0] > 0) & (d[:, 1] > 0)
    return float(np.sum(np.where(diagonal, SQRT2, 1.0)))
