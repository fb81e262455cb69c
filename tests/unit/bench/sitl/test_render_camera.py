"""bench/sitl/render_camera.py: the rendered camera's pose from a truth sample, and the hand-off
of a rendered frame and the simulated gimbal's MAVLink attitude to ``homing detect``'s own
code (camera file, image decoding, attitude estimator, detection node), whose bearings must be
the true ones. Expected values are computed here from the geometry, not by the bench."""

from __future__ import annotations

import argparse
import math
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bench.sitl.cli import parse_args
from bench.sitl.detect_process import latency_over
from bench.sitl.render_camera import (
    FLAGS_EARTH_YAW,
    GimbalDevice,
    RenderFeed,
    add_detect_endpoint,
    aim_pose,
    body_mount_rotation,
    capture_position,
    slew_yaw,
    write_camera_file,
)
from bench.sitl.scenario import build_scenario
from bench.sitl.truth import TruthNow
from companion.detect.attitude import AttitudeEstimator, GimbalStatus, VehicleAttitude
from companion.detect.camera_file import load_camera
from companion.detect.image_codec import decode_image
from companion.detect.mavlink_attitude import AttitudeCodec
from companion.detect.node import DetectNode
from companion.protocol.bearing_codec import decode_bearings
from sim.lockstep.world import World

LANDMARKS = np.array([[6.0, 6.0, 0.0], [-6.0, 6.0, 0.0], [-6.0, -6.0, 0.0], [6.0, -6.0, 0.0]])


def _unit_rows(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _world() -> World:
    args = argparse.Namespace(world=None, landmark=[], home=None, start=None, fov_deg=None,
                              rate_hz=30.0, noise_deg=0.0, dropout=0.0, latency_ms=0.0, seed=0,
                              mission=None, autopilot="ardupilot", max_time_s=200.0,
                              camera="render", marker_size_m=2.0)
    return build_scenario(args)


@pytest.mark.parametrize("position", [[9.0, -6.0, -16.0], [0.0, 0.0, -12.0], [-3.0, 4.0, -8.0]])
def test_aim_pose_looks_along_the_mean_true_bearing_without_roll(position: list[float]) -> None:
    p = np.array(position)
    want_axis = _unit_rows(LANDMARKS - p).mean(axis=0)
    want_axis /= np.linalg.norm(want_axis)
    aim = aim_pose(p, LANDMARKS)
    assert aim is not None
    r = aim.r_ned_cam
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(r[:, 2], want_axis, atol=1e-12)  # optical axis (camera +z)
    assert abs(r[2, 0]) < 1e-12  # image x (right) is horizontal: no roll
    assert r[2, 1] > 0  # image y (down) has a downward component: the image is upright
    want_pitch = math.asin(-want_axis[2])
    assert aim.pitch_rad == pytest.approx(want_pitch, abs=1e-12)
    assert aim.yaw_rad == pytest.approx(math.atan2(want_axis[1], want_axis[0]), abs=1e-12)
    np.testing.assert_allclose(aim.true_bearings, _unit_rows(LANDMARKS - p), atol=1e-12)


def test_capture_position_extrapolates_the_truth_at_most_a_tenth_of_a_second() -> None:
    p, v = np.array([1.0, 2.0, -10.0]), np.array([2.0, -1.0, 0.5])
    np.testing.assert_allclose(capture_position(p, v, 100.0, 100.05), p + 0.05 * v)
    np.testing.assert_allclose(capture_position(p, v, 100.0, 103.0), p + 0.1 * v)
    np.testing.assert_allclose(capture_position(p, v, 100.0, 99.0), p)


def test_add_detect_endpoint_keeps_the_bench_and_adds_the_detector() -> None:
    mission: dict[str, Any] = {"zenoh": {"mode": "peer", "connect": ["tcp/127.0.0.1:7001"],
                                         "listen": []}}
    zen, gimbal = add_detect_endpoint(mission)
    assert mission["zenoh"]["connect"] == ["tcp/127.0.0.1:7001", f"tcp/127.0.0.1:{zen}"]
    assert zen != gimbal or zen > 0


class _Truth:
    def __init__(self, sample: TruthNow | None) -> None:
        self.sample = sample

    def latest(self) -> TruthNow | None:
        return self.sample


class _Wire:
    """A transport that keeps what is sent."""

    datagram = True

    def __init__(self) -> None:
        self.sent: list[tuple[float, bytes]] = []

    def recv(self, now_s: float) -> list[bytes]:
        return []

    def send(self, data: bytes, now_s: float) -> None:
        self.sent.append((time.time(), data))

    def close(self) -> None:
        pass


def _detect_node(camera_file: Path) -> tuple[Any, Any, list[tuple[str, bytes]]]:
    setup = load_camera(camera_file)
    estimator = AttitudeEstimator(setup.attitude)
    published: list[tuple[str, bytes]] = []
    node = DetectNode(setup, None, lambda k, b: published.append((k, b)),  # type: ignore[arg-type]
                      estimator, threading.Lock())
    return node, estimator, published


def _feed_attitude(estimator: Any, wire: _Wire) -> int:
    codec = AttitudeCodec(255, 100)
    n = 0
    for received, data in wire.sent:
        codec.receive_data(data, frame_boundary=True)
        for event in codec.events():
            if isinstance(event, GimbalStatus):
                assert event.flags == FLAGS_EARTH_YAW
                estimator.on_gimbal(event, received)
                n += 1
    return n


@pytest.mark.parametrize("position", [[9.0, -6.0, -16.0], [0.5, -0.3, -12.2]])
def test_rendered_frame_through_detect_gives_the_true_bearings(tmp_path: Path,
                                                               position: list[float]) -> None:
    world = _world()
    cam_file = tmp_path / "camera.yaml"
    write_camera_file(world, cam_file, bench_zenoh_port=7001, detect_zenoh_port=7002,
                      gimbal_port=14999, bearings_key="homing/bearings", rate_hz=30.0)
    node, estimator, published = _detect_node(cam_file)
    wire = _Wire()
    puts: list[bytes] = []
    p = np.array(position)
    now = time.time()
    truth = _Truth(TruthNow(now, p, np.zeros(3)))
    feed = RenderFeed(world, truth, puts.append, GimbalDevice("unused", wire),  # type: ignore[arg-type]
                      30.0, 0, start=False)
    payload = feed.frame(now)
    feed.close()
    assert payload is not None
    assert _feed_attitude(estimator, wire) == 1
    msg = decode_image(payload)
    assert msg.stamp_s == pytest.approx(now, abs=1e-6)
    out = node.handle(msg.image, msg.stamp_s)  # no q_truth: the attitude is the gimbal's
    assert out is not None and published
    frame = decode_bearings(out)
    want = dict(zip(world.landmark_ids, _unit_rows(np.asarray(world.landmarks_m) - p), strict=True))
    assert {d.landmark_id for d in frame.detections} == set(world.landmark_ids)
    for d in frame.detections:
        err_deg = math.degrees(math.acos(min(1.0, float(d.bearing_ned @ want[d.landmark_id]))))
        # 2 m markers 12-25 m away at f = 240 px: the detector's error is a few hundredths of a
        # degree (docs/detect.md); 0.2 deg is ten times that and a hundredth of any frame or
        # sign mistake (which moves the bearings by tens of degrees).
        assert err_deg < 0.2, (d.landmark_id, err_deg)
    rec = feed.frame_records()[-1]
    assert rec.detected == 4 and not rec.violation


def test_stale_truth_renders_nothing() -> None:
    world = _world()
    wire = _Wire()
    truth = _Truth(TruthNow(time.time() - 1.0, np.array([0.0, 0.0, -12.0]), np.zeros(3)))
    feed = RenderFeed(world, truth, lambda b: None, GimbalDevice("unused", wire),  # type: ignore[arg-type]
                      30.0, 0, start=False)
    assert feed.frame(time.time()) is None
    assert feed.stale == 1 and not wire.sent
    feed.close()


def test_camera_render_option_gives_the_scenario_its_markers(tmp_path: Path) -> None:
    base = ["--autopilot", "ardupilot", "--out", str(tmp_path)]
    rendered = build_scenario(parse_args([*base, "--camera", "render", "--marker-size-m", "3"]))
    assert rendered.camera.render is not None and rendered.camera.render.marker_size_m == 3.0
    assert build_scenario(parse_args(base)).camera.render is None


def _q_yaw_pitch_roll(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """[w, x, y, z] of body FRD -> NED, ZYX Euler, written out here (not the bench's)."""
    cy, sy, cp, sp = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(pitch / 2), math.sin(pitch / 2)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def test_body_mount_looks_down_with_image_right_along_the_body_right() -> None:
    feed_mount = RenderFeed(_world(), _Truth(None), lambda b: None, None, 30.0, 0, start=False,
                            mount="body")
    for yaw in (0.0, math.radians(90.0), math.radians(-130.0)):
        r = body_mount_rotation(_q_yaw_pitch_roll(yaw, 0.0, 0.0), feed_mount.q_body_mount)
        np.testing.assert_allclose(r[:, 2], [0.0, 0.0, 1.0], atol=1e-12)  # optical axis down
        np.testing.assert_allclose(r[:, 0], [-math.sin(yaw), math.cos(yaw), 0.0], atol=1e-12)
        np.testing.assert_allclose(r[:, 1], [-math.cos(yaw), -math.sin(yaw), 0.0], atol=1e-12)
    # Nose down 10 deg: the axis swings 10 deg backward (toward -forward).
    r = body_mount_rotation(_q_yaw_pitch_roll(0.0, math.radians(-10.0), 0.0), feed_mount.q_body_mount)
    np.testing.assert_allclose(r[:, 2], [-math.sin(math.radians(10.0)), 0.0,
                                         math.cos(math.radians(10.0))], atol=1e-12)


def test_body_mount_frame_through_detect_with_the_autopilot_attitude(tmp_path: Path) -> None:
    world = _world()
    cam_file = tmp_path / "camera.yaml"
    cam = write_camera_file(world, cam_file, bench_zenoh_port=7001, detect_zenoh_port=7002,
                            gimbal_port=14999, bearings_key="homing/bearings", rate_hz=30.0,
                            mount="body")
    assert cam["attitude"]["source"] == "mount" and cam["mount"]["frame"] == "body"
    node, estimator, _ = _detect_node(cam_file)
    p = np.array([1.0, -0.5, -12.0])
    q = _q_yaw_pitch_roll(math.radians(-7.0), math.radians(2.0), math.radians(-1.5))
    now = time.time()
    feed = RenderFeed(world, _Truth(TruthNow(now, p, np.zeros(3), q)), lambda b: None, None,
                      30.0, 0, start=False, mount="body")
    payload = feed.frame(now)
    assert payload is not None
    estimator.on_vehicle(VehicleAttitude(boot_s=100.0, q_ned_body=q), now)
    msg = decode_image(payload)
    out = node.handle(msg.image, msg.stamp_s)
    assert out is not None
    frame = decode_bearings(out)
    want = dict(zip(world.landmark_ids, _unit_rows(np.asarray(world.landmarks_m) - p), strict=True))
    assert {d.landmark_id for d in frame.detections} == set(world.landmark_ids)
    for d in frame.detections:
        err_deg = math.degrees(math.acos(min(1.0, float(d.bearing_ned @ want[d.landmark_id]))))
        assert err_deg < 0.2, (d.landmark_id, err_deg)


def test_latency_over_takes_only_the_statuses_of_the_window() -> None:
    def st(p50: float | None, p99: float, mx: float) -> dict[str, Any]:
        return {"latency_ms": {"p50": p50, "p99": p99, "max": mx}}

    statuses = [(9.0, st(500.0, 900.0, 990.0)),  # before homing: left out
                (10.0, st(10.0, 30.0, 40.0)), (11.0, st(20.0, 60.0, 70.0)),
                (12.0, st(30.0, 50.0, 80.0)), (12.5, st(None, 0.0, 0.0)),  # no frame yet
                (13.0, {"frames": 0}), (20.0, st(700.0, 800.0, 900.0))]  # after the end
    assert latency_over(statuses, 10.0, 13.0) == {"p50_median": 20.0, "p99_max": 60.0, "max": 80.0}
    assert latency_over(statuses, 14.0, 15.0) is None


def test_slew_yaw_turns_the_shorter_way_at_most_the_rate() -> None:
    rate = math.radians(180.0)
    # 170 deg -> -170 deg is 20 deg through 180, not 340 back through 0: 9 deg in 0.05 s.
    assert math.degrees(slew_yaw(math.radians(170.0), math.radians(-170.0), 0.05, rate)) == \
        pytest.approx(179.0, abs=1e-9)
    assert math.degrees(slew_yaw(math.radians(175.0), math.radians(-170.0), 0.05, rate)) == \
        pytest.approx(-176.0, abs=1e-9)  # past 180: wrapped into (-180, 180]
    # Within reach: lands on the target.
    assert slew_yaw(0.1, 0.2, 1.0, rate) == pytest.approx(0.2, abs=1e-12)
    # Out of reach the other way: rate x dt.
    assert slew_yaw(0.0, -2.0, 0.1, rate) == pytest.approx(-math.radians(18.0), abs=1e-12)


class _ClockedWire(_Wire):
    """Keeps what is sent with the simulated time of the frame being drawn."""

    def __init__(self, clock: list[float]) -> None:
        super().__init__()
        self.clock = clock

    def send(self, data: bytes, now_s: float) -> None:
        self.sent.append((self.clock[0], data))


def test_frames_passing_over_the_vertical_keep_every_marker(tmp_path: Path) -> None:
    """At 1 m/s 5 cm beside the vertical over the landmarks' centre, the mean bearing's yaw
    turns by 150 deg within 4 frames of 30 Hz (5 frames here): an aim that followed it would spin the image by
    over 1000 deg/s, and the 8 ms exposure's blur would hide every marker in those frames
    (measured: 4 frames in a row with none). The simulated gimbal slews at most 180 deg/s, so
    each frame is sharp and, its reported attitude being the one it was drawn with, gives the
    true bearings."""
    world = _world()
    cam_file = tmp_path / "camera.yaml"
    write_camera_file(world, cam_file, bench_zenoh_port=7001, detect_zenoh_port=7002,
                      gimbal_port=14999, bearings_key="homing/bearings", rate_hz=30.0)
    node, estimator, _ = _detect_node(cam_file)
    clock = [0.0]
    wire = _ClockedWire(clock)
    truth = _Truth(None)
    feed = RenderFeed(world, truth, lambda b: None, GimbalDevice("unused", wire),  # type: ignore[arg-type]
                      30.0, 0, start=False)
    t0 = time.time() + 1.0  # after the gimbal's boot: its boot clock stays positive
    v = np.array([1.0, 0.0, 0.0])
    landmarks = np.asarray(world.landmarks_m)
    yaws = []
    for k in range(-2, 3):
        clock[0] = now = t0 + k / 30.0
        p = np.array([0.0, 0.05, -12.0]) + v * (k / 30.0)
        truth.sample = TruthNow(now, p, v)
        wire.sent.clear()
        payload = feed.frame(now)
        assert payload is not None
        assert _feed_attitude(estimator, wire) == 1
        msg = decode_image(payload)
        out = node.handle(msg.image, msg.stamp_s)
        assert out is not None
        frame = decode_bearings(out)
        assert {d.landmark_id for d in frame.detections} == set(world.landmark_ids), k
        want = dict(zip(world.landmark_ids, _unit_rows(landmarks - p), strict=True))
        for d in frame.detections:
            err_deg = math.degrees(math.acos(min(1.0, float(d.bearing_ned @ want[d.landmark_id]))))
            assert err_deg < 0.2, (k, d.landmark_id, err_deg)  # as in the still frames above
        assert feed._yaw is not None
        yaws.append(feed._yaw[1])
    steps = np.degrees(np.abs(np.diff(np.unwrap(yaws))))
    assert steps.max() <= 180.0 / 30.0 + 1e-9  # never faster than the slew limit
    feed.close()
