"""The camera's Zenoh peer restarts (its session closed, a new one opened on the same port):
the companion's bus, which connects to it, reconnects and the bearings flow again.

Real Zenoh sessions on loopback; the camera is the simulator's node with a world
``zenoh_restart`` fault, driven on the wall clock.
"""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest

from companion.config import ZenohConfig
from companion.core.measurement import bearings_from, mean_bearing
from companion.io.zenoh_bus import ZenohBus
from sim.camera.node import CameraNode
from sim.lockstep.truth import SimTruth
from sim.lockstep.world import build_world
from tests.conftest import CONFIGS, free_port

pytestmark = pytest.mark.timeout(60)

DOWN_AT_S, DOWN_FOR_S = 1.5, 1.0


def test_bearings_flow_again_after_the_camera_peer_restarts() -> None:
    port = free_port(socket.SOCK_STREAM)
    world = build_world({
        "landmarks": {"A": [5, -8, 0], "B": [4, 9, 0], "C": [-10, 1, 0]},
        "home": [0, 0, -15], "start": [0, 0, -15],
        "camera": {"noise_deg": 0.0, "dropout": 0.0, "latency_ms": 0},
        "zenoh": {"listen": [f"tcp/127.0.0.1:{port}"]},
        "faults": [{"kind": "zenoh_restart", "at_s": DOWN_AT_S, "duration_s": DOWN_FOR_S}],
    }, "test-world", CONFIGS / "worlds")
    position = np.array([3.0, 2.0, -16.0])
    axis = mean_bearing(bearings_from(position, world.landmarks_m))
    node = CameraNode(world, np.random.default_rng(0))
    # The companion's side: a peer connecting to the camera (the mission's zenoh section).
    bus = ZenohBus(ZenohConfig(connect=[f"tcp/127.0.0.1:{port}"], listen=[],
                               bearings_key=world.mission.zenoh.bearings_key))
    before = after = 0
    seq = 0
    try:
        start = time.monotonic()
        # Until 30 frames (1 s at 30 Hz) came after the restart, or 40 s on a loaded machine.
        while after < 30 and (elapsed := time.monotonic() - start) < 40.0:
            node(SimTruth(t_s=elapsed, stamp_s=time.time(), position_m=position,
                          velocity_m_s=np.zeros(3), camera_axis_ned=axis))
            got = bus.latest_bearings()
            if got is not None and got.seq > seq:
                seq = got.seq
                if elapsed < DOWN_AT_S:
                    before += 1
                elif elapsed >= DOWN_AT_S + DOWN_FOR_S:
                    after += 1
            time.sleep(0.005)
        sessions = node.sessions_opened
    finally:
        bus.close()
        node.close()
    assert before > 0  # flowing before the restart
    assert sessions == 2  # the camera's session was closed and a new one opened
    assert after >= 30  # and the companion's subscription gets them again
