"""The collision cost STOMP adds to the DUBIOUS cost around obstacles (docs/method.md section 9).

STOMP's obstacle term (Kalakrishnan et al. 2011, eq. 13): a hinge on the clearance times the
speed, so that a waypoint pays for every metre it travels too close to an obstacle:

    c(j) = w * max(eps + r - d_j, 0) * ||q_dot_j||

with d_j the signed distance to the nearest obstacle (negative inside) of waypoint j and of
the segments either side of it, and ||q_dot_j|| the mean length of those segments (one step
per unit time). Compiled; obstacles beyond eps + r are skipped by their bounding boxes.
"""

from __future__ import annotations

import numba
import numpy as np

from dubious_sim.world import clearance
from dubious_sim.world.free_space import FreeSpace

CLEARANCE_EPS = 0.05
"""eps: the hinge starts this far beyond r, [m], past the planners' acceptance margin
(`free_space.EXECUTION_MARGIN`), so a path the cost is content with is accepted."""
COLLISION_WEIGHT = 1000.0
"""w, [1/m^2]: a waypoint 5 cm inside the margin at the paper's speeds (0.3 m per step) then
costs 15, against at most 1 for the DUBIOUS cost; STOMP's softmax with lambda = 0.1 then gives
a colliding rollout no weight."""


def collision_cost(space: FreeSpace, paths: np.ndarray, *, eps: float = CLEARANCE_EPS,
                   weight: float = COLLISION_WEIGHT) -> np.ndarray:
    """The hinge cost of every waypoint of every path.

    Args:
        space: the free space (obstacles and the robot's radius).
        paths: rollouts, shape (K, N, 2), [m].
        eps: clearance beyond r below which the cost starts, [m].
        weight: w, [1/m^2].

    Returns:
        Shape (K, N), >= 0; all 0 without obstacles.
    """
    p = np.ascontiguousarray(paths, dtype=float)
    a = space.arrays
    return _hinge(p, a.vertices, a.counts, a.boxes, space.radius + eps, weight)


@numba.njit(cache=True, error_model="numpy")
def _hinge(paths, vertices, counts, boxes, reach, weight):  # pragma: no cover - compiled
    n_paths, n_steps = paths.shape[0], paths.shape[1]
    out = np.zeros((n_paths, n_steps))
    spans = np.empty(n_steps)  # clearance of segment [q_j, q_j+1], capped at `reach`
    lengths = np.empty(n_steps)
    for k in range(n_paths):
        for j in range(n_steps - 1):
            px, py = paths[k, j, 0], paths[k, j, 1]
            qx, qy = paths[k, j + 1, 0], paths[k, j + 1, 1]
            lengths[j] = np.sqrt((qx - px) * (qx - px) + (qy - py) * (qy - py))
            lox, hix, loy, hiy = min(px, qx), max(px, qx), min(py, qy), max(py, qy)
            best = reach
            for m in range(counts.shape[0]):
                if clearance.may_be_nearer(lox, loy, hix, hiy, boxes, m, best):
                    best = min(best, clearance.segment_polygon_distance(px, py, qx, qy,
                                                                        vertices, m,
                                                                        counts[m]))
            spans[j] = best
        if n_steps == 1 or spans[:n_steps - 1].min() >= reach:
            continue  # the whole path keeps its distance: no cost
        for j in range(n_steps):
            # A segment's distance is at most its endpoints': only a waypoint inside an
            # obstacle (its segments touching it) has a depth to add, its signed distance.
            d, speed, sides = reach, 0.0, 0
            if j > 0:
                d, speed, sides = min(d, spans[j - 1]), speed + lengths[j - 1], sides + 1
            if j + 1 < n_steps:
                d, speed, sides = min(d, spans[j]), speed + lengths[j], sides + 1
            if d <= 0.0:
                px, py = paths[k, j, 0], paths[k, j, 1]
                for m in range(counts.shape[0]):
                    if clearance.may_be_nearer(px, py, px, py, boxes, m, d):
                        d = min(d, clearance.point_polygon_signed(px, py, vertices, m,
                                                                  counts[m]))
            if d < reach:
                out[k, j] = weight * (reach - d) * speed / sides
    return out
