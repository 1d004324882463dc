"""The direct planner on a deceptive path-planning problem: the DPP measures themselves.

docs/method.md section 17. Within a cost budget it looks for the path with the latest last
deceptive point (LDP, a fraction of the length), then the highest deceptive density, then the
lowest cost, among paths whose density is at least the reference's (the pi_d strategy the budget
comes from): every candidate goes from S, or optimally from S to a fake goal first, through
deceptive cells only to a deceptive cell t (the shortest such way: one Dijkstra search over the
deceptive cells from S and from each fake), then optimally to G_R (truthfulness never returns
once lost along an optimal way to G_R). The reference path itself is a candidate, so the plan
is never worse than it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dubious_sim.observers.dpp_measures import GridTruth, Measures, measures
from dubious_sim.planning.deceptive_grid import GridPath, waypoints
from dubious_sim.world import grid_paths

CANDIDATES = 32
"""How many deceptive cells per search, best estimated LDP first, are measured exactly."""
SLACK = 1e-9
"""Cost and density comparisons allow this much rounding, [m] and [-]."""


@dataclass(frozen=True)
class DirectResult:
    """The direct planner's choice."""

    path: GridPath
    """The path kept."""
    measures: Measures
    """Its DPP measures."""
    source: str
    """"direct" (a path of its own) or "reference" (the reference was best)."""
    measured: int
    """How many candidate paths were measured exactly."""


def plan(truth: GridTruth, reference: GridPath, *, budget: float | None = None
         ) -> DirectResult:
    """The best path within `budget` (default the reference's cost).

    Args:
        truth: the problem on its grid.
        reference: the pi_d path whose measures are to be beaten (and whose cost is the budget).
        budget: the largest cost allowed, [m].
    """
    height = truth.passable.shape[0]
    budget = reference.cost if budget is None else budget
    ref_measures = measures(truth, waypoints(reference.cells, height))
    best = (reference, ref_measures, "reference")
    deceptive = truth.passable & ~truth.truthful
    measured = 0
    for via in (truth.start, *truth.fakes):
        lead_cost, lead = (0.0, [truth.start]) if via == truth.start else \
            grid_paths.optimal_path(truth.passable, truth.start, via)
        g, parent = grid_paths.search(truth.passable, via, allowed=deceptive)
        total = lead_cost + g + truth.to_real
        ok = deceptive & np.isfinite(total) & (total <= budget + SLACK) & (lead_cost + g > 0)
        rows, cols = np.nonzero(ok)
        if not len(rows):
            continue
        estimate = (lead_cost + g[rows, cols]) / total[rows, cols]
        order = np.lexsort((total[rows, cols], -estimate))[:CANDIDATES]
        measured += len(order)
        for k in order:
            path = _through(truth, lead, parent, (int(cols[k]), int(rows[k])))
            if path.cost > budget + SLACK:
                continue
            m = measures(truth, waypoints(path.cells, height))
            if m.density + SLACK < ref_measures.density:
                continue
            if _better(m, path.cost, best[1], best[0].cost):
                best = (path, m, "direct")
    return DirectResult(path=best[0], measures=best[1], source=best[2], measured=measured)


def _better(m: Measures, cost: float, other: Measures, other_cost: float) -> bool:
    """Later LDP, then higher density, then cheaper."""
    if not math.isclose(m.ldp, other.ldp, abs_tol=SLACK):
        return m.ldp > other.ldp
    if not math.isclose(m.density, other.density, abs_tol=SLACK):
        return m.density > other.density
    return cost < other_cost - SLACK


def _through(truth: GridTruth, lead: list[tuple[int, int]], parent: np.ndarray,
             t: tuple[int, int]) -> GridPath:
    """`lead` (S -> the search's source), the deceptive leg to t from the search's parents,
    then optimally to G_R."""
    height = parent.shape[0]
    leg = [t]
    node = parent[t[1], t[0]]
    while node != -1:
        leg.append((int(node // height), int(node % height)))
        node = parent[leg[-1][1], leg[-1][0]]
    leg.reverse()
    tail = grid_paths.optimal_path(truth.passable, t, truth.real)[1]
    cells = tuple(lead) + tuple(leg[1:]) + tuple(tail[1:])
    return GridPath(cells=cells, cost=grid_paths.path_cost(list(cells)), target=t)
