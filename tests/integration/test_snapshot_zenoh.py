"""``homing snapshot`` as a process over real Zenoh on loopback, fed by the camera simulator.

A :class:`sim.camera.node.CameraNode` (30 Hz, the default world's noise, dropouts and
latency) listens on a free TCP port; the snapshot process connects to it with
``--connect``, multicast scouting off on both sides.
"""

from __future__ import annotations

import math
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import yaml

from companion.core.measurement import bearings_from, mean_bearing
from companion.core.types import FloatArray
from sim.camera.node import CameraNode
from sim.lockstep.truth import SimTruth
from sim.lockstep.world import World, load_world
from tests.conftest import CONFIGS, REPO, free_port

pytestmark = pytest.mark.timeout(60)

SNAPSHOT = [sys.executable, "-c", "from companion.snapshot import _main; raise SystemExit(_main())"]
PHYSICS_HZ = 200


@contextmanager
def camera(world: World, path_m: Callable[[float], FloatArray]) -> Iterator[CameraNode]:
    """A camera node publishing from ``path_m(t_s)`` on a thread until the block ends."""
    node = CameraNode(world, np.random.default_rng(7))
    stop = threading.Event()

    def run() -> None:
        start = time.monotonic()
        while not stop.is_set():
            t = time.monotonic() - start
            position = path_m(t)
            axis = mean_bearing(bearings_from(position, world.landmarks_m))  # the gimbal rule
            node(SimTruth(t_s=t, stamp_s=time.time(), position_m=position,
                          velocity_m_s=np.zeros(3), camera_axis_ned=axis))
            stop.wait(1.0 / PHYSICS_HZ)

    thread = threading.Thread(target=run, name="camera-node", daemon=True)
    thread.start()
    try:
        yield node
    finally:
        stop.set()
        thread.join(5.0)
        node.close()


def run_snapshot(*args: str) -> subprocess.CompletedProcess[str]:
    proc = subprocess.Popen([*SNAPSHOT, *args], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def stale_mission(tmp_path: Path) -> Path:
    """The default mission with wrong home bearings (an old snapshot) and custom gains."""
    raw = yaml.safe_load((CONFIGS / "missions" / "default.yaml").read_text())
    raw["home"]["bearings"] = {"A": [0.3, -0.4, 0.866], "B": [0.2, 0.45, 0.87],
                               "C": [-0.5, 0.1, 0.86]}
    raw["control"]["accel_gain"] = 2.0
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def angle_deg(a: FloatArray, b: FloatArray) -> float:
    a, b = np.asarray(a) / np.linalg.norm(a), np.asarray(b) / np.linalg.norm(b)
    return math.degrees(math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b)))


def world_on(port: int, camera_side: str = "listen") -> World:
    return load_world(CONFIGS / "worlds" / "default.yaml",
                      {"zenoh": {camera_side: [f"tcp/127.0.0.1:{port}"]}})


@pytest.mark.parametrize(("camera_side", "snapshot_side"),
                         [("listen", "--connect"), ("connect", "--listen")])
def test_snapshot_at_home_writes_truth_bearings(tmp_path: Path, camera_side: str,
                                                snapshot_side: str) -> None:
    port = free_port(socket.SOCK_STREAM)
    world = world_on(port, camera_side)
    path = stale_mission(tmp_path)
    before = yaml.safe_load(path.read_text())

    with camera(world, lambda t: world.home_m) as node:
        done = run_snapshot("--out", str(path), "--seconds", "2",
                            snapshot_side, f"tcp/127.0.0.1:{port}")

    assert done.returncode == 0, done.stderr
    assert node.published >= 10  # the camera ran through the snapshot (its rate is the machine's)
    after = yaml.safe_load(path.read_text())
    assert list(after) == list(before)
    assert {k: v for k, v in after.items() if k != "home"} == \
        {k: v for k, v in before.items() if k != "home"}  # zenoh section: the flag is not written
    truth = dict(zip(world.mission.landmark_ids, world.mission.home_bearings, strict=True))
    assert set(after["home"]["bearings"]) == set(truth)
    for lid, u in truth.items():
        assert angle_deg(after["home"]["bearings"][lid], u) < 0.2
    assert "spread_deg" in done.stdout and "wrote landmarks and home.bearings" in done.stdout
    assert "listening:" in done.stdout


def test_snapshot_of_moving_vehicle_refused_file_untouched(tmp_path: Path) -> None:
    port = free_port(socket.SOCK_STREAM)
    world = world_on(port)
    path = stale_mission(tmp_path)
    before = path.read_bytes()
    velocity_m_s = np.array([1.0, 0.5, 0.0])

    with camera(world, lambda t: world.home_m + velocity_m_s * t):
        done = run_snapshot("--out", str(path), "--seconds", "2",
                            "--connect", f"tcp/127.0.0.1:{port}")

    assert done.returncode == 1, done.stdout + done.stderr
    assert "refused" in done.stderr and "not steady" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["mission.yaml"]
