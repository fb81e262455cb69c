"""`homing detect` as a process reading a video file: contract frames on Zenoh, bad input survived.

The video is rendered here (a known camera pose over three markers, written with
OpenCV's VideoWriter as MJPG in AVI), the detector runs with a fixed earth-frame mount
equal to that pose, and a Zenoh subscriber on loopback checks every published frame
against CONTRACT section 5 and the true bearings.
"""

from __future__ import annotations

import json
import math
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
import yaml
import zenoh

from companion.config import ZenohConfig
from companion.core.types import BearingFrame
from companion.detect.geometry import quat_from_matrix
from companion.io.zenoh_bus import session_config
from companion.protocol.bearing_codec import decode_bearings
from sim.camera.render import CameraPose, MarkerPlate, MarkerRenderer, PinholeCamera
from tests.conftest import free_port

pytestmark = pytest.mark.timeout(120)

CAM = PinholeCamera.from_fov(640, 480, 90.0)
# The camera 12 m up, looking north and 60 deg down (FRD pitch -60, yaw 0).
PITCH = math.radians(-60.0)
FWD = np.array([math.cos(PITCH), 0.0, -math.sin(PITCH)])
R = np.column_stack([[0.0, 1.0, 0.0], np.cross(FWD, [0.0, 1.0, 0.0]), FWD])
POS = np.array([0.0, 0.0, -12.0])
LANDMARKS = {"A": [7.0, -3.0, 0.0], "B": [6.0, 4.0, 0.0], "C": [10.0, 0.5, 0.0]}
FRAMES = 40


def write_video(path: Path) -> None:
    plates = [MarkerPlate.facing_up(n, np.asarray(p), 1.2) for n, p in enumerate(LANDMARKS.values())]
    renderer = MarkerRenderer(CAM, plates, "apriltag_36h11", np.random.default_rng(0))
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (640, 480))
    assert out.isOpened()
    for _ in range(FRAMES):
        out.write(cv2.cvtColor(renderer.render(CameraPose(POS, R)), cv2.COLOR_GRAY2BGR))
    out.release()


def camera_file(path: Path, source: str, zenoh_port: int, **changes: Any) -> Path:
    raw: dict[str, Any] = {
        "source": source,
        "calibration": {"width": 640, "height": 480,
                        "camera_matrix": CAM.camera_matrix.tolist()},
        "markers": {"ids": {0: "A", 1: "B", 2: "C"}, "size_m": 1.2},
        "attitude": {"source": "mount"},
        "mount": {"frame": "earth", "roll_deg": 0, "pitch_deg": -60, "yaw_deg": 0},
        # The detector connects to the test's session, which listens before the detector
        # starts: the other way round the test's connect retried with back-off while the
        # detector started, and on a loaded machine missed most of the 40 frames (11 seen).
        "zenoh": {"mode": "peer", "connect": [f"tcp/127.0.0.1:{zenoh_port}"], "listen": []},
        **changes,
    }
    path.write_text(yaml.safe_dump(raw))
    return path


def collect(port: int, start: Callable[[], subprocess.Popen[bytes]], wait_s: float
            ) -> tuple[subprocess.Popen[bytes], list[bytes], list[dict[str, Any]]]:
    """Listen on ``port``, then start the detector; its raw bearing payloads and status
    messages until it exits."""
    payloads: list[bytes] = []
    statuses: list[dict[str, Any]] = []
    # A plain session with callback subscribers: every sample, not only the newest.
    session = zenoh.open(session_config(ZenohConfig(connect=[],
                                                    listen=[f"tcp/127.0.0.1:{port}"])))
    proc: subprocess.Popen[bytes] | None = None
    try:
        session.declare_subscriber("homing/bearings",
                                   lambda s: payloads.append(s.payload.to_bytes()))
        session.declare_subscriber("homing/detect/status",
                                   lambda s: statuses.append(json.loads(s.payload.to_bytes())))
        proc = start()
        deadline = time.monotonic() + wait_s
        while proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.3)
    finally:
        if proc is not None:
            if proc.poll() is None:
                proc.kill()
            proc.wait(10)
        session.close()  # type: ignore[no-untyped-call]
    return proc, payloads, statuses


def start_detect(cam: Path, *args: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-m", "companion.cli", "detect", str(cam), *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL)


def test_detect_publishes_contract_frames_from_a_video_file(tmp_path: Path) -> None:
    video = tmp_path / "clip.avi"
    write_video(video)
    port = free_port(socket.SOCK_STREAM)
    cam = camera_file(tmp_path / "cam.yaml", str(video), port)
    proc, payloads, statuses = collect(
        port, lambda: start_detect(cam, "--json", str(tmp_path / "final.json")), 60.0)
    assert proc.returncode == 0
    final = json.loads((tmp_path / "final.json").read_text())
    assert final["frames"] == FRAMES and final["published"] == FRAMES
    assert final["rejected"] == {}
    # The subscriber was there before the detector: every frame reaches it (a few may be
    # lost while the detector's session learns of the subscriber).
    assert len(payloads) >= FRAMES - 5
    frames: list[BearingFrame] = [decode_bearings(p) for p in payloads]  # the contract decoder
    q = quat_from_matrix(R)
    for p in payloads:
        raw = json.loads(p)
        assert raw["frame"] == "camera" and np.allclose(raw["q_ned_camera"], q, atol=1e-9)
        assert all(0.0 < d["sigma_deg"] < 1.0 for d in raw["detections"])
    stamps = [f.stamp_s for f in frames]
    # Capture stamps: the opening time plus the media time, 1/30 s a frame.
    steps = np.diff(stamps) * 30.0
    assert np.all(steps > 0.5) and np.abs(steps - np.round(steps)).max() < 0.05
    worst = 0.0
    for f in frames:
        assert {d.landmark_id for d in f.detections} == {"A", "B", "C"}
        for d in f.detections:
            truth = np.asarray(LANDMARKS[d.landmark_id]) - POS
            truth /= np.linalg.norm(truth)
            worst = max(worst, math.degrees(math.acos(min(1.0, float(d.bearing_ned @ truth)))))
    assert worst < 0.15
    assert statuses and statuses[-1]["frames"] == FRAMES


def test_detect_keeps_running_when_the_camera_does_not_open(tmp_path: Path) -> None:
    port = free_port(socket.SOCK_STREAM)
    cam = camera_file(tmp_path / "cam.yaml", str(tmp_path / "missing.avi"), port)
    proc, payloads, statuses = collect(port, lambda: start_detect(cam, "--duration", "3"), 20.0)
    assert proc.returncode == 0
    assert payloads == []
    assert proc.stderr is not None
    err = proc.stderr.read().decode()
    lines = [ln for ln in err.splitlines() if "open:" in ln]
    assert 1 <= len(lines) <= 2  # one line, then at most one summary per 5 s
    assert "no such video file" in lines[0]
    assert statuses and statuses[-1]["rejected"]["open"] >= 1


def test_detect_drops_frames_of_the_wrong_size_and_says_so_once(tmp_path: Path) -> None:
    video = tmp_path / "clip.avi"
    write_video(video)
    port = free_port(socket.SOCK_STREAM)
    k = CAM.camera_matrix.copy()
    k[0, 2], k[1, 2] = 400.0, 300.0
    cam = camera_file(tmp_path / "cam.yaml", str(video), port,
                      calibration={"width": 800, "height": 600, "camera_matrix": k.tolist()})
    proc, payloads, _ = collect(
        port, lambda: start_detect(cam, "--no-realtime", "--json", str(tmp_path / "final.json")),
        60.0)
    final = json.loads((tmp_path / "final.json").read_text())
    assert proc.returncode == 0 and payloads == []
    assert final["published"] == 0 and final["rejected"] == {"size": FRAMES}
    assert proc.stderr is not None
    err = proc.stderr.read().decode()
    assert err.count("size: frame is 640x480 but the calibration") == 1
