"""The camera model: cone, dropouts, noise, false detections, one seeded Generator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.measurement import angular_noise_cov, bearings_from
from sim.camera.bearing_camera import Camera, CameraParams

LMS = np.array([[5.0, 0, 0], [0, 5.0, 0], [-5.0, 0, 0]])
IDS = ("A", "B", "C")


def camera(seed: int = 0, **kw: float) -> Camera:
    params = CameraParams(fov_rad=math.radians(kw.pop("fov_deg", 100.0)), **kw)
    return Camera(params, IDS, LMS, np.random.default_rng(seed))


def test_camera_sees_only_inside_the_cone() -> None:
    cam = camera(noise_rad=0.0, dropout=0.0)
    frame = cam.capture(1.5, np.zeros(3), np.array([1.0, 0, 0]))
    assert frame.stamp_s == 1.5
    assert [d.landmark_id for d in frame.detections] == ["A"]
    np.testing.assert_allclose(frame.detections[0].bearing_ned, [1.0, 0, 0])


def test_camera_noise_has_the_configured_sigma() -> None:
    sigma = math.radians(0.5)
    cam = camera(noise_rad=sigma, dropout=0.0, fov_deg=170)
    axis = np.array([1.0, 1.0, 0]) / math.sqrt(2)
    errs = []
    for _ in range(3000):
        f = cam.capture(0.0, np.zeros(3), axis)
        b = {d.landmark_id: d.bearing_ned for d in f.detections}["A"]
        errs.append(b - np.array([1.0, 0, 0]))
    cov = np.cov(np.array(errs).T)
    np.testing.assert_allclose(cov, angular_noise_cov(np.array([1.0, 0, 0]), sigma), atol=0.1 * sigma**2)


def test_camera_dropout_rate() -> None:
    cam = camera(noise_rad=0.0, dropout=0.3, fov_deg=170)
    axis = np.array([1.0, 1.0, 0]) / math.sqrt(2)
    seen = sum(len(cam.capture(0.0, np.zeros(3), axis).detections) for _ in range(2000))
    assert seen / 4000 == pytest.approx(0.7, abs=0.03)


def test_camera_false_detections_keep_ids_unique() -> None:
    cam = camera(noise_rad=0.0, dropout=0.0, false_rate=2.0, fov_deg=170)
    axis = np.array([1.0, 1.0, 0]) / math.sqrt(2)
    for _ in range(200):
        ids = [d.landmark_id for d in cam.capture(0.0, np.zeros(3), axis).detections]
        assert len(ids) == len(set(ids))


def test_camera_same_seed_same_frames() -> None:
    a = camera(seed=7, noise_rad=0.01, dropout=0.2)
    b = camera(seed=7, noise_rad=0.01, dropout=0.2)
    axis = np.array([1.0, 0.2, 0]) / np.linalg.norm([1.0, 0.2, 0])
    fa = a.capture(0.0, np.zeros(3), axis)
    fb = b.capture(0.0, np.zeros(3), axis)
    assert [d.landmark_id for d in fa.detections] == [d.landmark_id for d in fb.detections]
    for x, y in zip(fa.detections, fb.detections, strict=True):
        np.testing.assert_array_equal(x.bearing_ned, y.bearing_ned)


def test_camera_occluded_landmark_is_never_seen() -> None:
    cam = camera(noise_rad=0.0, dropout=0.0, fov_deg=170)
    axis = np.array([1.0, 1.0, 0]) / math.sqrt(2)
    f = cam.capture(0.0, np.zeros(3), axis, occluded={"A"})
    assert [d.landmark_id for d in f.detections] == ["B"]


def test_bearings_from_is_the_unit_direction() -> None:
    b = bearings_from(np.array([1.0, 1.0, 1.0]), np.array([[4.0, 5.0, 1.0]]))
    np.testing.assert_allclose(b, [[0.6, 0.8, 0.0]])
