"""The visible set for drawing: the region, or the occluded cone, against the masks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from test_visibility import BLOCK, U_SHAPE, one_sensor, random_world

from dubious_sim.observers import visibility
from dubious_sim.observers.visible_set import CHORD_ERROR, visible_set
from dubious_sim.world import scenario_file
from dubious_sim.world.scenario import Keyframe, Sensor


def agrees_with_masks(s, observer_index: int, *, t: float = 0.0, samples: int = 4000,
                      seed: int = 0) -> int:
    """Sample E; away from the shape's boundary (arcs are chords), the shape and the masks
    must say the same. Returns how many samples were compared."""
    rng = np.random.default_rng(seed)
    xmin, ymin, xmax, ymax = s.bounds
    points = rng.uniform([xmin, ymin], [xmax, ymax], (samples, 2))
    shape = visible_set(s.observers[observer_index], s, t=t)
    times = np.full(samples, t) if s.moving_observers else None
    seen = visibility.masks(s, points, times=times)[observer_index]
    if shape.is_empty:
        assert not seen.any()
        return samples
    inside = shapely.contains_xy(shape, points[:, 0], points[:, 1])
    clear = shapely.distance(shape.boundary, shapely.points(points)) > 2 * CHORD_ERROR
    np.testing.assert_array_equal(inside[clear], seen[clear])
    assert clear.mean() > 0.95
    return int(clear.sum())


def test_a_region_observer_sees_its_region():
    s = scenario_file.load("fig4-decoy")
    for o in s.observers:
        assert visible_set(o, s).equals(shapely.Polygon(o.region))
    agrees_with_masks(s, 0)
    agrees_with_masks(s, 1)


def test_an_open_cone_is_a_sector_with_fine_arcs():
    s = one_sensor(position=(0.0, 0.0), heading=30.0, fov=100.0, reach=20.0)
    shape = visible_set(s.observers[0], s)
    exact = 0.5 * 20.0**2 * math.radians(100.0)
    assert shape.area == pytest.approx(exact, rel=1e-4)
    # Every vertex on the arc lies on the circle, and the chords stay within 1 mm of it.
    ring = np.array(shape.exterior.coords)
    on_arc = np.hypot(*ring.T) > 1.0
    assert np.allclose(np.hypot(*ring[on_arc].T), 20.0)
    both = on_arc[:-1] & on_arc[1:]  # chords between two arc vertices
    steps = np.hypot(*np.diff(ring, axis=0).T)[both]
    assert 50 < both.sum() < 2000
    assert np.max(20.0 - np.sqrt(20.0**2 - (steps / 2) ** 2)) <= CHORD_ERROR
    agrees_with_masks(s, 0)


def test_obstacles_cut_holes_and_parts_out_of_the_cone():
    s = one_sensor(position=(0.0, 0.5), heading=0.0, fov=360.0, reach=30.0,
                   obstacles=[BLOCK, dataclasses.replace(U_SHAPE, polygon=tuple(
                       (x + 5.0, y - 8.0) for x, y in U_SHAPE.polygon))])
    shape = visible_set(s.observers[0], s)
    assert shape.area < shapely.box(*s.bounds).area
    assert not shape.contains(shapely.Point(3.0, 0.5))  # behind the block
    assert shape.contains(shapely.Point(-3.0, 0.5))
    agrees_with_masks(s, 0)


def test_a_sensor_against_a_wall_sees_half_the_plane():
    s = one_sensor(position=(1.5, 0.0), heading=90.0, fov=360.0, reach=5.0, obstacles=[BLOCK])
    shape = visible_set(s.observers[0], s)
    assert shape.area == pytest.approx(0.5 * math.pi * 25.0 + 0.25 + 2 * (
        0.5 * 1.0 * 0.5), rel=0.15)  # below the wall's line, and slivers beside the block
    agrees_with_masks(s, 0)


def test_a_see_through_obstacle_cuts_nothing():
    glass = dataclasses.replace(BLOCK, blocks_view=False)
    s = one_sensor(position=(0.0, 0.5), heading=0.0, fov=90.0, reach=6.0, obstacles=[glass])
    assert visible_set(s.observers[0], s).area == pytest.approx(
        visible_set(one_sensor(position=(0.0, 0.5), heading=0.0, fov=90.0, reach=6.0)
                    .observers[0], s).area)


def test_a_range_beyond_the_map_is_clipped_to_it():
    s = one_sensor(position=(0.0, 0.0), heading=0.0, fov=360.0, reach=1e6)
    assert visible_set(s.observers[0], s).equals(shapely.box(*s.bounds))


def test_a_moving_sensor_is_drawn_at_the_pose_of_its_time():
    patrol = Sensor((0.0, 0.0), 0.0, 60.0, 8.0, path=(Keyframe(0.0, (0.0, 0.0), 0.0),
                                                      Keyframe(2.0, (0.0, 4.0), 180.0)))
    s = one_sensor(obstacles=[BLOCK])
    s = dataclasses.replace(s, observers=(dataclasses.replace(s.observers[0], sensor=patrol),))
    for t in (0.0, 1.0, 3.0):
        agrees_with_masks(s, 0, t=t)
    assert visible_set(s.observers[0], s, t=3.0).contains(shapely.Point(-3.0, 4.0))
    assert not visible_set(s.observers[0], s, t=0.0).contains(shapely.Point(-3.0, 4.0))


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_the_occluded_cone_agrees_with_the_masks_in_random_worlds(seed):
    s, _ = random_world(seed)
    s = dataclasses.replace(s, bounds=(-16.0, -16.0, 16.0, 16.0))
    for i in range(len(s.observers)):
        agrees_with_masks(s, i, samples=1500, seed=seed)
