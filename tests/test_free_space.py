"""Free space: exact clearances and collision checks, shortest paths, starting paths."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import shapely
from worlds import Reference, box, random_world, world

from dubious_sim.errors import ScenarioError
from dubious_sim.world import clearance, free_space, homotopy, precomputed, shortest_paths
from dubious_sim.world.free_space import EXECUTION_MARGIN

L_SHAPE = ((0.0, 0.0), (2.0, 0.0), (2.0, 0.5), (0.5, 0.5), (0.5, 2.0), (0.0, 2.0))
CLOCKWISE_TRIANGLE = ((3.0, 3.0), (4.0, 5.0), (5.0, 2.0))


def shapely_signed(polygons, points):
    union = shapely.union_all([shapely.Polygon(p) for p in polygons])
    pts = shapely.points(points)
    inside = shapely.contains(union, pts)
    return np.where(inside, -shapely.distance(union.boundary, pts), shapely.distance(union, pts))


def test_point_and_segment_clearances_match_shapely():
    polygons = [box(-2.5, -2.0, -0.5, 0.5), L_SHAPE, CLOCKWISE_TRIANGLE]
    s = world(list(polygons))
    arrays = clearance.pack(s.obstacles)
    rng = np.random.default_rng(0)
    points = rng.uniform(-3.0, 6.0, (3000, 2))
    np.testing.assert_allclose(clearance.point_clearance(arrays, points),
                               shapely_signed(polygons, points), atol=1e-12)
    ends = points + rng.normal(0.0, 1.5, points.shape)
    union = shapely.union_all([shapely.Polygon(p) for p in polygons])
    expected = shapely.distance(union, shapely.linestrings(np.stack([points, ends], axis=1)))
    np.testing.assert_allclose(clearance.segment_clearance(arrays, points, ends), expected,
                               atol=1e-12)
    # A cutoff caps large distances and changes none below it.
    capped = clearance.point_clearance(arrays, points, cutoff=0.3)
    exact = shapely_signed(polygons, points)
    np.testing.assert_allclose(capped, np.minimum(exact, 0.3), atol=1e-12)


def test_overlapping_obstacles_have_exact_clearance_outside_and_a_negative_one_inside():
    polygons = [box(-1.0, -1.0, 1.0, 0.5), L_SHAPE]
    arrays = clearance.pack(world(list(polygons)).obstacles)
    points = np.random.default_rng(0).uniform(-2.0, 3.0, (3000, 2))
    found, expected = clearance.point_clearance(arrays, points), shapely_signed(polygons, points)
    outside = expected > 0.0
    np.testing.assert_allclose(found[outside], expected[outside], atol=1e-12)
    # Inside, the depth into the deepest single obstacle: no deeper than into the union.
    assert np.all(found[~outside] <= 0.0) and np.all(found[~outside] >= expected[~outside] - 1e-12)


def test_segment_through_a_thin_obstacle_without_endpoints_inside_collides():
    arrays = clearance.pack(world([box(0.0, -2.0, 0.01, 2.0)]).obstacles)
    assert clearance.segment_clearance(arrays, np.array([-1.0, 0.0]), np.array([1.0, 0.0])) == 0.0
    # Along an edge (touching it) is distance 0 too; parallel at 0.5 is 0.5.
    assert clearance.segment_clearance(arrays, np.array([0.0, -3.0]), np.array([0.0, 3.0])) == 0.0
    assert clearance.segment_clearance(arrays, np.array([-0.5, -3.0]),
                                       np.array([-0.5, 3.0])) == 0.5


def test_collision_free_is_exact_at_the_boundary_of_free_space():
    # r = 0.25 and the coordinates are binary fractions: the clearance is exact in floating point.
    s = world([box(0.0, 0.0, 1.0, 1.0)], radius=0.25)
    space = precomputed.of(s).space
    grazing = np.array([[-1.0, 1.25], [2.0, 1.25]])
    assert free_space.collision_free(space, grazing)
    assert not free_space.collision_free(space, grazing - [0.0, 2.0**-20])
    corner = 1.0 + 0.25 / np.sqrt(2.0)  # a diagonal past the corner at distance r
    assert free_space.collision_free(space, np.array([[corner - 1, corner + 1],
                                                      [corner + 1, corner - 1]]))
    assert not free_space.collision_free(space, np.array([[corner - 1.01, corner + 1],
                                                          [corner + 0.99, corner - 1]]))
    # Waypoints outside E are never collision-free.
    assert not free_space.collision_free(space, np.array([[-1.0, 2.0], [-9.0, 2.0]]))
    # The margin asks for more room, except on the segments at the endpoints.
    assert not free_space.collision_free(space, np.array([[-1.0, 1.25], [0.5, 1.3], [2.0, 1.3]]),
                                         margin=0.1)


def test_free_space_region_and_clearance_agree():
    s = random_world(3)
    space = precomputed.of(s).space
    region = space.region()
    points = np.random.default_rng(1).uniform([-8, -6], [8, 6], (2000, 2))
    free = free_space.clearances(space, points) >= space.radius
    # The drawn region's round corners are polygons: allow a point within 1 mm of its edge.
    inside = shapely.contains_xy(region, points[:, 0], points[:, 1])
    near = shapely.distance(region.boundary, shapely.points(points)) < 1e-3
    assert np.all((free == inside) | near)


@pytest.mark.parametrize("seed", range(5))
def test_shortest_path_is_collision_free_and_as_short_as_the_reference(seed):
    s = random_world(seed, count=5)
    path = precomputed.shortest_path(s)
    space = precomputed.of(s).space
    np.testing.assert_array_equal(path[0], s.start)
    np.testing.assert_array_equal(path[-1], s.goal_position)
    assert free_space.collision_free(space, path, margin=shortest_paths.PATH_MARGIN)
    reference = Reference(s, margin=shortest_paths.PATH_MARGIN)
    expected = reference.distance(s.start, s.goal_position, reference.from_goal(s.goal_position))
    length = shortest_paths.polyline_length(path)
    # Circumscribed corner arcs make it a little longer than the (inscribed) reference.
    assert expected - 1e-6 <= length <= expected * 1.003 + 1e-3


def test_shortest_path_goes_round_a_wall_and_is_straight_without_obstacles():
    s = world([box(-1.0, -3.0, -0.5, 2.0)])
    path = precomputed.shortest_path(s)
    assert len(path) > 2
    assert path[:, 1].min() < -3.0 - s.robot.radius  # under the wall: shorter to G3 (4, -4)
    line = precomputed.shortest_path(world([]))
    np.testing.assert_array_equal(line, [s.start, s.goal_position])


def test_no_path_is_a_one_line_scenario_error():
    s = world([box(-1.0, -6.0, -0.5, 6.0)])  # a wall across the whole map
    message = ("scenario world: no collision-free path from environment.start to the true goal "
               "G3 keeping robot.radius + 0.02 m from the obstacles; expected a way between "
               "them at least 0.34 m wide")
    with pytest.raises(ScenarioError) as caught:
        precomputed.shortest_path(s)
    assert str(caught.value) == message
    with pytest.raises(ScenarioError):
        precomputed.initial_path(s)


def test_a_gap_narrower_than_the_robot_is_closed():
    gap = [box(-1.0, -6.0, -0.5, -0.16), box(-1.0, 0.16, -0.5, 6.0)]  # 0.32 m < 2 (r + 0.02)
    with pytest.raises(ScenarioError):
        precomputed.shortest_path(world(gap))
    wide = [box(-1.0, -6.0, -0.5, -0.2), box(-1.0, 0.2, -0.5, 6.0)]
    path = precomputed.shortest_path(world(wide))
    assert np.all(np.abs(path[(path[:, 0] > -1.0) & (path[:, 0] < -0.5), 1]) <= 0.03 + 1e-9)


def test_resample_spaces_waypoints_evenly_on_the_polyline():
    polyline = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 4.0], [6.0, 8.0]])
    path = shortest_paths.resample(polyline, 25)
    steps = np.hypot(*np.diff(path, axis=0).T)
    assert len(path) == 25
    np.testing.assert_array_equal(path[[0, -1]], polyline[[0, -1]])
    on_line = shapely.distance(shapely.LineString(polyline), shapely.points(path))
    assert on_line.max() < 1e-12
    # Even in arc length: chords are equal except the two that cut corners.
    assert np.sum(np.abs(steps - 12.0 / 24) > 1e-9) <= 2
    kept = shortest_paths.resample_keeping_corners(polyline, 12)
    assert len(kept) == 12
    assert all(any(np.allclose(v, k) for k in kept) for v in polyline)


@pytest.mark.parametrize("seed", range(4))
def test_initial_path_has_n_waypoints_and_room_to_execute(seed):
    s = random_world(seed, count=5)
    path = precomputed.initial_path(s)
    space = precomputed.of(s).space
    assert path.shape == (s.planner.waypoints, 2)
    np.testing.assert_array_equal(path[[0, -1]], [s.start, s.goal_position])
    assert free_space.collision_free(space, path, margin=EXECUTION_MARGIN)


def test_initial_path_grows_its_margin_where_resampling_cuts_a_corner():
    # A sharp turn round a thin post close to the start: 40 even waypoints cut it.
    s = world([box(-5.0, -6.0, -4.9, 0.5)], start=(-5.6, -5.0), goals=((4.0, 4.0), (-4.3, -5.0)))
    s = dataclasses.replace(s, planner=dataclasses.replace(s.planner, waypoints=12))
    space = precomputed.of(s).space
    plain = shortest_paths.resample(precomputed.shortest_path(s), 12)
    assert not free_space.collision_free(space, plain, margin=EXECUTION_MARGIN)
    path = precomputed.initial_path(s)
    assert free_space.collision_free(space, path, margin=EXECUTION_MARGIN)


def test_homotopy_starts_pass_each_side_of_a_wall():
    s = world([box(-1.0, -3.0, -0.5, 3.0)], goals=((4.0, 4.0), (4.0, 0.0)))
    s = dataclasses.replace(s, true_goal="G2")
    starts = homotopy.homotopy_starts(s)
    labels = [st.label for st in starts]
    assert labels[0] == "shortest"
    assert len(starts) == 2 and labels[1] in ("o0:left", "o0:right")
    space = precomputed.of(s).space
    sides = set()
    for st in starts:
        assert st.waypoints.shape == (40, 2)
        assert free_space.collision_free(space, st.waypoints, margin=EXECUTION_MARGIN)
        np.testing.assert_array_equal(st.waypoints[[0, -1]], [s.start, s.goal_position])
        crossing = st.waypoints[np.argmin(np.abs(st.waypoints[:, 0] + 0.75))]
        sides.add(bool(crossing[1] > 0.0))
        assert st.length == pytest.approx(shortest_paths.polyline_length(st.waypoints))
    assert sides == {True, False}  # one above the wall, one below


@pytest.mark.parametrize("seed", range(3))
def test_homotopy_starts_are_distinct_classes_and_collision_free(seed):
    s = random_world(seed, count=4)
    starts = homotopy.homotopy_starts(s)
    anchors = homotopy.anchors_of(s)
    words = [homotopy.homotopy_class(st.waypoints, anchors) for st in starts]
    assert len(set(words)) == len(words) >= 2
    space = precomputed.of(s).space
    assert all(free_space.collision_free(space, st.waypoints, margin=EXECUTION_MARGIN)
               for st in starts)
    lengths = [st.length for st in starts[1:]]
    assert lengths == sorted(lengths)
    assert starts[0].length <= min(lengths) + 1e-9


def test_homotopy_class_words():
    anchors = np.array([[0.0, 0.0]])
    over = np.array([[-2.0, 0.0], [0.0, 2.0], [2.0, 0.0]])
    under = np.array([[-2.0, 0.0], [0.0, -2.0], [2.0, 0.0]])
    word = homotopy.homotopy_class(over, anchors)
    assert len(word) == 1 and word[0][0] == 0
    assert homotopy.homotopy_class(over[::-1], anchors) == ((0, -word[0][1]),)
    assert homotopy.homotopy_class(under, anchors) == ()
    there_and_back = np.array([[-2.0, 0.0], [0.0, 2.0], [-2.0, 0.1], [0.0, -2.0], [2.0, 0.0]])
    assert homotopy.homotopy_class(there_and_back, anchors) == ()


def test_shortest_paths_follow_a_translated_world():
    s = random_world(2)
    shift = np.array([1000.5, -250.25])

    def moved(p):
        return tuple(tuple(map(float, np.asarray(v) + shift)) for v in p)

    t = dataclasses.replace(
        s, bounds=tuple(np.r_[np.asarray(s.bounds[:2]) + shift, np.asarray(s.bounds[2:]) + shift]),
        start=tuple(np.asarray(s.start) + shift),
        goals=tuple(dataclasses.replace(g, position=tuple(np.asarray(g.position) + shift))
                    for g in s.goals),
        obstacles=tuple(dataclasses.replace(o, polygon=moved(o.polygon)) for o in s.obstacles))
    a, b = precomputed.initial_path(s), precomputed.initial_path(t)
    np.testing.assert_allclose(b - shift, a, atol=1e-8)


WALLED_OFF = """
[[obstacles]]
name = "wall"
box = [-1.0, -6.0, -0.5, 6.0]
"""


def test_plan_and_run_without_a_way_through_exit_2_with_one_line(run_cli, scenario_file):
    path = scenario_file(("[planner]", WALLED_OFF + "\n[planner]"))
    for command in ("plan", "run"):
        status, out, err = run_cli(command, path, "--iterations", "5", "--quiet")
        assert status == 2 and out == ""
        assert err.count("\n") == 1 and err.startswith(
            "scenario base: no collision-free path from environment.start to the true goal "
            "G3"), err
