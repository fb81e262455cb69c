"""Camera node without Zenoh: rate, latency, stamps, faults, frame kinds."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from companion.errors import ConfigError
from companion.protocol.bearing_codec import decode_bearings, quaternion_matrix
from sim.camera.node import CameraNode, q_ned_camera
from sim.lockstep.truth import SimTruth
from sim.lockstep.world import World, build_world
from tests.conftest import CONFIGS

T0_UNIX = 1765540000.0
PHYSICS_HZ = 200


def world(**over: Any) -> World:
    raw: dict[str, Any] = {
        "landmarks": {"A": [5, -8, 0], "B": [4, 9, 0], "C": [-10, 1, 0]},
        "home": [0, 0, -15],
        "start": [0, 0, -15],
        "camera": {"rate_hz": 30, "latency_ms": 20, "dropout": 0.0, "noise_deg": 0.0},
    }
    raw.update(over)
    return build_world(raw, "test-world", CONFIGS / "worlds")


def truth(step: int, w: World) -> SimTruth:
    t = step / PHYSICS_HZ
    return SimTruth(t_s=t, stamp_s=T0_UNIX + t, position_m=w.home_m, velocity_m_s=np.zeros(3),
                    camera_axis_ned=np.array([0.0, 0.0, 1.0]))


def fly(node: CameraNode, w: World, seconds: float) -> None:
    for step in range(int(seconds * PHYSICS_HZ) + 1):
        node(truth(step, w))


def test_camera_node_publishes_at_rate_with_capture_stamps() -> None:
    w = world()
    out: list[bytes] = []
    node = CameraNode(w, np.random.default_rng(0), publish=out.append)

    fly(node, w, 1.0)

    frames = [decode_bearings(p) for p in out]
    stamps = np.array([f.stamp_s for f in frames]) - T0_UNIX
    assert 29 <= len(frames) <= 31
    assert np.all(np.diff(stamps) == pytest.approx(1 / 30, abs=1 / PHYSICS_HZ))
    assert {d.landmark_id for d in frames[0].detections} == {"A", "B", "C"}
    np.testing.assert_allclose(frames[0].detections[0].bearing_ned,
                               node.camera.truth(w.home_m)[0], atol=1e-12)


def test_camera_node_delays_delivery_by_latency() -> None:
    w = world()
    out: list[tuple[float, bytes]] = []
    holder: dict[str, float] = {}
    node = CameraNode(w, np.random.default_rng(0),
                      publish=lambda p: out.append((holder["t"], p)))

    for step in range(PHYSICS_HZ):
        holder["t"] = step / PHYSICS_HZ
        node(truth(step, w))

    delays = [t - (decode_bearings(p).stamp_s - T0_UNIX) for t, p in out]
    assert min(delays) >= 0.02 - 1e-6  # UNIX stamps carry ~0.2 us of float rounding
    assert max(delays) <= 0.02 + 1 / PHYSICS_HZ + 1e-6


def test_camera_node_camera_off_fault_stops_frames_in_window() -> None:
    w = world(faults=[{"kind": "camera_off", "at_s": 0.5, "duration_s": 0.3}])
    out: list[bytes] = []
    node = CameraNode(w, np.random.default_rng(0), publish=out.append)

    fly(node, w, 1.5)

    stamps = [round(decode_bearings(p).stamp_s - T0_UNIX, 4) for p in out]
    assert not [s for s in stamps if 0.5 <= s < 0.8]
    assert [s for s in stamps if s < 0.5] and [s for s in stamps if s >= 0.8]


def test_camera_node_occlude_fault_hides_one_landmark() -> None:
    w = world(faults=[{"kind": "occlude", "at_s": 0.2, "duration_s": 0.5, "landmark": "B"}])
    out: list[bytes] = []
    node = CameraNode(w, np.random.default_rng(0), publish=out.append)

    fly(node, w, 1.0)

    for f in map(decode_bearings, out):
        ids = {d.landmark_id for d in f.detections}
        inside = 0.2 <= round(f.stamp_s - T0_UNIX, 4) < 0.7
        assert ids == ({"A", "C"} if inside else {"A", "B", "C"})


def test_camera_node_camera_frame_kind_decodes_to_same_ned() -> None:
    w = world()
    ned: list[bytes] = []
    cam: list[bytes] = []
    ned_node = CameraNode(w, np.random.default_rng(1), publish=ned.append)
    ned_node.latency_s = 0.0
    ned_node(truth(0, w))
    node = CameraNode(w, np.random.default_rng(1), publish=cam.append, frame_kind="camera")
    node.latency_s = 0.0

    node(truth(0, w))

    a, b = decode_bearings(cam[0]), decode_bearings(ned[0])
    assert b'"camera"' in cam[0] and b'"ned"' in ned[0]
    np.testing.assert_allclose([d.bearing_ned for d in a.detections],
                               [d.bearing_ned for d in b.detections], atol=1e-12)
    np.testing.assert_allclose([d.bearing_ned for d in a.detections],
                               node.camera.truth(w.home_m), atol=1e-12)
    assert a.stamp_s == T0_UNIX


def test_q_ned_camera_level_north_camera() -> None:
    q = q_ned_camera(np.array([1.0, 0.0, 0.0]))

    np.testing.assert_allclose(np.abs(q), [0.5, 0.5, 0.5, 0.5], atol=1e-12)


def test_q_ned_camera_maps_optical_axis_to_axis() -> None:
    axis = np.array([0.3, -0.4, 0.8])
    axis /= np.linalg.norm(axis)

    r = quaternion_matrix(q_ned_camera(axis))

    np.testing.assert_allclose(r @ [0.0, 0.0, 1.0], axis, atol=1e-12)
    assert abs((r @ [1.0, 0.0, 0.0])[2]) < 1e-12  # image x stays horizontal: no roll
    assert math.isclose(float(np.linalg.det(r)), 1.0, abs_tol=1e-12)


def test_camera_node_rejects_planar_world() -> None:
    w = build_world({"landmarks": {"A": [0, 0], "B": [0, 3], "C": [-1, 1.5]}, "home": [2, 1],
                     "start": [9, 6], "camera": {"fov_deg": 100}}, "planar", CONFIGS / "worlds")

    with pytest.raises(ConfigError):
        CameraNode(w, np.random.default_rng(0), publish=lambda p: None)
