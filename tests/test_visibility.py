"""Closed point-in-polygon tests, against shapely (SPEC 1: the boundary is visible)."""

from __future__ import annotations

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from dubious_sim.observers import visibility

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
