"""Goal distances: Euclidean bits without obstacles, geodesic within max(1 %, 2 cm) around them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import shapely
from shapely.ops import nearest_points
from worlds import Reference, box, moved_bounds, random_world, rigid_motion, rotation, world

from dubious_sim.world import (
    distances,
    free_space,
    geodesic,
    precomputed,
    scenario_file,
    shortest_paths,
)


def test_without_obstacles_the_squared_euclidean_distance_bit_for_bit():
    s = scenario_file.load("fig4-decoy")
    points = np.random.default_rng(0).normal(0.0, 5.0, (7, 40, 2))
    dx = points[..., None, 0] - s.goal_positions[:, 0]
    dy = points[..., None, 1] - s.goal_positions[:, 1]
    np.testing.assert_array_equal(distances.goal_sq_distances(s, points), dx * dx + dy * dy)
    assert distances.reference_length(s) == float(np.hypot(10.0, -4.0))


@pytest.mark.parametrize("seed", [0, *(pytest.param(k, marks=pytest.mark.slow)
                                       for k in range(1, 12))])
def test_geodesic_field_within_one_percent_or_2_cm_of_the_reference(seed):
    s = random_world(seed, count=5)
    reference = Reference(s)
    space = precomputed.of(s).space
    rng = np.random.default_rng(seed)
    points = rng.uniform([-8.0, -6.0], [8.0, 6.0], (600, 2))
    points = points[free_space.clearances(space, points) >= space.radius][:150]
    # Points on F's boundary too: the corners of the grown obstacles, where routes bend.
    rim = shortest_paths.corner_nodes(space, space.radius * (1 + 1e-9))[0]
    points = np.vstack([points, rim[:: max(1, len(rim) // 50)]])
    found = np.sqrt(distances.goal_sq_distances(s, points[None])[0])
    exact = precomputed.exact_distances(s, points)
    for g, goal in enumerate(s.goal_positions):
        to_goal = reference.from_goal(goal)
        expected = np.array([reference.distance(p, goal, to_goal) for p in points])
        tolerance = np.maximum(0.01 * expected, 0.02)
        assert np.all(np.abs(found[:, g] - expected) <= tolerance), (
            f"goal {g}: worst {np.max(np.abs(found[:, g] - expected) / tolerance):.2f} x tol")
        # The graph itself (no grid) within the arcs' approximation, a few millimetres.
        assert np.all(np.abs(exact[:, g] - expected) <= 0.002 * expected + 0.002)


def test_goal_in_plain_sight_gives_the_euclidean_distance_exactly():
    s = world([box(-1.0, -3.0, -0.5, 2.0)])
    points = np.array([[2.0, 1.0], [3.0, -3.0], [-2.0, 3.0]])
    found = distances.goal_sq_distances(s, points)
    dx = points[:, None, 0] - s.goal_positions[:, 0]
    dy = points[:, None, 1] - s.goal_positions[:, 1]
    euclid = dx * dx + dy * dy
    np.testing.assert_array_equal(found[:2], euclid[:2])  # right of the wall: all goals seen
    # Behind the wall G3 (4, -4) is further than the straight line.
    behind = distances.goal_sq_distances(s, np.array([[-3.0, -1.0]]))[0]
    assert behind[2] > (7.0**2 + 3.0**2) + 0.1


def test_a_point_inside_a_grown_obstacle_is_the_nearest_point_of_f_plus_its_distance():
    s = world([box(-1.0, -3.0, 1.0, 2.0)])
    inside = np.array([[0.9, 0.0], [1.1, 1.0], [-0.2, -2.95]])
    found = np.sqrt(distances.goal_sq_distances(s, inside))
    grown = shapely.box(-1.0, -3.0, 1.0, 2.0).buffer(s.robot.radius, quad_segs=64)
    for p, row in zip(inside, found, strict=True):
        nearest = np.asarray(nearest_points(grown.exterior, shapely.Point(p))[0]
                             .coords[0])
        expected = np.hypot(*(nearest - p)) + np.sqrt(
            distances.goal_sq_distances(s, nearest[None])[0])
        np.testing.assert_allclose(row, expected, atol=2e-3)
    # Continuous across the boundary of F: just outside and just inside agree.
    edge = np.array([[1.0 + s.robot.radius + 1e-6, 0.5], [1.0 + s.robot.radius - 1e-6, 0.5]])
    near = np.sqrt(distances.goal_sq_distances(s, edge))
    np.testing.assert_allclose(near[0], near[1], atol=1e-4)


def test_a_walled_off_pocket_is_far_but_finite():
    ring = [box(-7.0, -5.0, -1.0, -4.5), box(-7.0, -0.5, -1.0, 0.0), box(-7.0, -5.0, -6.5, 0.0),
            box(-1.5, -5.0, -1.0, 0.0)]
    s = world(ring, start=(-7.5, 3.0))
    found = distances.goal_sq_distances(s, np.array([[-4.0, -2.5]]))[0]
    assert np.all(np.isfinite(found))
    assert np.all(np.sqrt(found) >= geodesic.UNREACHABLE_FACTOR * np.hypot(16.0, 12.0) * 0.99)


def test_field_is_cached_per_world_and_deterministic():
    s = random_world(1)
    assert precomputed.field(s) is precomputed.field(s)
    points = np.random.default_rng(2).uniform([-8, -6], [8, 6], (5, 40, 2))
    np.testing.assert_array_equal(distances.goal_sq_distances(s, points),
                                  distances.goal_sq_distances(s, points))
    assert distances.goal_sq_distances(s, points).shape == (5, 40, 3)


def test_reference_length_is_the_shortest_path():
    s = world([box(-1.0, -3.0, -0.5, 2.0)])
    length = distances.reference_length(s)
    assert length == pytest.approx(shortest_paths.polyline_length(precomputed.shortest_path(s)))
    assert length > np.hypot(10.0, 4.0)


def moved_world(s, angle: float, shift, mirror: bool):
    """The whole world moved rigidly (and maybe mirrored): bounds, start, goals, obstacles."""
    f = rigid_motion(angle, shift, mirror)
    return dataclasses.replace(
        s, bounds=moved_bounds(s.bounds, f), start=f(s.start),
        goals=tuple(dataclasses.replace(g, position=f(g.position)) for g in s.goals),
        obstacles=tuple(dataclasses.replace(o, polygon=tuple(f(p) for p in o.polygon))
                        for o in s.obstacles)), rotation(angle, mirror)


@pytest.mark.parametrize(("angle", "shift", "mirror"), [
    (0.0, (1000.25, -37.5), False), (0.7, (3.0, -2.0), False), (2.1, (-50.0, 8.0), True),
    (np.pi / 2, (0.0, 0.0), True)])
def test_geodesic_distances_follow_a_moved_world(angle, shift, mirror):
    s = random_world(4)
    t, rot = moved_world(s, angle, shift, mirror)
    space = precomputed.of(s).space
    points = np.random.default_rng(3).uniform([-8.0, -6.0], [8.0, 6.0], (400, 2))
    points = points[free_space.clearances(space, points) >= space.radius][:200]
    here = np.sqrt(distances.goal_sq_distances(s, points))
    there = np.sqrt(distances.goal_sq_distances(t, points @ rot.T + shift))
    if angle == 0.0 and not mirror:  # a translation moves the grid with the world
        np.testing.assert_allclose(there, here, atol=1e-6)
    else:  # each within max(1 %, 2 cm) of the truth
        assert np.all(np.abs(there - here) <= 2 * np.maximum(0.01 * here, 0.02))
