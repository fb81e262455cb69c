"""The measurement model shared by the camera simulator and the tracker, on hand values.

bearings_from (eq. (bearingdef)), the camera cone, the mean bearing, the tangent basis, and
the angular noise with its covariance (checked against samples, not against its formula).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.measurement import (
    add_angular_noise,
    angular_noise_cov,
    bearings_from,
    in_cone,
    mean_bearing,
    tangent_basis,
)


def test_bearings_from_are_unit_rows_toward_each_landmark() -> None:
    got = bearings_from(np.array([1, 2, 3]), np.array([[1, 2, 8], [4, 6, 3]]))
    np.testing.assert_array_equal(got, [[0.0, 0.0, 1.0], [0.6, 0.8, 0.0]])
    planar = bearings_from(np.array([0.0, 0.0]), np.array([[0.0, -2.0]]))
    np.testing.assert_array_equal(planar, [[0.0, -1.0]])


def test_bearings_from_a_landmark_at_the_position_is_a_zero_row() -> None:
    got = bearings_from(np.array([1.0, 1.0, 1.0]),
                        np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 3.0], [1.0, 1.0, 1.0 + 1e-12]]))
    np.testing.assert_array_equal(got, [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    near = bearings_from(np.zeros(3), np.array([[0.0, 0.0, 2e-9], [0.0, 5.0, 0.0]]))
    np.testing.assert_allclose(near, [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])


def test_in_cone_includes_the_edge_and_never_a_zero_row() -> None:
    axis = np.array([0.0, 0.0, 1.0])
    half = math.radians(45.0)
    rows = np.array([[0.0, math.sin(half * 0.999), math.cos(half * 0.999)],
                     [0.0, math.sin(half * 1.001), math.cos(half * 1.001)],
                     [0.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    assert in_cone(rows, axis, 2 * half).tolist() == [True, False, False, False]
    edge = np.array([[math.sqrt(0.5), 0.0, math.sqrt(0.5)]])
    assert in_cone(edge, axis, math.radians(90.0) + 1e-12).tolist() == [True]


def test_mean_bearing_is_the_normalised_sum_or_zero() -> None:
    np.testing.assert_allclose(mean_bearing(np.array([[1.0, 0.0], [0.0, 1.0]])),
                               [math.sqrt(0.5), math.sqrt(0.5)])
    np.testing.assert_array_equal(mean_bearing(np.array([[1.0, 0.0], [-1.0, 0.0]])), [0.0, 0.0])
    np.testing.assert_array_equal(mean_bearing(np.array([[0, 3], [0, 1]])), [0.0, 1.0])


@pytest.mark.parametrize("u", [[0.0, 0.0, 1.0], [0.95, 0.0, math.sqrt(1 - 0.95**2)],
                               [-0.3, 0.4, math.sqrt(0.75)], [1.0, 0.0, 0.0], [0.6, 0.8]])
def test_tangent_basis_is_orthonormal_and_orthogonal_to_u(u: list[float]) -> None:
    v = np.array(u)
    basis = tangent_basis(v)
    assert basis.shape == (len(u) - 1, len(u))
    np.testing.assert_allclose(basis @ basis.T, np.eye(len(u) - 1), atol=1e-12)
    np.testing.assert_allclose(basis @ v, 0.0, atol=1e-12)


def test_angular_noise_is_tangent_with_sigma_per_axis_and_its_covariance() -> None:
    rng = np.random.default_rng(11)
    u = np.array([0.48, 0.6, 0.64])
    sigma = 0.01
    draws = add_angular_noise(np.tile(u, (40_000, 1)), sigma, rng)
    np.testing.assert_allclose(np.linalg.norm(draws, axis=1), 1.0, atol=1e-12)
    basis = tangent_basis(u)
    tangential = (draws - u) @ basis.T
    np.testing.assert_allclose(tangential.std(axis=0), sigma, rtol=0.02)
    assert abs(float(np.mean(draws @ u)) - (1 - sigma**2)) < 2e-5  # a rotation: cos ~ 1 - s^2
    np.testing.assert_allclose(np.cov((draws - u).T), angular_noise_cov(u, sigma), atol=3e-6)
    np.testing.assert_allclose(angular_noise_cov(u, sigma),
                               sigma**2 * (np.eye(3) - np.outer(u, u)), atol=1e-18)


def test_angular_noise_moves_each_row_by_its_own_draw() -> None:
    rng = np.random.default_rng(3)
    u = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    out = add_angular_noise(u, 0.05, rng)
    assert np.all(np.abs(np.einsum("ij,ij->i", out, u) - 1.0) < 0.02)
    assert np.linalg.norm(out[0] - u[0]) > 1e-4 and np.linalg.norm(out[1] - u[1]) > 1e-4


def test_angular_noise_of_zero_sigma_or_no_rows_is_a_copy() -> None:
    rng = np.random.default_rng(0)
    u = np.array([[0.0, 0.0, 1.0]])
    for got in (add_angular_noise(u, 0.0, rng), add_angular_noise(u, -1.0, rng)):
        np.testing.assert_array_equal(got, u)
        assert got is not u
    assert add_angular_noise(np.zeros((0, 3)), 0.1, rng).shape == (0, 3)
    one = add_angular_noise(u, 0.01, rng)
    assert not np.array_equal(one, u)  # a single row is perturbed too


def test_measurement_functions_compute_in_double_precision() -> None:
    u32 = np.array([[0.48, 0.6, 0.64]], dtype=np.float32)
    assert angular_noise_cov(u32[0], 0.01).dtype == np.float64
    assert add_angular_noise(u32, 0.01, np.random.default_rng(1)).dtype == np.float64
    got = bearings_from(np.array([0.1, 0.2, 0.3], dtype=np.float32), np.array([[1.0, 2.0, 3.0]]))
    want = bearings_from(np.array([0.1, 0.2, 0.3], dtype=np.float32).astype(np.float64),
                         np.array([[1.0, 2.0, 3.0]]))
    np.testing.assert_array_equal(got, want)


def test_angular_noise_is_the_documented_draw_projected_and_renormalised() -> None:
    """P(u) n of one isotropic N(0, sigma^2 I) draw n per row (in the generator's order),
    added and renormalised: the docstring's model, draw for draw."""
    u = np.array([[0.0, 0.0, 1.0], [0.48, 0.6, 0.64], [0.6, 0.8, 0.0]])
    got = add_angular_noise(u, 0.2, np.random.default_rng(5))
    n = np.random.default_rng(5).normal(0.0, 0.2, size=u.shape)
    want = []
    for row, draw in zip(u, n, strict=True):
        w = row + (np.eye(3) - np.outer(row, row)) @ draw
        want.append(w / np.linalg.norm(w))
    np.testing.assert_allclose(got, np.array(want), atol=1e-15)


def test_angular_noise_of_zero_sigma_draws_nothing_and_stays_double() -> None:
    rng = np.random.default_rng(9)
    u32 = np.array([[0.0, 0.0, 1.0]], dtype=np.float32)
    assert add_angular_noise(u32, 0.0, rng).dtype == np.float64
    assert rng.random() == np.random.default_rng(9).random()


def test_angular_noise_cov_is_computed_in_double_precision() -> None:
    u32 = np.array([0.48, 0.6, 0.64], dtype=np.float32)
    np.testing.assert_array_equal(angular_noise_cov(u32, 0.01),
                                  angular_noise_cov(u32.astype(np.float64), 0.01))


def test_bearings_from_slow_path_keeps_rows_under_a_metre() -> None:
    got = bearings_from(np.zeros(3), np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.5]]))
    np.testing.assert_array_equal(got, [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


@pytest.mark.parametrize("u", [[0.0, 1.0, 0.0], [math.sqrt(0.5), math.sqrt(0.5), 0.0],
                               [math.sqrt(0.5), 0.0, math.sqrt(0.5)]])
def test_tangent_basis_is_finite_where_a_fixed_helper_would_be_parallel(u: list[float]) -> None:
    basis = tangent_basis(np.array(u))
    assert np.all(np.isfinite(basis))
    np.testing.assert_allclose(basis @ basis.T, np.eye(2), atol=1e-12)


def test_mean_bearing_of_one_bearing_and_of_none_in_double() -> None:
    one = np.array([[0.6, 0.8]], dtype=np.float32)
    got = mean_bearing(one)
    assert got.dtype == np.float64 and got.shape == (2,)
    np.testing.assert_allclose(got, [0.6, 0.8], atol=1e-7)
    undefined = mean_bearing(np.array([[1.0, 0.0], [-1.0, 0.0]]))
    assert undefined.shape == (2,) and undefined.dtype == np.float64
