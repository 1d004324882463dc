"""B-spline curves in the straight line's frame (planning/curves.py)."""

from __future__ import annotations

import numpy as np
import pytest

from dubious_sim.planning import curves
from dubious_sim.world.polylines import distance_to_polyline

BOUNDS = (-8.0, -6.0, 8.0, 6.0)
S, G = np.array([-6.0, 0.0]), np.array([4.0, -4.0])


@pytest.mark.parametrize("n_control", [4, 8, 14, 26])
def test_basis_is_a_partition_of_unity_clamped_at_both_ends(n_control):
    b = curves.basis(n_control, 101)
    np.testing.assert_allclose(b.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(b >= -1e-15)
    assert b[0, 0] == 1.0 and b[-1, -1] == 1.0
    assert not b.flags.writeable


def test_curves_start_at_s_end_at_g_and_stay_inside_e():
    f = curves.frame(S, G, BOUNDS)
    rng = np.random.default_rng(0)
    coordinates = rng.normal(0, 2.0, (20, 6, 2))  # far outside E, clipped
    dense = curves.curves(f, coordinates, 200)
    assert np.array_equal(dense[:, 0], np.broadcast_to(S, (20, 2)))
    assert np.array_equal(dense[:, -1], np.broadcast_to(G, (20, 2)))
    assert np.all(dense >= np.array(BOUNDS[:2]) - 1e-12)
    assert np.all(dense <= np.array(BOUNDS[2:]) + 1e-12)


def test_the_frame_makes_coordinates_rotation_and_translation_free():
    """The same coordinates give the same curve, moved, in a moved scenario."""
    coordinates = np.random.default_rng(1).normal(0, 0.1, (3, 6, 2)) + np.array([0.5, 0.0])
    rotation = np.array([[0.0, -1.0], [1.0, 0.0]])
    shift = np.array([3.0, -2.0])
    big = (-100.0, -100.0, 100.0, 100.0)
    a = curves.curves(curves.frame(S, G, big), coordinates, 50)
    b = curves.curves(curves.frame(rotation @ S + shift, rotation @ G + shift, big),
                      coordinates, 50)
    np.testing.assert_allclose(b, a @ rotation.T + shift, atol=1e-12)


def test_fit_recovers_a_curve_and_refine_keeps_it():
    f = curves.frame(S, G, BOUNDS)
    coordinates = np.array([[0.2, 0.1], [0.4, 0.3], [0.6, 0.2], [0.8, -0.1]])
    dense = curves.curves(f, coordinates[None], 400)[0]
    finer = curves.refine(f, coordinates, 12)
    # Uniform knots of 12 interior points do not contain those of 4: close, not exact.
    np.testing.assert_allclose(curves.curves(f, finer[None], 400)[0], dense, atol=5e-3)
    exact = curves.refine(f, coordinates, 4)
    np.testing.assert_allclose(exact, coordinates, atol=1e-9)
    # A fit by arc length is close in shape (not at equal parameters), closer with more points.
    for n, bound in ((4, 0.2), (12, 0.01)):
        fitted = curves.curves(f, curves.fit(f, dense, n)[None], 400)[0]
        assert distance_to_polyline(fitted, dense).max() < bound
        assert distance_to_polyline(dense, fitted).max() < bound
    straight = curves.fit(f, np.linspace(S, G, 40), 6)
    np.testing.assert_allclose(straight[:, 1], 0.0, atol=1e-12)
