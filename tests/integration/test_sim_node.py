"""The ``homing sim`` process itself: clean stop on SIGINT/SIGTERM, --duration, bad input,
truth stream, and a ground station beside the companion endpoint."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from sim.autopilot.node import run
from sim.lockstep.truth import SimTruth
from sim.lockstep.world import load_world
from tests.conftest import REPO, free_port
from tests.integration.sim_process import GroundStation, sim_process, write_world

pytestmark = pytest.mark.slow

START_S = 60.0
"""How long a test waits for the sim process's first message: a hang guard, not a timing (its
start-up, Python and the MAVLink dialect imported, took over 15 s on 2 cores at load 11)."""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_sim_node_stops_cleanly_on_signal(tmp_path: Path, sig: int) -> None:
    port = free_port()
    world = write_world(tmp_path, "w", mavlink={"url": f"udpout:127.0.0.1:{port}"})
    gcs = GroundStation(port)
    try:
        with sim_process(world) as proc:
            gcs.wait("HEARTBEAT", timeout_s=START_S)

            proc.send_signal(sig)
            code = proc.wait(timeout=5)
            err = proc.stderr.read().decode() if proc.stderr else ""
    finally:
        gcs.close()

    assert code == 0
    assert "stopped at" in err


def test_sim_node_bad_world_exits_2_with_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("landmarks: {A: [1, 0, 0], B: [0, 1, 0]}\nhome: [0, 0, -5]\nstart: [1, 1]\n"
                   "bogus_key: 1\n")

    proc = subprocess.run([sys.executable, "-m", "sim.autopilot.node", str(bad)], cwd=REPO,
                          capture_output=True, timeout=30, check=False)

    lines = proc.stderr.decode().strip().splitlines()
    assert proc.returncode == 2
    assert len(lines) == 1 and "bad.yaml" in lines[0]


def test_sim_node_duration_ends_the_run_and_truth_streams(tmp_path: Path) -> None:
    port, truth_port = free_port(), free_port()
    world = write_world(tmp_path, "w", mavlink={"url": f"udpout:127.0.0.1:{port}"})
    truth = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    truth.bind(("127.0.0.1", truth_port))
    truth.settimeout(START_S)
    try:
        with sim_process(world, "--duration", "1.0", "--speedup", "2",
                         "--truth-out", f"udp:127.0.0.1:{truth_port}") as proc:
            sample = json.loads(truth.recv(65535))
            code = proc.wait(timeout=15)
    finally:
        truth.close()

    assert code == 0
    assert set(sample) >= {"t", "stamp", "position", "velocity", "camera_axis", "mode", "armed"}
    assert len(sample["position"]) == 3 and sample["mode"] == "GUIDED"


def test_sim_node_run_calls_plugins_every_physics_step(tmp_path: Path) -> None:
    port = free_port()
    world = load_world(write_world(tmp_path, "w", mavlink={"url": f"udpout:127.0.0.1:{port}"}))
    seen: list[SimTruth] = []
    stop = threading.Event()

    ap = run(world, (), 20.0, [seen.append], stop, physics_hz=100.0, duration_s=0.5)

    assert len(seen) == 50
    assert seen[-1].t_s == pytest.approx(0.5) and ap.t_s == pytest.approx(0.5)
    assert seen[0].camera_axis_ned.shape == (3,)


def test_sim_node_stop_event_ends_run_from_another_thread(tmp_path: Path) -> None:
    port = free_port()
    world = load_world(write_world(tmp_path, "w", mavlink={"url": f"udpout:127.0.0.1:{port}"}))
    stop = threading.Event()
    timer = threading.Timer(0.3, stop.set)
    timer.start()
    t0 = time.monotonic()

    ap = run(world, (), 1.0, (), stop, duration_s=600.0)

    # The stop ends a run that would last 10 minutes: it returns long before (60 s is a bound
    # any machine meets, however loaded) and its simulated clock is far short of the duration.
    assert time.monotonic() - t0 < 60.0
    assert ap.t_s < 60.0


def test_sim_node_serves_a_ground_station_beside_the_companion(tmp_path: Path) -> None:
    port, gcs_port = free_port(), free_port()
    world = write_world(tmp_path, "w", mavlink={"url": f"udpout:127.0.0.1:{port}"})
    companion, gcs = GroundStation(port, system_id=1), GroundStation(gcs_port)
    try:
        with sim_process(world, "--gcs", f"udpout:127.0.0.1:{gcs_port}"):
            companion.wait("HEARTBEAT", timeout_s=START_S)
            gcs.wait("HEARTBEAT", timeout_s=5.0)

            result = gcs.set_mode(5)
            mode_seen_by_companion = companion.wait("HEARTBEAT", custom_mode=5).custom_mode
            companion_acks = [m for m in [companion.last.get("COMMAND_ACK")] if m is not None]
    finally:
        companion.close()
        gcs.close()

    assert result == 0 and mode_seen_by_companion == 5
    assert companion_acks == []  # the ack goes back on the link the command came from
