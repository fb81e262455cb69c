"""companion/core/measurement.py at its edges (found by a mutation run, docs/testing.md): a
batch of cameras with one FOV each (the batched engine's shape), the cone's edge counted as
inside (the docstring's angle <= phi/2), the mean of one bearing or of a sum of norm one,
and the tangent basis over a batch of bearings. Expected values by hand."""

from __future__ import annotations

import math

import numpy as np

from companion.core.measurement import in_cone, mean_bearing, tangent_basis


def _at_deg(angle_deg: float) -> list[float]:
    """A unit bearing in the x-y plane at ``angle_deg`` off the x axis."""
    a = math.radians(angle_deg)
    return [math.cos(a), math.sin(a), 0.0]


def test_in_cone_takes_one_fov_per_camera_of_a_batch() -> None:
    # Four cameras (a 2 x 2 batch), all looking along +x, each seeing the same two bearings,
    # 30 and 50 deg off the axis; full FOVs 50, 80, 120 and 70 deg (half 25, 40, 60, 35).
    fov = np.radians([[50.0, 80.0], [120.0, 70.0]])
    bearings = np.broadcast_to(np.array([_at_deg(30.0), _at_deg(50.0)]), (2, 2, 2, 3))
    axis = np.broadcast_to(np.array([1.0, 0.0, 0.0]), (2, 2, 3))
    got = in_cone(bearings, axis, fov)
    want = [[[False, False], [True, False]], [[True, True], [True, False]]]
    np.testing.assert_array_equal(got, want)
    # A 1-D batch of two cameras (the batched engine's episodes).
    got1 = in_cone(bearings[0], axis[0], fov[0])
    np.testing.assert_array_equal(got1, want[0])


def test_in_cone_counts_the_edge_as_inside() -> None:
    # cos_half = 0.5 (a 120 deg cone): a bearing at exactly 60 deg has dot product 0.5.
    edge = np.array([[0.5, math.sqrt(0.75)]])
    assert bool(in_cone(edge, np.array([1.0, 0.0]), 0.0, cos_half=0.5)[0])
    # A cone of zero width still holds the bearing along its axis (cos 0 = 1, dot 1).
    assert bool(in_cone(np.array([[0.0, 0.0, 1.0]]), np.array([0.0, 0.0, 1.0]), 0.0)[0])


def test_mean_bearing_of_one_bearing_is_itself() -> None:
    np.testing.assert_array_equal(mean_bearing(np.array([[0.0, 1.0, 0.0]])), [0.0, 1.0, 0.0])


def test_mean_bearing_of_two_at_120_deg_is_their_bisector() -> None:
    # The sum of two unit vectors 120 deg apart has norm 2 cos 60 = 1: still a direction.
    got = mean_bearing(np.array([_at_deg(0.0), _at_deg(120.0)]))
    np.testing.assert_allclose(got, _at_deg(60.0), atol=1e-12)


def test_tangent_basis_over_a_batch_of_planar_bearings() -> None:
    u = np.array([[1.0, 0.0], [0.6, 0.8], [0.0, -1.0]])
    got = tangent_basis(u)
    assert got.shape == (3, 1, 2)
    # Each row's basis is u turned by +90 deg: (-u_y, u_x).
    np.testing.assert_array_equal(got[:, 0, :], [[-0.0, 1.0], [-0.8, 0.6], [1.0, 0.0]])


def test_tangent_basis_over_a_batch_of_spatial_bearings() -> None:
    u = np.array([[1.0, 0.0, 0.0], [0.0, 0.6, 0.8], [0.0, 0.0, -1.0]])
    got = tangent_basis(u)
    assert got.shape == (3, 2, 3)
    for i in range(3):
        rows = got[i]
        # Two orthonormal rows, both orthogonal to u[i].
        np.testing.assert_allclose(rows @ rows.T, np.eye(2), atol=1e-12)
        np.testing.assert_allclose(rows @ u[i], [0.0, 0.0], atol=1e-12)
