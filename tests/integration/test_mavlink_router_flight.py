"""``homing sim`` -> mavlink-router -> ``homing fly``, with a ground station on a third router
endpoint, flown to arrival.

mavlink-router is built outside the repository (docs/hardware.md, "Building mavlink-router");
the test finds it in ``HOMING_MAVLINK_ROUTER`` (the binary's path) or on ``PATH`` as
``mavlink-routerd`` and is skipped when neither exists. Every router endpoint is a UDP
server bound to 127.0.0.1 (TCP server off), so nothing listens beyond loopback; the router
learns each peer from its first datagram. The ground station is a plain socket bound to
127.0.0.1 that sends GCS heartbeats, as MAVProxy would, and must see the autopilot's and the
companion's heartbeats and the companion's STATUSTEXTs through the router. (Measured 30-38 s
on a loaded 2-core machine, most of it the three processes' start-up; the flight from 3 m
out arrives about 8 s after HOMING.)
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import msgspec
import pytest
import yaml
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sim.demo import DemoFiles, write_inputs
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS, PERFECT_VEHICLE, REPO, free_port

pytestmark = pytest.mark.slow

START = [2.5, 1.5, -16.0]  # about 3 m from home: a short flight


def _router() -> str | None:
    env = os.environ.get("HOMING_MAVLINK_ROUTER")
    if env:
        return env if Path(env).is_file() and os.access(env, os.X_OK) else None
    return shutil.which("mavlink-routerd")


ROUTER = _router()


def _conf(ports: dict[str, int]) -> str:
    lines = ["[General]", "TcpServerPort = 0", "ReportStats = false", ""]
    for name, port in ports.items():
        lines += [f"[UdpEndpoint {name}]", "Mode = Server", "Address = 127.0.0.1",
                  f"Port = {port}", ""]
    return "\n".join(lines)


def _spawn(args: list[str], stderr: Any) -> subprocess.Popen[bytes]:
    return subprocess.Popen(args, cwd=REPO, stdout=subprocess.DEVNULL, stderr=stderr,
                            stdin=subprocess.DEVNULL)


def _end(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


class GroundStation:
    """A MAVLink 2 ground station on a loopback socket: heartbeats out, messages in."""

    def __init__(self, router_port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.target = ("127.0.0.1", router_port)
        self.mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
        self.mav.robust_parsing = True
        self.heartbeats: set[tuple[int, int]] = set()
        self.texts: list[str] = []
        self._next_hb = 0.0

    def poll(self) -> None:
        now = time.monotonic()
        if now >= self._next_hb:
            msg = self.mav.heartbeat_encode(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID,
                                            0, 0, 0)
            self.sock.sendto(msg.pack(self.mav), self.target)
            self._next_hb = now + 0.5
        while True:
            try:
                data = self.sock.recv(65536)
            except BlockingIOError:
                return
            for m in self.mav.parse_buffer(data) or []:
                if m.get_type() == "HEARTBEAT":
                    self.heartbeats.add((m.get_srcSystem(), m.get_srcComponent()))
                elif m.get_type() == "STATUSTEXT":
                    self.texts.append(str(m.text))

    def close(self) -> None:
        self.sock.close()


@pytest.mark.skipif(ROUTER is None, reason="mavlink-router not built: set HOMING_MAVLINK_ROUTER "
                    "to mavlink-routerd's path (docs/hardware.md, 'Building mavlink-router')")
def test_fly_through_mavlink_router_to_arrival_with_a_ground_station(tmp_path: Path) -> None:
    assert ROUTER is not None
    world = load_world(CONFIGS / "worlds" / "default.yaml",
                       overrides={"start": START, "vehicle": PERFECT_VEHICLE})
    files = DemoFiles(tmp_path, tmp_path / "world.yaml", tmp_path / "mission.yaml",
                      tmp_path / "flight.jsonl", None, None)
    ports = {"autopilot": free_port(), "companion": free_port(), "groundstation": free_port()}
    zen, zen_fly = free_port(socket.SOCK_STREAM), free_port(socket.SOCK_STREAM)
    # The simulator sends to the router's autopilot endpoint (udpout); the companion, instead
    # of listening for the autopilot, sends to the router's companion endpoint.
    write_inputs(world, files, ports["autopilot"], zen, zen_fly)
    mission = yaml.safe_load(files.mission.read_text(encoding="utf-8"))
    mission["mavlink"]["url"] = f"udpout:127.0.0.1:{ports['companion']}"
    files.mission.write_text(yaml.safe_dump(mission, sort_keys=False), encoding="utf-8")
    conf = tmp_path / "router.conf"
    conf.write_text(_conf(ports), encoding="utf-8")

    gcs = GroundStation(ports["groundstation"])
    errs = {n: (tmp_path / f"{n}.err").open("w") for n in ("router", "sim", "fly")}
    router = _spawn([ROUTER, "-c", str(conf)], errs["router"])
    sim = fly = None
    status = None
    try:
        time.sleep(0.3)  # the router binds its endpoints before the peers send
        sim = _spawn([sys.executable, "-m", "companion.cli", "sim", str(files.world)], errs["sim"])
        fly = _spawn([sys.executable, "-m", "companion.cli", "fly", str(files.mission),
                      "--log", str(files.log)], errs["fly"])
        deadline = time.monotonic() + 45.0
        while time.monotonic() < deadline and fly.poll() is None:
            gcs.poll()
            time.sleep(0.05)
        status = fly.poll()
        end = time.monotonic() + 1.5  # the hand-over's texts and heartbeats still arrive
        while time.monotonic() < end:
            gcs.poll()
            time.sleep(0.05)
    finally:
        for proc in (fly, sim, router):
            if proc is not None:
                _end(proc)
        gcs.close()
        for f in errs.values():
            f.close()

    fly_err = (tmp_path / "fly.err").read_text()
    assert status == 0, f"homing fly did not arrive (status {status}): {fly_err[-2000:]}"
    assert "Traceback" not in fly_err
    records = [msgspec.json.decode(line) for line in files.log.read_text().splitlines()]
    states = [r["to"] for r in records if r["kind"] == "event" and r.get("event") == "state"]
    assert "HOMING" in states and "ARRIVED" in states, states
    # The ground station, on its own router endpoint, saw both the autopilot and the companion.
    assert (1, 1) in gcs.heartbeats, gcs.heartbeats
    assert any(comp == mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER for _, comp in gcs.heartbeats), \
        gcs.heartbeats
    assert any(t.startswith("homing: HOMING") for t in gcs.texts), gcs.texts
    assert any(t.startswith("homing: ARRIVED") for t in gcs.texts), gcs.texts
