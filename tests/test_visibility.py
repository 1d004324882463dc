"""The visibility stage: region observers (closed point-in-polygon, against shapely) and
sensors (range, cone, occlusion, motion, against the pointwise definition)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from dubious_sim.observers import occlusion, visibility
from dubious_sim.world.scenario import Goal, Keyframe, Observer, Obstacle, Scenario, Sensor

L_SHAPE = np.array([[0, 0], [4, 0], [4, 1], [1, 1], [1, 3], [0, 3]], dtype=float)
BOX = np.array([[-4, -3], [4, -3], [4, 6], [-4, 6]], dtype=float)


def test_box_detection():
    assert visibility.is_box(BOX)
    assert visibility.is_box(BOX[::-1])
    assert not visibility.is_box(L_SHAPE)
    assert not visibility.is_box(np.array([[0, 0], [2, 0], [3, 1], [0, 1]], dtype=float))


def test_boundary_and_vertices_are_visible():
    for poly in (BOX, L_SHAPE, np.roll(L_SHAPE, 2, axis=0)[::-1]):
        ring = np.vstack([poly, poly[:1]])
        mids = (ring[:-1] + ring[1:]) / 2
        assert visibility.in_polygon(poly, poly).all()
        assert visibility.in_polygon(mids, poly).all()


@settings(max_examples=50, deadline=None)
@given(st.sampled_from([BOX, L_SHAPE]), st.integers(0, 2**32 - 1))
def test_agrees_with_shapely_on_random_points(poly, seed):
    rng = np.random.default_rng(seed)
    lo, hi = poly.min(axis=0) - 1, poly.max(axis=0) + 1
    points = rng.uniform(lo, hi, (500, 2))
    expected = shapely.intersects_xy(shapely.Polygon(poly), points[:, 0], points[:, 1])
    np.testing.assert_array_equal(visibility.in_polygon(points, poly), expected)


def test_batch_shapes():
    points = np.zeros((3, 5, 2))
    assert visibility.in_polygon(points, L_SHAPE).shape == (3, 5)


def test_the_boundary_band_does_not_grow_with_a_translation():
    """Found by hypothesis: the band was relative to |coordinates|, so moving a scenario by
    250 m made a point 2.6e-7 m outside an edge visible."""
    point = np.array([2.63740401, -3.00000026])
    for shift in ([0.0, 0.0], [0.0, 250.0], [1e6, -1e6]):
        assert not visibility.in_polygon(point + shift, BOX + shift)
        assert visibility.in_polygon(np.array([2.6, -3.0]) + shift, BOX + shift)
    assert visibility.edge_tolerance(BOX + 250.0) - visibility.edge_tolerance(BOX) < 1e-12


# ----------------------------------------------------------------------------------------------
# Sensors: the compiled rule against the pointwise definition, written with shapely and math.


def scene(observers, obstacles=()) -> Scenario:
    """A scenario around the given observers and obstacles (only they matter to masks)."""
    return Scenario(name="scene", bounds=(-50.0, -50.0, 50.0, 50.0), start=(-40.0, 0.0),
                    goals=(Goal("A", (40.0, 10.0)), Goal("B", (40.0, -10.0))), true_goal="A",
                    observers=tuple(observers), obstacles=tuple(obstacles))


def sensor_sees(c, heading_deg, fov_deg, reach, obstacles, p) -> bool:
    """The definition, point by point: within range, within fov / 2 of the heading, and the
    segment c -> p meets the interior of no view-blocking obstacle (DE-9IM: interiors meet)."""
    v = np.asarray(p, dtype=float) - np.asarray(c, dtype=float)
    if math.hypot(*v) > reach:
        return False
    if fov_deg < 360.0 and math.hypot(*v) > 0.0:
        off = (math.degrees(math.atan2(v[1], v[0])) - heading_deg + 180.0) % 360.0 - 180.0
        if abs(off) > fov_deg / 2:
            return False
    sight = shapely.LineString([c, p]) if math.hypot(*v) > 0.0 else shapely.Point(c)
    return not any(shapely.relate_pattern(sight, shapely.Polygon(o.polygon), "T********")
                   for o in obstacles if o.blocks_view)


def star(rng, centre, r_min, r_max, n) -> tuple[tuple[float, float], ...]:
    """A simple polygon (convex or not): vertices at sorted angles around `centre`, no gap
    between them of a half turn or more (else the closing edge could cross the others)."""
    while True:
        angles = np.sort(rng.uniform(0, 2 * np.pi, n))
        if np.max(np.diff(np.r_[angles, angles[0] + 2 * np.pi])) < 0.9 * np.pi:
            break
    radii = rng.uniform(r_min, r_max, n)
    polygon = tuple((float(centre[0] + r * np.cos(t)), float(centre[1] + r * np.sin(t)))
                    for r, t in zip(radii, angles, strict=True))
    assert shapely.Polygon(polygon).is_valid
    return polygon


def random_world(seed: int) -> tuple[Scenario, np.ndarray]:
    """Random sensors (any fov, 360 included) among random boxes, convex and non-convex
    obstacles (some see-through), and random points near them."""
    rng = np.random.default_rng(seed)
    obstacles = []
    for i in range(rng.integers(1, 7)):
        cx, cy = rng.uniform(-8, 8, 2)
        kind = rng.integers(0, 3)
        if kind == 0:
            w, h = rng.uniform(0.3, 4, 2)
            polygon = ((cx, cy), (cx + w, cy), (cx + w, cy + h), (cx, cy + h))
        elif kind == 1:
            hull = shapely.MultiPoint(rng.uniform(-2, 2, (8, 2)) + np.array([cx, cy])).convex_hull
            polygon = tuple(hull.exterior.coords)[:-1]
        else:
            polygon = star(rng, (cx, cy), 0.5, 3.0, int(rng.integers(5, 10)))
        polygon = tuple((float(x), float(y)) for x, y in polygon)
        obstacles.append(Obstacle(f"ob{i}", polygon, blocks_view=bool(rng.random() < 0.8)))
    observers = []
    for i in range(rng.integers(1, 5)):
        fov = float(rng.choice([360.0, rng.uniform(5, 359), rng.uniform(5, 180)]))
        observers.append(Observer(f"s{i}", 1.0, sensor=Sensor(
            tuple(float(x) for x in rng.uniform(-10, 10, 2)), float(rng.uniform(-400, 400)),
            fov, float(rng.uniform(1, 15)))))
    points = rng.uniform(-14, 14, (3, 60, 2))
    return scene(observers, obstacles), points


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_sensor_masks_match_the_pointwise_definition(seed):
    s, points = random_world(seed)
    got = visibility.masks(s, points)
    assert got.shape == (len(s.observers), 3, 60)
    for row, o in enumerate(s.observers):
        sensor = o.sensor
        expected = [[sensor_sees(sensor.position, sensor.heading_deg, sensor.fov_deg,
                                 sensor.range, s.obstacles, p) for p in path] for path in points]
        np.testing.assert_array_equal(got[row], expected)


def one_sensor(*, position=(0.0, 0.0), heading=0.0, fov=90.0, reach=5.0, obstacles=()):
    return scene([Observer("s", 1.0, sensor=Sensor(position, heading, fov, reach))], obstacles)


def seen(s: Scenario, points) -> list[bool]:
    return visibility.masks(s, np.asarray(points, dtype=float)[None])[0, 0].tolist()


def test_the_range_circle_and_the_cone_edges_are_visible():
    s = one_sensor(fov=90.0, reach=5.0)
    # On the circle, just outside it; on both cone edges (45 deg), just outside them; the apex.
    points = [(5.0, 0.0), (5.0 + 1e-6, 0.0), (3.0, 3.0), (3.0, -3.0), (3.0, 3.0 + 1e-6),
              (3.0, -3.0 - 1e-6), (0.0, 0.0), (5.0 / math.sqrt(2), 5.0 / math.sqrt(2))]
    assert seen(s, points) == [True, False, True, True, False, False, True, True]


def test_a_full_turn_sees_every_direction_within_range():
    s = one_sensor(heading=33.0, fov=360.0, reach=4.0)
    angles = np.linspace(0, 2 * np.pi, 37)
    ring = np.column_stack([np.cos(angles), np.sin(angles)])
    assert all(seen(s, 4.0 * ring)) and all(seen(s, 2.0 * ring))
    assert not any(seen(s, 4.0001 * ring))


def test_a_wide_cone_is_not_convex():
    s = one_sensor(heading=0.0, fov=300.0, reach=5.0)  # blind wedge of 60 deg behind
    assert seen(s, [(-3.0, 1.0), (-3.0, -1.0), (-3.0, 3.0 * math.tan(math.radians(30)) - 1e-3),
                    (-3.0, 0.0), (0.0, -4.0)]) == [False, False, False, False, True]


BLOCK = Obstacle("block", ((1.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0)))


def test_touching_an_obstacle_or_running_along_it_does_not_occlude():
    s = one_sensor(position=(0.0, 0.0), fov=360.0, reach=10.0, obstacles=[BLOCK])
    # Along the bottom edge and past it; through the corner (1, 1) only; into the near face;
    # the far face and a point inside (occluded); just above the bottom edge (occluded).
    points = [(3.0, 0.0), (1.5, 0.0), (2.0, 2.0), (1.0, 0.5), (2.0, 0.5), (1.5, 0.5),
              (3.0, 1e-6), (3.0, -1e-6)]
    assert seen(s, points) == [True, True, True, True, False, False, False, True]
    # Grazing the corner (1, 1) from the side: past it, and slightly lower (into the block).
    s = one_sensor(position=(0.0, 0.5), fov=360.0, reach=10.0, obstacles=[BLOCK])
    assert seen(s, [(2.0, 1.5), (2.0, 1.4), (4.0, 2.5)]) == [True, False, True]


def test_a_see_through_obstacle_occludes_nothing():
    glass = dataclasses.replace(BLOCK, blocks_view=False)
    s = one_sensor(position=(0.0, 0.5), fov=360.0, reach=10.0, obstacles=[glass])
    assert seen(s, [(5.0, 0.5), (1.5, 0.5)]) == [True, True]


def test_several_obstacles_each_occlude_their_shadow():
    second = Obstacle("second", ((4.0, -3.0), (5.0, -3.0), (5.0, -1.0), (4.0, -1.0)))
    s = one_sensor(position=(0.0, 0.5), fov=360.0, reach=10.0, obstacles=[BLOCK, second])
    assert seen(s, [(6.0, 0.5), (6.0, -2.5), (6.0, 6.0), (3.0, -1.25)]) == [
        False, False, True, True]


U_SHAPE = Obstacle("u", ((0.0, 0.0), (3.0, 0.0), (3.0, 3.0), (2.0, 3.0), (2.0, 1.0), (1.0, 1.0),
                         (1.0, 3.0), (0.0, 3.0)))


def test_a_non_convex_obstacle_hides_only_behind_its_arms():
    s = one_sensor(position=(1.5, 6.0), heading=-90.0, fov=360.0, reach=20.0,
                   obstacles=[U_SHAPE])
    # Down into the notch to its floor; along its inner walls; through an arm; below the base.
    points = [(1.5, 1.0), (1.5, 1.5), (1.0, 2.0), (2.0, 1.0), (0.5, 2.0), (1.5, -1.0),
              (1.0, 1.0), (0.9, 1.0)]
    assert seen(s, points) == [True, True, True, True, False, False, True, False]


def test_a_sensor_against_a_wall_sees_away_from_it_only():
    s = one_sensor(position=(1.5, 0.0), heading=90.0, fov=360.0, reach=10.0, obstacles=[BLOCK])
    assert seen(s, [(1.5, -3.0), (5.0, 0.0), (1.5, 3.0), (-3.0, -0.5)]) == [
        True, True, False, True]


def rigid(points, angle, shift):
    c, s_ = math.cos(angle), math.sin(angle)
    p = np.asarray(points, dtype=float)
    return np.stack([c * p[..., 0] - s_ * p[..., 1], s_ * p[..., 0] + c * p[..., 1]], -1) + shift


def moved(s: Scenario, angle: float, shift) -> Scenario:
    def pt(p):
        x, y = rigid(np.asarray(p, dtype=float), angle, shift)
        return (float(x), float(y))

    observers = [dataclasses.replace(o, sensor=dataclasses.replace(
        o.sensor, position=pt(o.sensor.position),
        heading_deg=o.sensor.heading_deg + math.degrees(angle))) for o in s.observers]
    obstacles = [dataclasses.replace(o, polygon=tuple(pt(v) for v in o.polygon))
                 for o in s.obstacles]
    return dataclasses.replace(s, observers=tuple(observers), obstacles=tuple(obstacles))


BOUNDARY_CASES = [
    (dict(fov=90.0, reach=5.0), [(5.0, 0.0), (5.0 + 1e-6, 0.0), (3.0, 3.0), (3.0, 3.0 + 1e-6),
                                 (3.0, -3.0), (0.0, 0.0)]),
    (dict(fov=360.0, reach=10.0, obstacles=[BLOCK]),
     [(3.0, 0.0), (2.0, 2.0), (1.0, 0.5), (2.0, 0.5), (3.0, 1e-6), (3.0, -1e-6), (2.5, 1.25)]),
    (dict(position=(1.5, 6.0), heading=-90.0, fov=360.0, reach=20.0, obstacles=[U_SHAPE]),
     [(1.5, 1.0), (1.0, 2.0), (2.0, 1.0), (0.5, 2.0), (1.0, 1.0), (0.9, 1.0)]),
]


@pytest.mark.parametrize(("angle", "shift"), [(0.3, (0.0, 0.0)), (1.0, (250.0, -1e3)),
                                              (-2.5, (1e6, 3e5)), (math.pi / 2, (7.0, 7.0))])
def test_boundary_cases_survive_a_rigid_motion(angle, shift):
    """The bands make exact boundary cases (on the circle, on a cone edge, along a wall, at a
    corner) come out the same when the whole scene is rotated and translated and rounded."""
    for options, points in BOUNDARY_CASES:
        s = one_sensor(**options)
        assert seen(moved(s, angle, shift), rigid(points, angle, shift)) == seen(s, points)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(-np.pi, np.pi), st.floats(-1e4, 1e4))
def test_sensor_masks_are_invariant_under_rigid_motions(seed, angle, shift):
    s, points = random_world(seed)
    np.testing.assert_array_equal(
        visibility.masks(moved(s, angle, (shift, -0.5 * shift)), rigid(points, angle,
                                                                       (shift, -0.5 * shift))),
        visibility.masks(s, points))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_the_convex_and_the_general_occlusion_tests_agree_on_convex_obstacles(seed):
    """Two exact algorithms of one rule: half-plane clipping for convex obstacles, capsules
    and gaps for any polygon; here on convex ones, with segments that graze their corners."""
    rng = np.random.default_rng(seed)
    hull = shapely.MultiPoint(rng.uniform(-2, 2, (int(rng.integers(3, 9)), 2))).convex_hull
    polygon = np.asarray(hull.exterior.coords)[:-1]
    model = visibility.pack((), (Obstacle("o", tuple(map(tuple, polygon))),))
    corners = polygon[rng.integers(0, len(polygon), 50)]
    starts = rng.uniform(-4, 4, (100, 2))
    ends = np.concatenate([rng.uniform(-4, 4, (50, 2)),
                           starts[50:] + 2.0 * (corners - starts[50:])])  # through a corner
    lows, highs = np.empty(len(polygon)), np.empty(len(polygon))
    for i, (c, p) in enumerate(zip(starts, ends, strict=True)):
        d = p - c
        gaps = np.empty(model.obstacle_offsets.shape)
        occlusion.pose_gaps(c[0], c[1], model.obstacle_normals, model.obstacle_offsets,
                            model.obstacle_counts, gaps)
        convex = occlusion.convex_blocks(d[0], d[1], model.obstacle_normals, gaps, 0,
                                         len(polygon))
        general = occlusion.general_blocks(c[0], c[1], d[0], d[1], model.obstacle_polygons[0],
                                           len(polygon), model.obstacle_tolerances[0],
                                           lows, highs)
        assert convex == general
        if i < 50:  # a grazing segment may enter by a rounding error, which the band ignores
            assert convex == shapely.relate_pattern(shapely.LineString([c, p]), hull,
                                                    "T********")


# ----------------------------------------------------------------------------------------------
# Moving sensors and the masks' interface.

PATROL = Sensor((0.0, 0.0), 0.0, 60.0, 8.0, path=(
    Keyframe(0.0, (0.0, 0.0), 0.0), Keyframe(2.0, (0.0, 4.0), 170.0),
    Keyframe(4.0, (2.0, 4.0), -170.0)))


def test_a_moving_sensor_is_taken_at_each_points_time():
    s = scene([Observer("patrol", -1.0, sensor=PATROL)], [BLOCK])
    rng = np.random.default_rng(3)
    points = rng.uniform(-8, 8, (5, 30, 2))
    times = np.linspace(0.0, 5.0, 30)
    got = visibility.masks(s, points, times=times)
    for j, t in enumerate(times):
        # The pose by hand: linear in t, the heading along the shorter arc (170 -> -170 goes
        # through 180), held after the last keyframe.
        if t <= 2.0:
            c, heading = (0.0, 2.0 * t), 85.0 * t
        elif t <= 4.0:
            c, heading = (t - 2.0, 4.0), 170.0 + 10.0 * (t - 2.0)
        else:
            c, heading = (2.0, 4.0), 190.0
        expected = [sensor_sees(c, heading, 60.0, 8.0, s.obstacles, p) for p in points[:, j]]
        np.testing.assert_array_equal(got[0, :, j], expected)
    # Per-path times broadcast like the points: a (K, N) array gives the same masks.
    np.testing.assert_array_equal(
        visibility.masks(s, points, times=np.broadcast_to(times, (5, 30))), got)
    # Different times per path: each path's own poses.
    shifted = times[None] + np.arange(5)[:, None]
    per_path = visibility.masks(s, points, times=shifted)
    for k in range(5):
        np.testing.assert_array_equal(per_path[:, k],
                                      visibility.masks(s, points[k], times=shifted[k]))


def test_a_moving_sensor_needs_times_and_times_must_fit():
    s = scene([Observer("ally", 1.0, region=((0.0, 0.0), (1.0, 0.0), (1.0, 1.0))),
               Observer("patrol", -1.0, sensor=PATROL)])
    points = np.zeros((4, 30, 2))
    with pytest.raises(ValueError, match=r"observer 'patrol' moves \(sensor.path\): masks need "
                                         r"times, when each point is passed \[s\]"):
        visibility.masks(s, points)
    with pytest.raises(ValueError, match=r"times: shape \(29,\); expected \(N,\) or a shape "
                                         r"that broadcasts to the points' \(4, 30\)"):
        visibility.masks(s, points, times=np.zeros(29))
    with pytest.raises(ValueError, match="times: expected finite times"):
        visibility.masks(s, points, times=np.full(30, np.nan))
    assert visibility.masks(s, points, times=np.zeros(30)).shape == (2, 4, 30)


def test_masks_keep_the_observer_order_and_the_points_shape():
    ally = Observer("ally", 1.0, region=((0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0)))
    eye = Observer("eye", -1.0, sensor=Sensor((-1.0, 2.0), 0.0, 40.0, 20.0))
    s = scene([eye, ally], [BLOCK])
    points = np.array([[0.5, 0.5], [3.0, 2.0], [-5.0, 2.0]])
    got = visibility.masks(s, points)
    assert got.shape == (2, 3)
    assert got.tolist() == [[False, True, False], [True, True, False]]
    assert visibility.masks(s, np.zeros((2, 3, 7, 2))).shape == (2, 2, 3, 7)
    with pytest.raises(ValueError, match=r"points: shape \(3, 3\); expected \(\.\.\., N, 2\)"):
        visibility.masks(s, np.zeros((3, 3)))


def test_region_masks_agree_with_in_polygon_for_every_row():
    regions = [BOX, L_SHAPE, np.roll(L_SHAPE, 2, axis=0)[::-1]]
    observers = [Observer(f"r{i}", 1.0, region=tuple(map(tuple, r)))
                 for i, r in enumerate(regions)]
    points = np.random.default_rng(5).uniform(-5, 7, (4, 50, 2))
    got = visibility.masks(scene(observers), points)
    for i, r in enumerate(regions):
        np.testing.assert_array_equal(got[i], visibility.in_polygon(points, r))


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_moving_sensor_masks_match_the_pointwise_definition(seed):
    """Random worlds again, each sensor on a random patrol: the pose of every step decides."""
    s, points = random_world(seed)
    rng = np.random.default_rng(seed)
    observers = []
    for o in s.observers:
        frames = [Keyframe(0.0, o.sensor.position, o.sensor.heading_deg)]
        for t in (1.5, 4.0):
            frames.append(Keyframe(t, tuple(float(x) for x in rng.uniform(-10, 10, 2)),
                                   float(rng.uniform(-400, 400))))
        observers.append(dataclasses.replace(o, sensor=dataclasses.replace(o.sensor,
                                                                           path=tuple(frames))))
    s = dataclasses.replace(s, observers=tuple(observers))
    times = np.linspace(0.0, 5.0, points.shape[1])
    got = visibility.masks(s, points, times=times)
    for row, o in enumerate(s.observers):
        positions, headings = o.sensor.poses(times)
        for j in range(points.shape[1]):
            expected = [sensor_sees(positions[j], math.degrees(headings[j]), o.sensor.fov_deg,
                                    o.sensor.range, s.obstacles, p) for p in points[:, j]]
            np.testing.assert_array_equal(got[row, :, j], expected)


def test_a_sensor_passing_through_an_obstacle_sees_nothing_meanwhile():
    """Only a moving sensor can be inside an obstacle (the file refuses a static one there):
    every sight line then starts inside it."""
    through = Sensor((-1.0, 0.5), 0.0, 360.0, 10.0, path=(
        Keyframe(0.0, (-1.0, 0.5), 0.0), Keyframe(2.0, (4.0, 0.5), 0.0)))
    s = scene([Observer("walker", 1.0, sensor=through)], [BLOCK])
    points = np.array([[[-3.0, 0.5], [-2.0, 3.0], [1.5, 0.5]]])
    # t = 0.8: at (1, 0.5), on the block's face; t = 1: at (1.5, 0.5), inside it.
    assert visibility.masks(s, points, times=np.full(3, 1.0)).tolist() == [[[False] * 3]]
    assert visibility.masks(s, points, times=np.full(3, 0.8)).tolist() == [[[True, True,
                                                                              False]]]
