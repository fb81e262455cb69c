"""Corner refinement under lens distortion: the corners are refined in undistorted coordinates.

Frames are rendered through an independent forward lens model (sim.camera.render, k1 =
-0.28, the distortion an outside check used), close up and off axis where the lens bends
a marker's edges most. Refining in the raw image (OpenCV's own ``contour``: straight
lines fitted to curved edges) misses the bearing there by 0.03-0.08 deg (measured,
docs/detect_distortion.md); refined in an undistorted patch it is within 0.01 deg.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np
import pytest

from companion.detect.geometry import Calibration
from companion.detect.markers import MarkerDetector
from companion.detect.pipeline import BearingPipeline
from sim.camera.image_node import axis_rotation
from sim.camera.render import CameraPose, MarkerPlate, MarkerRenderer, PinholeCamera

K = np.array([[600.0, 0.0, 319.5], [0.0, 600.0, 239.5], [0.0, 0.0, 1.0]])
K1 = np.array([-0.28, 0.0, 0.0, 0.0, 0.0])
PLATE = MarkerPlate.facing_up(0, np.zeros(3), 1.2)


def view(range_m: float, elev_deg: float, az_deg: float, off_deg: float,
         side_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Camera position and R_ned_cam: the marker (at the origin) ``off_deg`` off the axis."""
    el, az = math.radians(elev_deg), math.radians(az_deg)
    to_marker = -np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az),
                           -math.sin(el)])
    e1 = np.cross(to_marker, [0.0, 0.0, 1.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(to_marker, e1)
    phi = math.radians(side_deg)
    side = math.cos(phi) * e1 + math.sin(phi) * e2
    o = math.radians(off_deg)
    return -range_m * to_marker, axis_rotation(math.cos(o) * to_marker + math.sin(o) * side)


# Close up (5-7.3 m: the marker about 100-130 px across), 18-26 deg off axis, wholly in the
# image. Measured with the seed below: raw-image contour 0.017-0.075 deg (4-17 sigma),
# refined in undistorted coordinates 0.0015-0.0030 deg (sigma 0.0043-0.0045).
VIEWS = [view(7.3, 63.0, 4.0, 26.0, 198.0), view(6.9, 52.0, -174.0, 20.0, 359.0),
         view(6.1, 64.0, -160.0, 18.0, 305.0), view(5.4, 70.0, 87.0, 23.0, 238.0)]
# The first one 18 deg off axis: without the barrel it would leave the image.
IDEAL_VIEWS = [view(7.3, 63.0, 4.0, 18.0, 198.0), *VIEWS[1:]]


@functools.cache
def renderer(k1: float) -> MarkerRenderer:
    cam = PinholeCamera(640, 480, K, np.array([k1, 0.0, 0.0, 0.0, 0.0]))
    return MarkerRenderer(cam, [PLATE], "apriltag_36h11", np.random.default_rng(3),
                          supersample=1)


def errors(k1: float, undistort: bool,
           views: list[tuple[np.ndarray, np.ndarray]] = VIEWS) -> list[tuple[float, float]]:
    """(error, sigma) in degrees of the pipeline's bearing on each of VIEWS."""
    calib = Calibration("pinhole", 640, 480, K, np.array([k1, 0.0, 0.0, 0.0, 0.0]), "test")
    pipe = BearingPipeline(calib, {0: "A"}, MarkerDetector(undistort=undistort))
    out = []
    for pos, rot in views:
        found = pipe.process(renderer(k1).render(CameraPose(pos, rot)))
        assert len(found.rays) == 1
        b = rot @ found.rays[0].ray_cam
        truth = -pos / np.linalg.norm(pos)
        out.append((math.degrees(math.acos(min(1.0, float(b @ truth)))),
                    math.degrees(found.rays[0].sigma_rad)))
    return out


def test_contour_in_the_raw_image_misses_on_a_distorted_lens() -> None:
    """The failure reproduced: lines fitted to curved edges (the old behaviour)."""
    got = errors(-0.28, undistort=False)
    assert min(e for e, _ in got) > 0.015
    assert all(e > 2.0 * s for e, s in got)  # far outside the published sigma


def test_contour_in_undistorted_coordinates_is_right_on_a_distorted_lens() -> None:
    got = errors(-0.28, undistort=True)
    assert max(e for e, _ in got) < 0.01
    assert all(e <= 2.0 * s for e, s in got)


def test_refining_in_a_patch_keeps_an_ideal_lens_right() -> None:
    """No distortion: the patch is a 2x resampled crop; a quarter-pixel slip in its
    coordinates (0.024 deg at f = 600 px) would show here."""
    got = errors(0.0, undistort=True, views=IDEAL_VIEWS)
    assert max(e for e, _ in got) < 0.005  # measured 0.0010-0.0023 (raw image: up to 0.009)


@pytest.mark.parametrize("refine", ["subpix", "apriltag", "none"])
def test_every_refinement_returns_raw_pixel_corners(refine: str) -> None:
    """Whatever the method, the corners handed on are in the raw (distorted) image:
    refined in the patch and mapped back, they stay within 2 px of the raw detection (the
    lens moves this marker's corners 15-20 px: ideal-image corners would be far off)."""
    calib = Calibration("pinhole", 640, 480, K, K1, "test")
    img = renderer(-0.28).render(CameraPose(*VIEWS[0]))
    raw = MarkerDetector(refine=refine).detect(img)  # type: ignore[arg-type]
    patch = MarkerDetector(refine=refine).detect(img, calib)  # type: ignore[arg-type]
    assert [m.marker_id for m in raw] == [m.marker_id for m in patch] == [0]
    assert np.abs(raw[0].corners_px - patch[0].corners_px).max() < 2.0


def test_a_fisheye_lens_is_refined_in_undistorted_coordinates_too() -> None:
    """The equidistant model (the shipped ROS camera_info's): an ideal image at twice the
    focal length resampled through OpenCV's fisheye model (the plumbing is checked here,
    the lens formula is OpenCV's on both sides). Measured: raw-image contour 0.06-0.08
    deg, refined in the undistorted patch 0.002-0.005 deg (sigma 0.006)."""
    kf = np.array([[455.0, 0.0, 319.5], [0.0, 455.0, 239.5], [0.0, 0.0, 1.0]])
    df = np.array([0.021, -0.006, 0.0013, -0.0004])
    ki = np.array([[910.0, 0.0, 1100.0], [0.0, 910.0, 900.0], [0.0, 0.0, 1.0]])
    ideal = MarkerRenderer(PinholeCamera(2200, 1800, ki, np.zeros(5)), [PLATE], "apriltag_36h11",
                           np.random.default_rng(0), noise_grey=0.0)
    us, vs = np.meshgrid(np.arange(640.0), np.arange(480.0))
    pts = np.column_stack([us.ravel(), vs.ravel()]).reshape(-1, 1, 2)
    norm = cv2.fisheye.undistortPoints(pts, kf, df).reshape(-1, 2)
    mx = (ki[0, 0] * norm[:, 0] + ki[0, 2]).reshape(480, 640).astype(np.float32)
    my = (ki[1, 1] * norm[:, 1] + ki[1, 2]).reshape(480, 640).astype(np.float32)
    calib = Calibration("fisheye", 640, 480, kf, df, "test")
    noise = np.random.default_rng(1)
    for pos, rot in (view(4.5, 65.0, -100.0, 28.0, 200.0), view(6.0, 55.0, 10.0, 33.0, 300.0)):
        img = cv2.remap(ideal.render(CameraPose(pos, rot)), mx, my, cv2.INTER_LINEAR)
        img = np.clip(img + noise.normal(0.0, 2.0, img.shape), 0, 255).astype(np.uint8)
        truth = -pos / np.linalg.norm(pos)
        got = []
        for undistort in (False, True):
            found = BearingPipeline(calib, {0: "A"}, MarkerDetector(undistort=undistort)).process(
                img)
            assert len(found.rays) == 1
            b = rot @ found.rays[0].ray_cam
            got.append((math.degrees(math.acos(min(1.0, float(b @ truth)))),
                        math.degrees(found.rays[0].sigma_rad)))
        (raw_err, _), (err, sigma) = got
        assert raw_err > 0.03
        assert err < 0.01 and err <= 2.0 * sigma
