"""``quaternion_from_matrix`` (companion/protocol/bearing_codec.py), Shepperd's method.

The camera simulators and the detector write ``q_ned_camera`` with it, and no unit test read it
before the mutation run of 2026-12-16 (96 of its mutants survived: only the branch of a
positive trace was reached). Expected values here come from the axis-angle form, not from the
code: a rotation by theta about the unit axis a is the matrix of Rodrigues' formula

    R = I + sin(theta) K + (1 - cos(theta)) K^2,     K = [a]x (the cross-product matrix),

and the quaternion (cos(theta/2), sin(theta/2) a), whose w >= 0 for theta in [0, pi].
Each of Shepperd's four branches is taken by rotations whose largest term is w, x, y or z
(a large angle about an axis close to x, y or z); the near-half-turn cases are where a wrong
branch loses the digits (dividing by a small component), so the tolerance is 1e-12.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from companion.core.types import FloatArray
from companion.protocol.bearing_codec import quaternion_from_matrix


def rodrigues(axis: tuple[float, float, float], theta: float) -> FloatArray:
    a = np.asarray(axis, dtype=np.float64)
    a /= np.linalg.norm(a)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    r: FloatArray = np.eye(3) + math.sin(theta) * k + (1.0 - math.cos(theta)) * (k @ k)
    return r


def axis_angle_quaternion(axis: tuple[float, float, float], theta: float) -> FloatArray:
    a = np.asarray(axis, dtype=np.float64)
    a /= np.linalg.norm(a)
    return np.concatenate([[math.cos(theta / 2)], math.sin(theta / 2) * a])


# Axes close to x, y, z (each sign of the major component, small others of mixed signs, so
# every off-diagonal term is non-zero and no two sums or differences coincide), and a generic one.
MAJOR = [(1.0, 0.21, -0.13), (-1.0, 0.17, 0.29), (0.23, 1.0, -0.31), (-0.19, -1.0, 0.11),
         (0.27, -0.14, 1.0), (-0.33, 0.22, -1.0), (0.6, -0.5, 0.7)]
ANGLES_DEG = [10.0, 80.0, 120.0, 150.0, 175.0, 179.9, 180.0]
# The nearly degenerate half turns: one minor component 1e-7 of the major, where dividing
# by the wrong (small) component loses about half the digits.
NEAR_DEGENERATE = [(1.0, 1e-7, 2e-7), (3e-7, 1.0, -1e-7), (-2e-7, 1e-7, 1.0),
                   (1.0, 1.0, 1e-7), (1e-7, 1.0, 1.0), (1.0, 1e-7, 1.0)]


@pytest.mark.parametrize(("axis", "angle_deg"), list(itertools.product(MAJOR, ANGLES_DEG)))
def test_quaternion_of_a_rotation_is_its_axis_angle_form(
    axis: tuple[float, float, float], angle_deg: float
) -> None:
    theta = math.radians(angle_deg)

    got = quaternion_from_matrix(rodrigues(axis, theta))

    assert got.dtype == np.float64 and got.shape == (4,)
    assert got == pytest.approx(axis_angle_quaternion(axis, theta), abs=1e-12)


@pytest.mark.parametrize("axis", NEAR_DEGENERATE)
@pytest.mark.parametrize("angle_deg", [179.0, 180.0])
def test_near_half_turns_keep_their_digits(axis: tuple[float, float, float],
                                           angle_deg: float) -> None:
    theta = math.radians(angle_deg)

    got = quaternion_from_matrix(rodrigues(axis, theta))

    assert got == pytest.approx(axis_angle_quaternion(axis, theta), abs=1e-12)


def test_identity_and_the_w_sign() -> None:
    assert quaternion_from_matrix(np.eye(3)).tolist() == [1.0, 0.0, 0.0, 0.0]
    # 150 deg about -x: Shepperd's x-branch finds x > 0, w < 0; the result is flipped to w > 0.
    q = quaternion_from_matrix(rodrigues((-1.0, 0.0, 0.0), math.radians(150.0)))
    assert q == pytest.approx([math.cos(math.radians(75)), -math.sin(math.radians(75)), 0, 0],
                              abs=1e-12)


def test_a_matrix_off_orthonormal_gives_a_unit_quaternion() -> None:
    r = rodrigues((0.3, -0.4, 0.5), math.radians(100.0))
    for scale in (0.98, 1.03):
        for m in (scale * r, scale * rodrigues((1.0, 0.1, 0.2), math.radians(170.0))):
            q = quaternion_from_matrix(m)
            assert float(np.linalg.norm(q)) == pytest.approx(1.0, abs=1e-12)
    assert quaternion_from_matrix(1.03 * r) == pytest.approx(
        axis_angle_quaternion((0.3, -0.4, 0.5), math.radians(100.0)), abs=0.02)


def test_a_float32_matrix_is_read_in_double() -> None:
    """A float32 rotation gives the quaternion of the same numbers in double precision."""
    for axis, angle_deg in [((0.2, 0.3, 0.9), 40.0), ((1.0, 0.3, 0.2), 170.0),
                            ((0.2, 1.0, 0.3), 170.0), ((0.2, 0.3, 1.0), 170.0)]:
        r32 = rodrigues(axis, math.radians(angle_deg)).astype(np.float32)

        got = quaternion_from_matrix(r32)  # type: ignore[arg-type]

        assert got.dtype == np.float64
        np.testing.assert_array_equal(got, quaternion_from_matrix(r32.astype(np.float64)))
