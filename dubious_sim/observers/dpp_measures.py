"""The deceptive path-planning measures on an octile grid (Masters and Sardina, IJCAI 2017).

docs/method.md section 17: a cell Q is truthful when, for every fake goal g,
d(Q, g) - d(S, g) > d(Q, G_R) - d(S, G_R) (d the grid path cost): ties, and a fake's own cell,
are deceptive. A point of a continuous path counts as the cell it lies in. The measures of a
path are its cost ratio, its last deceptive point (LDP) and deceptive density as fractions of
its length, and whether it is truthful at 10, 25, 50, 75, 90 and 99 % of its length.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from dubious_sim.world import grid_paths

PERCENTS = (10, 25, 50, 75, 90, 99)
"""Where along the path truthfulness is reported, % of its length."""
TIE = 1e-9
"""Cost differences closer than this are a tie (the authors round them to 1e-3)."""


@dataclass(frozen=True)
class GridTruth:
    """One problem on its grid: the costs every measure and strategy needs."""

    passable: np.ndarray
    """Passable cells, bool, shape (H, W), indexed [row, col], row 0 at the top."""
    start: tuple[int, int]
    """S, (col, row)."""
    real: tuple[int, int]
    """G_R, (col, row)."""
    fakes: tuple[tuple[int, int], ...]
    """The fake goals, (col, row)."""
    to_real: np.ndarray
    """d(Q, G_R) per cell, shape (H, W); inf where unreachable."""
    to_fakes: np.ndarray
    """d(Q, g) per fake and cell, shape (F, H, W)."""
    truthful: np.ndarray
    """The truthful cells, bool, shape (H, W); blocked and unreachable cells count as
    truthful (no observer's costs are defined there, so they never count as deception)."""

    @property
    def optimal_cost(self) -> float:
        """d(S, G_R)."""
        return float(self.to_real[self.start[1], self.start[0]])

    def cost(self, a: tuple[int, int], fake: int | None = None) -> float:
        """d(a, G_R), or d(a, fakes[fake])."""
        table = self.to_real if fake is None else self.to_fakes[fake]
        return float(table[a[1], a[0]])


def grid_truth(passable: np.ndarray, start: tuple[int, int], real: tuple[int, int],
               fakes: tuple[tuple[int, int], ...]) -> GridTruth:
    """The costs of a problem (one Dijkstra search per goal) and its truthful cells."""
    passable = np.asarray(passable, dtype=bool)
    to_real = grid_paths.distances(passable, real)
    to_fakes = np.stack([grid_paths.distances(passable, g) for g in fakes])
    sc, sr = start
    real_gap = to_real - to_real[sr, sc]
    with np.errstate(invalid="ignore"):
        gaps = to_fakes - to_fakes[:, sr, sc][:, None, None]
        truthful = np.all(gaps > real_gap + TIE, axis=0)
    for col, row in fakes:
        truthful[row, col] = False
    unknown = ~passable | ~np.isfinite(to_real)
    truthful[unknown] = True
    truthful.flags.writeable = False
    return GridTruth(passable=passable, start=start, real=real, fakes=tuple(fakes),
                     to_real=to_real, to_fakes=to_fakes, truthful=truthful)


def nearest_fake(truth: GridTruth) -> int:
    """g_m: the index of the fake goal nearest G_R by grid path cost (the first on a tie)."""
    return int(np.argmin([truth.cost(g) for g in truth.fakes]))


def rmp(truth: GridTruth, fake: int) -> float:
    """The radius of maximum probability of a fake goal:
    (d(g, G_R) + d(S, G_R) - d(S, g)) / 2."""
    g = truth.fakes[fake]
    return (truth.cost(g) + truth.optimal_cost - truth.cost(truth.start, fake)) / 2.0


@dataclass(frozen=True)
class Measures:
    """The DPP measures of one path."""

    cost_ratio: float
    """Continuous length / the problem's optimal grid cost d(S, G_R)."""
    ldp: float
    """Arc length at the last deceptive point (every later point is truthful) / length, in
    [0, 1]; 0 when no point is deceptive."""
    density: float
    """Length of the deceptive part / length, in [0, 1]."""
    truthful: tuple[bool, ...]
    """Truthful or not at each of `PERCENTS` % of the length."""
    length: float
    """The path's continuous length, [m] (cells are 1 m)."""


def cell_of(points: np.ndarray, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """The cell (col, row) each continuous point (x, y) lies in (y up: row = H - 1 - floor(y)),
    points on the map's far edges counted in its last cells. Arrays of shape (P,)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    col = np.clip(np.floor(points[:, 0]).astype(np.int64), 0, width - 1)
    row = np.clip(height - 1 - np.floor(points[:, 1]).astype(np.int64), 0, height - 1)
    return col, row


def pieces(waypoints: np.ndarray, height: int, width: int
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cut a polyline where it crosses a cell boundary.

    Returns:
        The pieces' start and end arc lengths (P,) [m] and their cells' col and row (P,).
    """
    q = np.asarray(waypoints, dtype=float)
    starts, ends, cols, rows = [], [], [], []
    travelled = 0.0
    for a, b in itertools.pairwise(q):
        d = b - a
        span = math.hypot(d[0], d[1])
        if span == 0.0:
            continue
        cuts = [0.0, 1.0]
        for axis in (0, 1):
            if d[axis] != 0.0:
                lo, hi = sorted((a[axis], b[axis]))
                lines = np.arange(math.ceil(lo), math.floor(hi) + 1, dtype=float)
                cuts.extend(((lines - a[axis]) / d[axis]).tolist())
        t = np.unique(np.clip(cuts, 0.0, 1.0))
        mids = a + np.outer((t[:-1] + t[1:]) / 2.0, d)
        c, r = cell_of(mids, height, width)
        starts.append(travelled + t[:-1] * span)
        ends.append(travelled + t[1:] * span)
        cols.append(c)
        rows.append(r)
        travelled += span
    if not starts:
        empty = np.zeros(0)
        return empty, empty, empty.astype(np.int64), empty.astype(np.int64)
    return (np.concatenate(starts), np.concatenate(ends), np.concatenate(cols),
            np.concatenate(rows))


def measures(truth: GridTruth, waypoints: np.ndarray) -> Measures:
    """The DPP measures of a continuous path (waypoints (N, 2), [m]) on the problem's grid.

    Raises:
        ValueError: for a path of zero length.
    """
    q = np.asarray(waypoints, dtype=float)
    height, width = truth.passable.shape
    start, end, col, row = pieces(q, height, width)
    if len(start) == 0:
        raise ValueError("a path of zero length has no DPP measures")
    length = float(end[-1])
    deceptive = ~truth.truthful[row, col]
    ldp = float(end[deceptive][-1]) / length if deceptive.any() else 0.0
    density = float(np.sum((end - start)[deceptive])) / length
    at = []
    for p in PERCENTS:
        point = _point_at(q, p / 100.0 * length)
        c, r = cell_of(point[None, :], height, width)
        at.append(bool(truth.truthful[r[0], c[0]]))
    return Measures(cost_ratio=length / truth.optimal_cost, ldp=ldp, density=density,
                    truthful=tuple(at), length=length)


def _point_at(q: np.ndarray, s: float) -> np.ndarray:
    """The point of polyline q at arc length s [m]."""
    seg = np.linalg.norm(np.diff(q, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    k = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1))
    while seg[k] == 0.0 and k > 0:
        k -= 1
    u = 0.0 if seg[k] == 0.0 else min(max((s - cum[k]) / seg[k], 0.0), 1.0)
    return q[k] + u * (q[k + 1] - q[k])


def cost_difference_observer(observer) -> bool:
    """An observer that judges by cost differences, as the DPP measures do
    (`model = "cost_difference"`)."""
    return observer.model == "cost_difference"


def grid_of(scenario) -> GridTruth | None:
    """The grid problem a scenario stands for, or None: E = [0, 0, W, H] with integer W, H
    (at most 4096), the start and every goal at a cell centre, every obstacle an axis-aligned
    box with integer corners, and a cost-difference observer seeing all of E
    (`cost_difference_observer`). A cell is blocked when its centre lies in an obstacle."""
    xmin, ymin, xmax, ymax = scenario.bounds
    if xmin != 0.0 or ymin != 0.0 or not xmax.is_integer() or not ymax.is_integer():
        return None
    width, height = int(xmax), int(ymax)
    if max(width, height) > 4096:
        return None
    full = ((0.0, 0.0), (xmax, 0.0), (xmax, ymax), (0.0, ymax))
    if not any(cost_difference_observer(o) and o.region is not None
               and set(o.region) == set(full) for o in scenario.observers):
        return None
    points = [scenario.start] + [g.position for g in scenario.goals]
    if any(not (x - 0.5).is_integer() or not (y - 0.5).is_integer() for x, y in points):
        return None
    blocked = np.zeros((height, width), dtype=bool)
    for obstacle in scenario.obstacles:
        xs, ys = {x for x, _ in obstacle.polygon}, {y for _, y in obstacle.polygon}
        if len(obstacle.polygon) != 4 or len(xs) != 2 or len(ys) != 2 or \
                not all(v.is_integer() for v in xs | ys):
            return None
        x0, x1, y0, y1 = int(min(xs)), int(max(xs)), int(min(ys)), int(max(ys))
        blocked[height - y1:height - y0, x0:x1] = True
    cells = []
    for x, y in points:
        c, r = cell_of(np.array([[x, y]]), height, width)
        cells.append((int(c[0]), int(r[0])))
    real = cells[1 + scenario.true_index]
    fakes = tuple(c for k, c in enumerate(cells[1:]) if k != scenario.true_index)
    return grid_truth(~blocked, cells[0], real, fakes)


def measures_json(truth: GridTruth, waypoints: np.ndarray) -> dict:
    """The metrics JSON's optional `dpp` block (docs/formats.md section 2)."""
    m = measures(truth, waypoints)
    return {"cost_ratio": m.cost_ratio, "ldp": m.ldp, "density": m.density,
            "truthful": {str(p): t for p, t in zip(PERCENTS, m.truthful, strict=True)}}
