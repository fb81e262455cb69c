"""Camera node over real Zenoh on loopback: frames decoded and tracked by the companion side."""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest

from companion.config import ZenohConfig
from companion.core.measurement import bearings_from, mean_bearing
from companion.core.tracker import BearingTracker
from companion.io.zenoh_bus import ZenohBus
from sim.camera.node import CameraNode
from sim.lockstep.truth import SimTruth
from sim.lockstep.world import build_world
from tests.conftest import CONFIGS, free_port

pytestmark = pytest.mark.timeout(60)


@pytest.mark.parametrize("frame_kind", ["ned", "camera"])
def test_camera_node_frames_decoded_by_bus_subscriber(frame_kind: str) -> None:
    port = free_port(socket.SOCK_STREAM)
    world = build_world(
        {
            "landmarks": {"A": [5, -8, 0], "B": [4, 9, 0], "C": [-10, 1, 0]},
            "home": [0, 0, -15],
            "start": [0, 0, -15],
            "camera": {"noise_deg": 0.0, "dropout": 0.0},
            "zenoh": {"listen": [f"tcp/127.0.0.1:{port}"]},
        },
        "test-world",
        CONFIGS / "worlds",
    )
    key = world.mission.zenoh.bearings_key
    position = np.array([3.0, 2.0, -16.0])
    axis = mean_bearing(bearings_from(position, world.landmarks_m))  # the gimbal rule
    node = CameraNode(world, np.random.default_rng(0), frame_kind=frame_kind)  # type: ignore[arg-type]
    bus = ZenohBus(ZenohConfig(connect=[f"tcp/127.0.0.1:{port}"], listen=[], bearings_key=key))
    tracker = BearingTracker(world.mission.landmark_ids, noise_deg=0.3)
    try:
        seq = 0
        start = time.monotonic()
        # Until 45 frames (1.5 s at 30 Hz) are out, however long a loaded machine takes.
        while node.published < 45 and (elapsed := time.monotonic() - start) < 60.0:
            node(SimTruth(t_s=elapsed, stamp_s=time.time(), position_m=position,
                          velocity_m_s=np.zeros(3), camera_axis_ned=axis))
            got = bus.latest_bearings()
            if got is not None and got.seq > seq:
                seq = got.seq
                tracker.update(got.value)
            time.sleep(0.005)
        got = bus.latest_bearings()
    finally:
        bus.close()
        node.close()

    assert node.published >= 45
    assert bus.bearings is not None and bus.bearings.rejected == 0
    assert got is not None
    truth = dict(zip(world.landmark_ids, node.camera.truth(position), strict=True))
    assert {d.landmark_id for d in got.value.detections} == set(world.landmark_ids)
    for det in got.value.detections:
        np.testing.assert_allclose(det.bearing_ned, truth[det.landmark_id], atol=1e-9)
    assert 0.015 < got.received_s - got.value.stamp_s < 0.5  # stamped at capture, sent later
    est = tracker.estimate(got.value.stamp_s)
    assert est.landmark_ids == world.mission.landmark_ids
