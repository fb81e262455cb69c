"""The companion's core and MAVLink link fly ``homing sim`` home over real loopback UDP, in
real time.

Bearings come from the lockstep camera model (:class:`sim.camera.bearing_camera.Camera`) applied to the
truth the sim streams (``--truth-out``: position and the gimbal's camera axis); everything
the homing law acts on otherwise goes through MAVLink: velocity from LOCAL_POSITION_NED,
acceleration setpoints, and the gimbal pitch-yaw command that steers the camera. The test's
oracle is the truth (within ``arrival_radius_m`` of home below 0.2 m/s for 1 s); the
companion's own bearing-only declaration belongs to the app's tests.
"""

from __future__ import annotations

import json
import math
import socket
import time
from pathlib import Path

import numpy as np
import pytest

from companion.config import MavlinkConfig, homing_params
from companion.core.control import axis_to_pitch_yaw
from companion.core.homing import HomingLaw
from companion.core.tracker import BearingTracker
from companion.io.mavlink_link import MavlinkLink
from sim.camera.bearing_camera import Camera, CameraParams
from sim.lockstep.world import load_world
from tests.conftest import free_port
from tests.integration.sim_process import sim_process, write_world

pytestmark = pytest.mark.slow

CONTROL_HZ = 50.0
GIMBAL_HZ = 10.0
LIMIT_S = 30.0
START = [1.0, -1.5, -18.5]  # 3.9 m from home [0, 0, -15]; about 16 s in lockstep


def read_truth(sock: socket.socket, latest: dict[str, object] | None) -> dict[str, object] | None:
    while True:
        try:
            data = sock.recv(65535)
        except BlockingIOError:
            return latest
        latest = json.loads(data)


def test_mavlink_flight_arrives_home_over_udp(tmp_path: Path) -> None:
    port, truth_port = free_port(), free_port()
    world_path = write_world(tmp_path, "short", start=START, max_time_s=LIMIT_S,
                             mavlink={"url": f"udpout:127.0.0.1:{port}", "flavour": "ardupilot"})
    world = load_world(world_path)
    mission = world.mission
    cam_cfg = world.camera
    camera = Camera(CameraParams(fov_rad=math.radians(cam_cfg.fov_deg), rate_hz=cam_cfg.rate_hz,
                                 noise_rad=math.radians(cam_cfg.noise_deg),
                                 dropout=cam_cfg.dropout, latency_s=0.0),
                    world.landmark_ids, world.landmarks_m, np.random.default_rng(3))
    tracker = BearingTracker(mission.landmark_ids, noise_deg=mission.tracker.noise_deg,
                             hold_s=mission.tracker.hold_s)
    law = HomingLaw(homing_params(mission))
    truth_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    truth_sock.bind(("127.0.0.1", truth_port))
    truth_sock.setblocking(False)
    link = MavlinkLink(MavlinkConfig(url=f"udpin:127.0.0.1:{port}"))
    truth: dict[str, object] | None = None
    arrived_at: float | None = None
    arrived_since: float | None = None
    arrived = False
    min_error = math.inf
    try:
        with sim_process(world_path, "--truth-out", f"udp:127.0.0.1:{truth_port}",
                         "--duration", str(LIMIT_S + 20)):
            t0 = time.monotonic()
            next_frame = next_gimbal = t0
            tick = 0
            while time.monotonic() - t0 < LIMIT_S and not arrived:
                now = time.monotonic()
                link.poll(now)
                truth = read_truth(truth_sock, truth)
                if truth is None:
                    time.sleep(0.01)
                    continue
                position = np.asarray(truth["position"], dtype=np.float64)
                if now >= next_frame:
                    next_frame += 1.0 / cam_cfg.rate_hz
                    axis = np.asarray(truth["camera_axis"], dtype=np.float64)
                    tracker.update(camera.capture(now, position, axis))
                report = link.velocity()
                if link.in_control(now) and report is not None:
                    step = law.step(tracker.estimate(now), report.velocity_ned_m_s)
                    if step.accel_ned_m_s2 is None:
                        link.send_stop()
                    else:
                        link.send_accel(step.accel_ned_m_s2)
                    if step.gimbal_axis_ned is not None and now >= next_gimbal:
                        next_gimbal = now + 1.0 / GIMBAL_HZ
                        link.send_gimbal(*axis_to_pitch_yaw(step.gimbal_axis_ned))
                error = float(np.linalg.norm(position - world.home_m))
                speed = float(np.linalg.norm(np.asarray(truth["velocity"], dtype=np.float64)))
                min_error = min(min_error, error)
                if error < world.file.arrival_radius_m and speed < 0.2:
                    arrived_since = now if arrived_since is None else arrived_since
                    arrived = now - arrived_since >= 1.0
                    arrived_at = now - t0 if arrived else None
                else:
                    arrived_since = None
                tick += 1
                time.sleep(max(0.0, t0 + tick / CONTROL_HZ - time.monotonic()))
    finally:
        link.close()
        truth_sock.close()

    assert link.setpoints_sent > 100
    assert not link.gimbal_unsupported
    assert arrived, f"not home within {LIMIT_S} s (closest {min_error:.2f} m)"
    assert arrived_at is not None and arrived_at <= LIMIT_S
