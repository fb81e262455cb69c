"""One image -> mapped bearings: accuracy on rendered frames and what is refused."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from companion.detect.geometry import Calibration
from companion.detect.markers import MarkerDetector, RawMarker
from companion.detect.pipeline import BearingPipeline, FrameError, to_grey
from sim.camera.render import CameraPose, MarkerPlate, MarkerRenderer, PinholeCamera

CAM = PinholeCamera.from_fov(640, 480, 90.0)
CALIB = Calibration("pinhole", 640, 480, CAM.camera_matrix, np.zeros(0))
# Camera 10 m above the origin looking straight down: optical x = north, y = east.
DOWN = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
POS = np.array([0.0, 0.0, -10.0])
PLATES = [MarkerPlate.facing_up(0, np.array([3.0, -2.0, 0.0]), 1.5),
          MarkerPlate.facing_up(1, np.array([-2.5, 3.0, 0.0]), 1.5),
          MarkerPlate.facing_up(7, np.array([0.5, 0.5, 0.0]), 1.5)]


def frame(plates: list[MarkerPlate] = PLATES, noise: float = 1.0) -> np.ndarray:
    r = MarkerRenderer(CAM, plates, "apriltag_36h11", np.random.default_rng(0), noise_grey=noise)
    return r.render(CameraPose(POS, DOWN))


def truth_cam(p: MarkerPlate) -> np.ndarray:
    d = DOWN.T @ (p.centre_ned - POS)
    return d / np.linalg.norm(d)


def test_rendered_markers_give_the_true_rays() -> None:
    pipe = BearingPipeline(CALIB, {0: "A", 1: "B"}, MarkerDetector())
    out = pipe.process(frame())
    got = {r.landmark_id: r for r in out.rays}
    assert set(got) == {"A", "B"}
    for lid, plate in (("A", PLATES[0]), ("B", PLATES[1])):
        err = math.degrees(math.acos(min(1.0, float(got[lid].ray_cam @ truth_cam(plate)))))
        assert err < 0.1
        assert 0.0 < got[lid].sigma_rad < math.radians(0.5)
    assert out.rejected == (("unknown_id", 7),)  # the unmapped marker, the others kept


def test_bgr_frames_are_accepted() -> None:
    pipe = BearingPipeline(CALIB, {0: "A", 1: "B", 7: "C"}, MarkerDetector())
    out = pipe.process(cv2.cvtColor(frame(), cv2.COLOR_GRAY2BGR))
    assert {r.landmark_id for r in out.rays} == {"A", "B", "C"}


def test_a_frame_of_another_size_is_refused_whole() -> None:
    pipe = BearingPipeline(CALIB, {0: "A"}, MarkerDetector())
    with pytest.raises(FrameError, match="calibration") as err:
        pipe.process(np.zeros((480, 600), np.uint8))
    assert err.value.reason == "size"


@pytest.mark.parametrize("bad", [np.zeros((4, 4), np.float32), np.zeros((4, 4, 2), np.uint8)])
def test_not_an_image_is_a_decode_error(bad: np.ndarray) -> None:
    with pytest.raises(FrameError) as err:
        to_grey(bad)
    assert err.value.reason == "decode"


def test_a_landmark_seen_twice_is_dropped_and_degenerate_outlines_too() -> None:
    pipe = BearingPipeline(CALIB, {0: "A", 1: "A2", 2: "A"}, MarkerDetector())
    square = np.array([[100.0, 100.0], [140.0, 100.0], [140.0, 140.0], [100.0, 140.0]])
    flat = np.array([[100.0, 100.0], [140.0, 100.0], [180.0, 100.0], [220.0, 100.0]])
    out = pipe.measure([RawMarker(0, square), RawMarker(2, square + 50), RawMarker(1, flat)])
    assert out.rays == ()
    assert sorted(out.rejected) == [("degenerate", 1), ("duplicate", 0), ("duplicate", 2)]
