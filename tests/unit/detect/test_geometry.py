"""Pure geometry of homing detect: undistortion, marker centre, ray, sigma, rotations.

Expected values come from independent computations: OpenCV's projectPoints (pinhole and
fisheye forward models), the renderer's own forward distortion formula, hand-derived
frame conventions, and the projection of a known 3-D square.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from companion.detect.geometry import (
    Calibration,
    diagonal_centre,
    marker_ray,
    q_ned_camera_from_gimbal,
    quat_from_euler,
    quat_from_matrix,
    quat_multiply,
    ray_from_normalized,
    slerp,
    square_fit_residual,
    undistort_normalized,
)
from companion.protocol.bearing_codec import quaternion_matrix
from companion.protocol.mavlink_events import pitch_yaw_to_quaternion
from sim.camera.render import distort_normalized

K = np.array([[410.0, 0.0, 322.5], [0.0, 405.0, 238.0], [0.0, 0.0, 1.0]])
DIST = np.array([-0.28, 0.09, 0.0012, -0.0008, -0.012])
FISH = np.array([0.05, -0.01, 0.004, -0.001])


def pinhole(dist: np.ndarray = DIST) -> Calibration:
    return Calibration("pinhole", 640, 480, K, dist)


def grid_points(n: int = 200, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-0.7, 0.7, n), rng.uniform(-0.55, 0.55, n), np.ones(n)])


def test_undistort_inverts_opencv_projection_pinhole() -> None:
    pts = grid_points()
    px, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, DIST)
    norm = undistort_normalized(px.reshape(-1, 2), pinhole())
    assert np.abs(norm - pts[:, :2]).max() < 1e-7


def test_undistort_inverts_the_renderers_independent_forward_model() -> None:
    xy = grid_points(seed=1)[:, :2]
    d = distort_normalized(xy, DIST)
    px = np.column_stack([K[0, 0] * d[:, 0] + K[0, 2], K[1, 1] * d[:, 1] + K[1, 2]])
    assert np.abs(undistort_normalized(px, pinhole()) - xy).max() < 1e-7


def test_undistort_inverts_opencv_projection_fisheye() -> None:
    pts = grid_points(seed=2).reshape(-1, 1, 3)
    px, _ = cv2.fisheye.projectPoints(pts, np.zeros(3), np.zeros(3), K, FISH)
    norm = undistort_normalized(px.reshape(-1, 2), Calibration("fisheye", 640, 480, K, FISH))
    assert np.abs(norm - pts.reshape(-1, 3)[:, :2]).max() < 1e-6


def projected_square(tilt_deg: float, centre: np.ndarray, size: float = 1.0) -> np.ndarray:
    """Corners (TL, TR, BR, BL) of a square tilted about its x axis, normalised image."""
    t = math.radians(tilt_deg)
    u = np.array([1.0, 0.0, 0.0])
    v = np.array([0.0, math.cos(t), math.sin(t)])
    h = size / 2
    corners = np.array([centre - h * u - h * v, centre + h * u - h * v,
                        centre + h * u + h * v, centre - h * u + h * v])
    return corners[:, :2] / corners[:, 2:3]


def test_diagonal_centre_is_the_image_of_the_centre_and_the_corner_mean_is_not() -> None:
    centre = np.array([0.8, -0.4, 4.0])
    quad = projected_square(60.0, centre, 2.0)
    truth = centre[:2] / centre[2]
    diag_err = np.linalg.norm(diagonal_centre(quad) - truth)
    mean_err = np.linalg.norm(quad.mean(axis=0) - truth)
    assert diag_err < 1e-12
    assert mean_err > 1e-3  # about 1 px at f = 400: the bias the diagonals avoid


def test_diagonal_centre_refuses_a_degenerate_quadrilateral() -> None:
    with pytest.raises(ValueError):
        diagonal_centre(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]))
    with pytest.raises(ValueError):  # a bow tie: the diagonals cross outside
        diagonal_centre(np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]))


def test_marker_ray_through_a_distorted_image_is_the_true_direction() -> None:
    centre = np.array([-1.5, 0.9, 6.0])
    t = math.radians(40.0)
    u, v = np.array([1.0, 0.0, 0.0]), np.array([0.0, math.cos(t), math.sin(t)])
    corners = np.array([centre - 0.6 * u - 0.6 * v, centre + 0.6 * u - 0.6 * v,
                        centre + 0.6 * u + 0.6 * v, centre - 0.6 * u + 0.6 * v])
    px, _ = cv2.projectPoints(corners, np.zeros(3), np.zeros(3), K, DIST)
    mr = marker_ray(px.reshape(4, 2), pinhole())
    assert np.linalg.norm(mr.ray_cam - centre / np.linalg.norm(centre)) < 1e-8
    assert mr.corner_sigma_px == pytest.approx(0.1)  # exact corners: the floor


def test_square_fit_sigma_tracks_the_corner_noise() -> None:
    rng = np.random.default_rng(5)
    calib = pinhole(np.zeros(5))
    estimates = []
    for _ in range(400):
        c = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(5, 9)])
        quad = projected_square(rng.uniform(0, 60), c, 1.5)
        px = quad * K[0, 0] + K[:2, 2] + rng.normal(0.0, 0.5, (4, 2))
        estimates.append(marker_ray(px, calib, min_corner_sigma_px=1e-6).corner_sigma_px)
    rms = math.sqrt(float(np.mean(np.square(estimates))))
    assert 0.35 < rms < 0.7  # 0.5 px of corner noise, estimated from 2 dof per marker


def test_square_fit_residual_is_zero_for_a_square_and_not_for_a_kite() -> None:
    quad = projected_square(30.0, np.array([0.2, 0.1, 5.0]))
    assert square_fit_residual(quad) < 1e-9
    kite = quad.copy()
    kite[1] += [0.02, 0.0]
    assert square_fit_residual(kite) > 1e-3


def test_ray_from_normalized_is_unit_along_x_over_z() -> None:
    r = ray_from_normalized(np.array([0.5, -0.25]))
    assert np.linalg.norm(r) == pytest.approx(1.0)
    assert r[0] / r[2] == pytest.approx(0.5) and r[1] / r[2] == pytest.approx(-0.25)


def test_gimbal_level_north_maps_optical_axes_to_east_down_north() -> None:
    r = quaternion_matrix(q_ned_camera_from_gimbal(np.array([1.0, 0.0, 0.0, 0.0])))
    assert np.allclose(r @ [1, 0, 0], [0, 1, 0])  # image right = east
    assert np.allclose(r @ [0, 1, 0], [0, 0, 1])  # image down = down
    assert np.allclose(r @ [0, 0, 1], [1, 0, 0])  # optical axis = north


def test_gimbal_pitched_down_looking_east_sees_down() -> None:
    q = np.asarray(pitch_yaw_to_quaternion(math.radians(-90.0), math.radians(90.0)))
    r = quaternion_matrix(q_ned_camera_from_gimbal(q))
    assert np.allclose(r @ [0, 0, 1], [0, 0, 1], atol=1e-12)  # axis straight down
    assert np.allclose(r @ [1, 0, 0], [-1, 0, 0], atol=1e-12)  # right = south (facing east)


def test_quaternion_helpers_agree_with_the_codec_matrix() -> None:
    a = quat_from_euler(0.3, -0.7, 2.1)
    b = quat_from_euler(-1.1, 0.2, -0.4)
    assert np.allclose(quaternion_matrix(quat_multiply(a, b)),
                       quaternion_matrix(a) @ quaternion_matrix(b))
    assert np.allclose(quaternion_matrix(quat_from_matrix(quaternion_matrix(a))),
                       quaternion_matrix(a))
    # MAVLink's pitch-yaw quaternion is the ZYX Euler one with roll 0.
    assert np.allclose(quat_from_euler(0.0, -0.5, 1.2), pitch_yaw_to_quaternion(-0.5, 1.2))


def test_slerp_ends_and_middle() -> None:
    a = quat_from_euler(0.0, 0.0, 0.0)
    b = quat_from_euler(0.0, 0.0, 1.0)
    assert np.allclose(slerp(a, b, 0.0), a) and np.allclose(slerp(a, b, 1.0), b)
    assert np.allclose(slerp(a, b, 0.5), quat_from_euler(0.0, 0.0, 0.5))
    assert np.allclose(slerp(a, -b, 0.5), quat_from_euler(0.0, 0.0, 0.5))  # shortest way


@pytest.mark.parametrize(("model", "dist", "problem"), [
    ("pinhole", np.zeros(3), "coefficients"),
    ("fisheye", np.zeros(5), "4 coefficients"),
    ("pinhole", np.array([np.nan, 0, 0, 0]), "finite"),
])
def test_calibration_check_names_the_problem(model: str, dist: np.ndarray, problem: str) -> None:
    c = Calibration(model, 640, 480, K, dist)  # type: ignore[arg-type]
    msg = c.check()
    assert msg is not None and problem in msg


def test_calibration_check_refuses_a_principal_point_outside_the_image() -> None:
    k = K.copy()
    k[0, 2] = 700.0
    msg = Calibration("pinhole", 640, 480, k, np.zeros(5)).check()
    assert msg is not None and "principal point" in msg
    assert Calibration("pinhole", 640, 480, K, np.zeros(5)).check() is None
