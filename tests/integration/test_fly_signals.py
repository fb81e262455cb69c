"""``homing fly`` itself on SIGINT and SIGTERM: a real companion process flying ``homing sim``.

The pure supervisor's STOPPING rules and the sim node's own signals are tested elsewhere; this
is the process: its signal handlers, the loop that turns the request into zero-velocity
setpoints (CONTRACT section 6: never end on an acceleration), and the exit status after the
stop: 128 + the signal (130 for SIGINT, 143 for SIGTERM, the shell's convention; issue 20).
The companion is stopped mid-flight, 2 s into HOMING, far from home; the truth the sim
streams shows the vehicle braking under the stop setpoints.
(Measured 19 s for both signals on a loaded machine.)
"""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from sim.demo import DemoFiles, write_inputs
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS, REPO, free_port

pytestmark = pytest.mark.slow

START = [10.0, 6.0, -20.0]  # 12.5 m from home: still flying fast when the signal comes


def _records(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            break  # the line being written
    return out


def _drain_truth(sock: socket.socket, truth: list[dict[str, Any]]) -> None:
    while True:
        try:
            truth.append(json.loads(sock.recv(65536)))
        except BlockingIOError:
            return


def _spawn(args: list[str], stderr: Any) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-m", "companion.cli", *args], cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=stderr, stdin=subprocess.DEVNULL)


def _end(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_fly_stops_with_zero_velocity_setpoints_and_exits_128_plus_signal(tmp_path: Path,
                                                                      sig: int) -> None:
    world = load_world(CONFIGS / "worlds" / "default.yaml", overrides={"start": START})
    files = DemoFiles(tmp_path, tmp_path / "world.yaml", tmp_path / "mission.yaml",
                      tmp_path / "flight.jsonl", None, None)
    mav, zen, zen_fly = free_port(), free_port(socket.SOCK_STREAM), free_port(socket.SOCK_STREAM)
    write_inputs(world, files, mav, zen, zen_fly)
    truth_port = free_port()
    truth_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    truth_sock.bind(("127.0.0.1", truth_port))
    truth_sock.setblocking(False)
    truth: list[dict[str, Any]] = []
    with (tmp_path / "sim.err").open("w") as sim_err, (tmp_path / "fly.err").open("w") as fly_err:
        sim = _spawn(["sim", str(files.world), "--truth-out", f"udp:127.0.0.1:{truth_port}"],
                     sim_err)
        fly = _spawn(["fly", str(files.mission), "--log", str(files.log)], fly_err)
        try:
            homing_since = None
            deadline = time.monotonic() + 30.0
            while time.monotonic() < deadline and fly.poll() is None:
                time.sleep(0.1)
                _drain_truth(truth_sock, truth)
                ticks = [r for r in _records(files.log) if r["kind"] == "tick"]
                if homing_since is None and ticks and ticks[-1]["state"] == "HOMING":
                    homing_since = time.monotonic()
                if homing_since is not None and time.monotonic() - homing_since >= 2.0 and \
                        ticks[-1]["state"] == "HOMING":
                    break
            assert homing_since is not None, f"never HOMING: {(tmp_path / 'fly.err').read_text()}"
            _drain_truth(truth_sock, truth)
            speed_at_signal = _speed(truth[-1])
            n_truth = len(truth)
            fly.send_signal(sig)
            status = fly.wait(timeout=8.0)
            time.sleep(0.5)
            _drain_truth(truth_sock, truth)
        finally:
            _end(fly)
            _end(sim)
            truth_sock.close()

    records = _records(files.log)
    changes = [(r["from"], r["to"], r["reason"]) for r in records
               if r["kind"] == "event" and r["event"] == "state"]
    stopping = [r for r in records if r["kind"] == "tick" and r["state"] == "STOPPING"]
    assert status == 128 + sig, (tmp_path / "fly.err").read_text()
    assert "Traceback" not in (tmp_path / "fly.err").read_text()
    # Signalled in HOMING; on a loaded machine a camera frame late by more than the tracker's
    # hold can put it in HOLD (also flying, also stop setpoints) in the tick the signal lands.
    into_stop = [c for c in changes if c[1] == "STOPPING"]
    assert len(into_stop) == 1 and into_stop[0][0] in ("HOMING", "HOLD"), changes
    assert into_stop[0][2] == "stop requested"
    assert changes[-1][1] == "DONE" and changes[-1][2] == "stopped"
    assert stopping and all(t["action"] == "stop" for t in stopping)
    last = [r for r in records if r["kind"] == "tick"][-1]
    assert last["action"] != "accel"
    assert records[-1]["kind"] == "event" and records[-1]["event"] == "stop"
    # The autopilot took the stop setpoints: the vehicle, flying at speed, brakes.
    assert speed_at_signal > 1.0
    assert min(_speed(t) for t in truth[n_truth:]) < 0.5 * speed_at_signal


def _speed(truth: dict[str, Any]) -> float:
    return float(sum(c * c for c in truth["velocity"]) ** 0.5)
