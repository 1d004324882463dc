"""STOMP's collision cost: a hinge on the clearance of waypoints and segments times the speed."""

from __future__ import annotations

import numpy as np
import shapely
from worlds import box, world

from dubious_sim.planning import collision
from dubious_sim.world import precomputed


def reference(s, paths, eps, weight):
    """The hinge from shapely's distances, waypoint by waypoint."""
    union = shapely.union_all([shapely.Polygon(o.polygon) for o in s.obstacles])
    reach = s.robot.radius + eps
    out = np.zeros(paths.shape[:2])
    for k, path in enumerate(paths):
        segments = [shapely.LineString(path[j:j + 2]) for j in range(len(path) - 1)]
        span = [min(union.distance(seg), reach) for seg in segments]
        lengths = np.hypot(*np.diff(path, axis=0).T)
        for j in range(len(path)):
            p = shapely.Point(path[j])
            d = -union.boundary.distance(p) if union.contains(p) else reach
            sides = [i for i in (j - 1, j) if 0 <= i < len(segments)]
            d = min([d, *(span[i] for i in sides)])
            if d < reach:
                out[k, j] = weight * (reach - d) * np.mean([lengths[i] for i in sides])
    return out


def test_hinge_matches_its_definition():
    s = world([box(-1.0, -3.0, -0.5, 2.0), ((1.5, -3.5), (3.0, -1.0), (2.0, -0.5))])
    space = precomputed.of(s).space
    rng = np.random.default_rng(0)
    line = np.linspace([-6.0, 0.0], [4.0, -4.0], 30)
    paths = line + np.cumsum(rng.normal(0.0, 0.15, (8, 30, 2)), axis=1)
    found = collision.collision_cost(space, paths, eps=0.05, weight=1000.0)
    np.testing.assert_allclose(found, reference(s, paths, 0.05, 1000.0), atol=1e-9)
    assert (found > 0).any() and (found == 0).any()


def test_hinge_is_zero_with_room_and_grows_with_depth_and_speed():
    s = world([box(0.0, 0.0, 1.0, 1.0)], radius=0.25)
    space = precomputed.of(s).space

    def across(y, n=20):
        return np.linspace([-2.0, y], [3.0, y], n)[None]

    reach = 0.25 + collision.CLEARANCE_EPS
    assert collision.collision_cost(space, across(1.0 + reach + 1e-9)).max() == 0.0
    costs = [collision.collision_cost(space, across(y)).sum() for y in (1.2, 1.0, 0.5)]
    assert 0.0 < costs[0] < costs[1] < costs[2]  # deeper inside costs more
    # The hinge times the speed sums to an integral over the way: twice the waypoints along
    # the same line, each step half as long, cost about the same in total.
    dense, sparse = (collision.collision_cost(space, across(1.2, n)).sum() for n in (321, 161))
    np.testing.assert_allclose(dense, sparse, rtol=0.05)
    none = precomputed.of(world([])).space
    assert collision.collision_cost(none, across(0.5)).max() == 0.0
