"""`homing sim --camera render` and `homing detect` as processes: pixels to contract bearings.

The simulator renders the default world from its start (the mock holds position, the
gimbal aimed at the landmarks) and serves the detector a second MAVLink endpoint for
the gimbal attitude. A Zenoh session in the test hears both the image stream (whose
header carries the true attitude and position) and the detector's bearings, and
compares each bearing with the truth at its capture stamp. Meanwhile ``homing
snapshot`` (the how-to's check) averages the detector's bearings into a mission file,
compared with the true bearings from where the vehicle hovers.
"""

from __future__ import annotations

import json
import math
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
import zenoh

from companion.config import ZenohConfig
from companion.detect.image_codec import decode_image
from companion.io.zenoh_bus import session_config
from companion.protocol.bearing_codec import decode_bearings
from sim.camera.image_node import camera_file_for
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS, free_port

pytestmark = pytest.mark.timeout(120)


def spawn(*args: str, stderr: Any = subprocess.DEVNULL) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-m", "companion.cli", *args],
                            stdout=subprocess.DEVNULL, stderr=stderr, stdin=subprocess.DEVNULL)


def test_rendered_frames_become_true_bearings_with_gimbal_attitude(tmp_path: Path) -> None:
    sim_zenoh, det_zenoh = free_port(socket.SOCK_STREAM), free_port(socket.SOCK_STREAM)
    mav, att = free_port(), free_port()
    raw = yaml.safe_load((CONFIGS / "worlds" / "default.yaml").read_text())
    raw.update(mission=str(CONFIGS / "missions" / "default.yaml"),
               mavlink={"url": f"udpout:127.0.0.1:{mav}", "flavour": "ardupilot"},
               zenoh={"listen": [f"tcp/127.0.0.1:{sim_zenoh}"]})
    world_path = tmp_path / "world.yaml"
    world_path.write_text(yaml.safe_dump(raw))
    world = load_world(world_path)
    cam = camera_file_for(world, source="zenoh:homing/camera/image",
                          mavlink_url=f"udpin:127.0.0.1:{att}",
                          zenoh={"connect": [f"tcp/127.0.0.1:{sim_zenoh}"],
                                 "listen": [f"tcp/127.0.0.1:{det_zenoh}"]})
    cam_path = tmp_path / "camera.yaml"
    cam_path.write_text(yaml.safe_dump(cam))

    truth: dict[float, tuple[np.ndarray, np.ndarray]] = {}
    bearings: list[bytes] = []
    statuses: list[dict[str, Any]] = []

    def on_image(sample: Any) -> None:
        msg = decode_image(sample.payload.to_bytes())
        assert msg.q_ned_camera is not None and msg.position_m is not None
        truth[round(msg.stamp_s, 6)] = (msg.position_m, msg.q_ned_camera)

    # Long limits, ended by the test once it has what it needs: how long three Python
    # processes take to start on a loaded machine is the machine's speed, not the chain's.
    sim = spawn("sim", str(world_path), "--camera", "render", "--gcs",
                f"udpout:127.0.0.1:{att}", "--duration", "240")
    det = spawn("detect", str(cam_path), "--duration", "200", "--json", str(tmp_path / "f.json"),
                stderr=subprocess.PIPE)
    session = zenoh.open(session_config(ZenohConfig(
        connect=[f"tcp/127.0.0.1:{sim_zenoh}", f"tcp/127.0.0.1:{det_zenoh}"])))
    try:
        session.declare_subscriber("homing/camera/image", on_image)
        session.declare_subscriber("homing/bearings",
                                   lambda s: bearings.append(s.payload.to_bytes()))
        session.declare_subscriber("homing/detect/status",
                                   lambda s: statuses.append(json.loads(s.payload.to_bytes())))
        deadline = time.monotonic() + 150.0
        while len(bearings) < 10 and time.monotonic() < deadline and det.poll() is None:
            time.sleep(0.1)  # the chain runs: bearings are on the key before the snapshot
        snap = subprocess.run(
            [sys.executable, "-m", "companion.cli", "snapshot", "--connect",
             f"tcp/127.0.0.1:{det_zenoh}", "--out", str(tmp_path / "mission.yaml"), "--mission",
             str(CONFIGS / "missions" / "default.yaml"), "--seconds", "4"],
            capture_output=True, text=True, timeout=60, check=False)
        time.sleep(1.0)
        det.send_signal(signal.SIGINT)  # detect stops cleanly on a signal: exit 0, its JSON
        det.wait(60)
    finally:
        for p in (det, sim):
            if p.poll() is None:
                p.terminate()
            p.wait(10)
        session.close()  # type: ignore[no-untyped-call]

    assert det.returncode == 0
    final = json.loads((tmp_path / "f.json").read_text())
    assert final["attitude"] == "gimbal"
    # Every frame the detector took is either published with the gimbal's attitude or dropped
    # for having none (before the gimbal stream runs at its asked rate, or when a loaded machine
    # delays it): nothing else is lost. How many frames 9 wall seconds hold is the machine's
    # speed, not the detector's behaviour: only a floor that any machine meets is asserted.
    assert set(final["rejected"]) <= {"no_attitude"}
    assert final["published"] + final["rejected"].get("no_attitude", 0) == final["frames"]
    assert final["published"] >= 20
    errors = []
    matched = 0
    for payload in bearings:
        frame = decode_bearings(payload)
        raw_msg = json.loads(payload)
        assert raw_msg["frame"] == "camera"
        key = round(frame.stamp_s, 6)
        if key not in truth:
            continue
        matched += 1
        pos, _ = truth[key]
        assert {d.landmark_id for d in frame.detections} == {"A", "B", "C"}
        for d in frame.detections:
            u = world.landmarks_m[world.landmark_ids.index(d.landmark_id)] - pos
            u /= np.linalg.norm(u)
            errors.append(math.degrees(math.acos(min(1.0, float(d.bearing_ned @ u)))))
    assert matched >= 10
    # The gimbal attitude arrives as float32 over MAVLink and is interpolated to the stamp.
    assert float(np.percentile(errors, 99)) < 0.3
    assert statuses and "latency_ms" in statuses[-1]
    assert snap.returncode == 0, snap.stdout + snap.stderr
    mission = yaml.safe_load((tmp_path / "mission.yaml").read_text())
    hover = world.start_m  # the mock holds its start: the truth the snapshot should find
    for lid, b in mission["home"]["bearings"].items():
        u = world.landmarks_m[world.landmark_ids.index(lid)] - hover
        u /= np.linalg.norm(u)
        assert math.degrees(math.acos(min(1.0, float(np.dot(b, u))))) < 0.2
