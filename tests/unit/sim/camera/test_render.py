"""The renderer's geometry against independent projections; blur, noise, occlusion, seeding."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

import sim.camera.render as rm
from companion.detect.markers import MarkerDetector
from sim.camera.render import (
    CameraPose,
    MarkerPlate,
    MarkerRenderer,
    PinholeCamera,
    distort_normalized,
    project_points,
    undistort_newton,
)

DOWN = np.eye(3)  # optical x = north, y = east, z = down (camera looking straight down)
DIST = np.array([-0.25, 0.08, 0.001, -0.001, 0.0])


def test_distortion_formula_matches_opencv_project_points() -> None:
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-0.8, 0.8, 100), rng.uniform(-0.6, 0.6, 100), np.ones(100)])
    k = np.array([[300.0, 0.0, 320.0], [0.0, 300.0, 240.0], [0.0, 0.0, 1.0]])
    px, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), k, DIST)
    d = distort_normalized(pts[:, :2], DIST)
    assert np.abs(d * 300.0 + [320.0, 240.0] - px.reshape(-1, 2)).max() < 1e-9
    assert np.abs(undistort_newton(d, DIST) - pts[:, :2]).max() < 1e-10


def test_from_fov_inscribes_the_cone_in_the_short_side() -> None:
    cam = PinholeCamera.from_fov(640, 480, 90.0)
    assert cam.camera_matrix[0, 0] == pytest.approx(240.0)
    assert cam.camera_matrix[0, 2] == 319.5 and cam.camera_matrix[1, 2] == 239.5


def test_optical_conventions_east_is_right_north_is_up_when_looking_north() -> None:
    cam = PinholeCamera.from_fov(640, 480, 90.0)
    r = np.column_stack([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # looking north
    pix, depth = project_points(np.array([[10.0, 2.0, 0.0], [10.0, 0.0, -2.0]]), np.zeros(3), r,
                                cam)
    assert depth[0] == pytest.approx(10.0)
    assert pix[0, 0] == pytest.approx(319.5 + 240.0 * 0.2) and pix[0, 1] == pytest.approx(239.5)
    assert pix[1, 1] == pytest.approx(239.5 - 240.0 * 0.2)  # above the horizon: up in the image


def black_square_centroid(cam: PinholeCamera, plate: MarkerPlate, pos: np.ndarray,
                          r: np.ndarray, undistort: PinholeCamera | None = None,
                          supersample: int = 1) -> tuple[np.ndarray, np.ndarray]:
    renderer = MarkerRenderer(cam, [plate], "apriltag_36h11", np.random.default_rng(0),
                              noise_grey=0.0, background="flat", supersample=supersample)
    for key, tex in renderer._textures.items():  # a solid black square: its centroid is known
        level = key[1]
        solid = tex.copy()
        solid[level:-level, level:-level, 0] = rm.BLACK
        renderer._textures[key] = solid
    img = renderer.render(CameraPose(pos, r)).astype(np.float64)
    if undistort is not None:
        img = cv2.undistort(img, cam.camera_matrix, cam.dist_coeffs)
        cam = undistort
    corners, _ = project_points(plate.corners_ned(), pos, r, cam)
    grow = np.linalg.norm(corners[0] - corners[1]) / 16.0
    lo, hi = corners.min(axis=0) - grow, corners.max(axis=0) + grow
    ys, xs = np.mgrid[0:cam.height_px, 0:cam.width_px]
    w = np.clip(rm.WHITE - img, 0.0, None) * ((xs >= lo[0]) & (xs <= hi[0]) & (ys >= lo[1]) &
                                              (ys <= hi[1]))
    centre, _ = project_points(plate.centre_ned[None], pos, r, cam)
    return np.array([(w * xs).sum() / w.sum(), (w * ys).sum() / w.sum()]), centre[0]


@pytest.mark.parametrize(("dist", "supersample"), [(np.zeros(5), 1), (DIST, 1),
                                                   (np.zeros(5), 2), (np.zeros(5), 3)])
def test_a_face_on_square_is_drawn_where_the_projection_puts_it(dist: np.ndarray,
                                                                 supersample: int) -> None:
    """Undistorted, a face-on square's dark centroid is its projected centre. A distorted
    frame is first undistorted by OpenCV (cv2.undistort, its own map): independent of the
    renderer's Newton inversion. Supersampled (rendered at s x, s x s blocks averaged),
    the same: sub-pixel centres at s u + (s - 1) / 2 (half a sub-pixel off would move the
    centroid 0.35 px at s = 2)."""
    cam = PinholeCamera.from_fov(640, 480, 90.0, dist)
    ideal = PinholeCamera.from_fov(640, 480, 90.0)
    rng = np.random.default_rng(4)
    worst = 0.0
    for _ in range(6):
        centre = np.array([rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), 10.0])
        plate = MarkerPlate.facing_up(0, centre, rng.uniform(1.0, 3.0))
        got, want = black_square_centroid(cam, plate, np.array([0.0, 0.0, -1e-3]), DOWN,
                                          undistort=ideal if np.any(dist) else None,
                                          supersample=supersample)
        worst = max(worst, float(np.linalg.norm(got - want)))
    assert worst < 0.15


def test_supersample_must_be_a_whole_number_of_at_least_one() -> None:
    with pytest.raises(ValueError, match="supersample"):
        MarkerRenderer(PinholeCamera.from_fov(64, 48, 90.0), [], "apriltag_36h11",
                       np.random.default_rng(0), supersample=0)


def test_a_near_marker_covers_a_far_one() -> None:
    cam = PinholeCamera.from_fov(640, 480, 90.0)
    far = MarkerPlate.facing_up(0, np.array([0.0, 0.0, 0.0]), 2.0)  # on the ground
    near = MarkerPlate.facing_up(1, np.array([0.0, 0.0, -4.0]), 2.0)  # on a post above it
    for order in ([far, near], [near, far]):
        img = MarkerRenderer(cam, order, "apriltag_36h11", np.random.default_rng(0),
                             noise_grey=0.0).render(CameraPose(np.array([0.0, 0.0, -10.0]),
                                                               DOWN))
        assert [m.marker_id for m in MarkerDetector().detect(img)] == [1]


def test_the_back_of_a_marker_is_not_drawn() -> None:
    cam = PinholeCamera.from_fov(640, 480, 90.0)
    plate = MarkerPlate.facing_up(0, np.array([0.0, 0.0, 10.0]), 2.0)
    renderer = MarkerRenderer(cam, [plate], "apriltag_36h11", np.random.default_rng(0),
                              noise_grey=0.0, background="flat")
    up = np.diag([1.0, -1.0, -1.0])  # looking up at the underside from below
    img = renderer.render(CameraPose(np.array([0.0, 0.0, 20.0]), up))
    assert np.all(img == int(rm.FLAT))


def test_motion_blur_smears_the_edges_and_zero_exposure_does_not() -> None:
    cam = PinholeCamera.from_fov(640, 480, 90.0)
    plate = MarkerPlate.facing_up(0, np.array([0.0, 0.0, 10.0]), 3.0)
    renderer = MarkerRenderer(cam, [plate], "apriltag_36h11", np.random.default_rng(0),
                              noise_grey=0.0, background="flat")
    # Moving north = along the optical x axis = along image rows.
    moving = CameraPose(np.zeros(3), DOWN, velocity_m_s=np.array([4.0, 0.0, 0.0]))
    sharp = renderer.render(moving, 0.0)
    assert np.array_equal(sharp, renderer.render(CameraPose(np.zeros(3), DOWN), 0.02))
    blurred = renderer.render(moving, 0.02)  # 4 m/s x 20 ms at 10 m: 1.9 px of smear
    assert renderer.blur_samples(moving, 0.02) >= 4
    grad = lambda im: float(np.abs(np.diff(im.astype(float), axis=1)).max())  # noqa: E731
    assert grad(blurred) < 0.75 * grad(sharp)


def test_noise_has_the_asked_sigma_and_is_seeded() -> None:
    cam = PinholeCamera.from_fov(320, 240, 90.0)
    make = lambda seed: MarkerRenderer(cam, [], "apriltag_36h11",  # noqa: E731
                                       np.random.default_rng(seed), noise_grey=4.0,
                                       background="flat")
    img = make(1).render(CameraPose(np.zeros(3), DOWN)).astype(float)
    assert img.std() == pytest.approx(4.0, rel=0.1) and img.mean() == pytest.approx(rm.FLAT, abs=0.2)
    assert np.array_equal(make(1).render(CameraPose(np.zeros(3), DOWN)),
                          make(1).render(CameraPose(np.zeros(3), DOWN)))
    assert not np.array_equal(make(1).render(CameraPose(np.zeros(3), DOWN)),
                              make(2).render(CameraPose(np.zeros(3), DOWN)))


def test_ground_and_sky() -> None:
    cam = PinholeCamera.from_fov(320, 240, 90.0)
    renderer = MarkerRenderer(cam, [], "apriltag_36h11", np.random.default_rng(0), noise_grey=0.0)
    level_north = np.column_stack([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    img = renderer.render(CameraPose(np.array([0.0, 0.0, -10.0]), level_north))
    assert np.all(img[:100] == int(rm.SKY))  # above the horizon (row 119.5)
    assert np.all(img[140:] < rm.SKY - 20)  # the ground texture below it


def test_poses_over_the_exposure_follow_velocity_and_turn_rate() -> None:
    pose = CameraPose(np.zeros(3), np.eye(3), np.array([1.0, 0.0, 0.0]),
                      np.array([0.0, 0.0, 1.0]))
    later = pose.at(0.5)
    assert np.allclose(later.position_m, [0.5, 0.0, 0.0])
    assert np.allclose(later.r_ned_cam @ [1.0, 0.0, 0.0],
                       [math.cos(0.5), math.sin(0.5), 0.0])
