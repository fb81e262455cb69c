"""The detect loop with a fake source and publisher: contract frames out, bad input counted."""

from __future__ import annotations

import json
import logging
import math
import threading
from typing import Any

import numpy as np
import pytest

from companion.detect.attitude import AttitudeConfig, AttitudeEstimator
from companion.detect.camera_file import build_camera
from companion.detect.geometry import quat_from_matrix
from companion.detect.node import BadInputLog, DetectNode
from companion.detect.sources import Frame, SourceError
from companion.protocol.bearing_codec import decode_bearings
from sim.camera.render import CameraPose, MarkerPlate, MarkerRenderer, PinholeCamera
from tests.unit.detect.test_camera_file import CONFIGS, INLINE

CAM = PinholeCamera.from_fov(640, 480, 90.0)
# A camera 10 m up looking north-east and 50 deg down (a rotation, not the identity).
FWD = np.array([math.cos(math.radians(50)) / math.sqrt(2), math.cos(math.radians(50)) / math.sqrt(2),
                math.sin(math.radians(50))])
RIGHT = np.cross([0.0, 0.0, 1.0], FWD)
RIGHT /= np.linalg.norm(RIGHT)
R = np.column_stack([RIGHT, np.cross(FWD, RIGHT), FWD])
POS = np.array([0.0, 0.0, -10.0])
LANDMARKS = {"A": np.array([8.0, 6.0, 0.0]), "B": np.array([6.0, 10.0, 0.0])}


def image(ids: tuple[int, ...] = (0, 1), size: tuple[int, int] = (640, 480)) -> np.ndarray:
    cam = PinholeCamera.from_fov(size[0], size[1], 90.0)
    plates = [MarkerPlate.facing_up(i, c, 1.5) for i, c in zip(ids, LANDMARKS.values(),
                                                                 strict=False)]
    return MarkerRenderer(cam, plates, "apriltag_36h11", np.random.default_rng(1)).render(
        CameraPose(POS, R))


class Source:
    url = "fake"

    def __init__(self, items: list[Any]) -> None:
        self.items = items
        self.ended = False

    def read(self, timeout_s: float) -> Frame | None:
        if not self.items:
            self.ended = True
            return None
        item = self.items.pop(0)
        if isinstance(item, Exception):
            raise item
        return item  # type: ignore[no-any-return]

    def close(self) -> None:
        pass


def make_node(items: list[Any], attitude: str = "frame") -> tuple[DetectNode, list[tuple[str, bytes]]]:
    raw = {**INLINE, "attitude": {"source": attitude, "sigma_deg": 0.2}}
    setup = build_camera(raw, "cam.yaml", CONFIGS)
    sent: list[tuple[str, bytes]] = []
    node = DetectNode(setup, Source(items), lambda k, p: sent.append((k, p)),
                      AttitudeEstimator(setup.attitude), threading.Lock(), clock=lambda: 101.0)
    return node, sent


def bearings(sent: list[tuple[str, bytes]]) -> list[Any]:
    return [decode_bearings(p) for k, p in sent if k == "homing/bearings"]


def test_published_frames_are_contract_frames_with_true_bearings() -> None:
    q = quat_from_matrix(R)
    node, sent = make_node([Frame(image(), 100.0, 1, q)])
    while node.step():
        pass
    frames = bearings(sent)
    assert len(frames) == 1 and frames[0].stamp_s == 100.0
    got = {d.landmark_id: d for d in frames[0].detections}
    assert set(got) == {"A", "B"}
    for lid, p in LANDMARKS.items():
        truth = (p - POS) / np.linalg.norm(p - POS)
        assert math.degrees(math.acos(min(1.0, float(got[lid].bearing_ned @ truth)))) < 0.15
        assert got[lid].sigma_rad is not None and got[lid].sigma_rad >= math.radians(0.2)
    raw = json.loads(next(p for k, p in sent if k == "homing/bearings"))
    assert raw["frame"] == "camera" and len(raw["q_ned_camera"]) == 4
    assert node.stats.latency_s[0] == pytest.approx(1.0)
    status = json.loads(sent[-1][1])
    assert status["published"] == 1 and status["detections"] == {"A": 1, "B": 1}


def test_bad_input_is_counted_and_nothing_is_published_for_it() -> None:
    q = quat_from_matrix(R)
    items = [SourceError("open", "camera does not open"), Frame(image(size=(320, 240)), 1.0, 1, q),
             Frame(image(ids=(0, 5)), 2.0, 2, q), Frame(image(), 3.0, 3, None)]
    node, sent = make_node(items)
    while node.step():
        pass
    counts = node.bad.counts
    assert counts == {"open": 1, "size": 1, "unknown_id": 1, "no_attitude": 1}
    frames = bearings(sent)
    assert [f.stamp_s for f in frames] == [2.0]  # only the frame with a known marker
    assert [d.landmark_id for d in frames[0].detections] == ["A"]


def test_a_frame_without_markers_is_published_empty() -> None:
    blank = np.full((480, 640), 120, np.uint8)
    node, sent = make_node([Frame(blank, 5.0, 1, np.array([1.0, 0, 0, 0]))])
    while node.step():
        pass
    frames = bearings(sent)
    assert len(frames) == 1 and frames[0].detections == ()


def test_bad_input_log_prints_once_then_summarises(caplog: pytest.LogCaptureFixture) -> None:
    now = [0.0]
    log = BadInputLog(clock=lambda: now[0], interval_s=5.0)
    with caplog.at_level(logging.WARNING, logger="homing.detect"):
        for _ in range(10):
            log.add("size", "frame is 320x240")
        now[0] = 6.0
        log.add("size", "frame is 320x240")
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 2 and "10 since the last line, 11 in all" in lines[1]
    assert log.counts["size"] == 11


def test_gimbal_attitude_missing_means_no_attitude() -> None:
    est = AttitudeEstimator(AttitudeConfig(source="gimbal"))
    assert est.q_ned_camera(0.0) is None
