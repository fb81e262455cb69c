"""A secured vehicle end to end (issue 22 section 3): ``homing sim`` and ``homing fly`` as
real processes, the camera's bearings over mutual TLS with access control (only the
certificate named camera may publish them), MAVLink 2 signed both ways with a key from
``homing keygen``. The companion flies to arrival. (Intruders are refused in
test_zenoh_security.py with the companion's own bus; a second process flight with a rogue
camera would double this file's ~20-30 s for no new code path.)"""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from companion.certs import make_certs, write_signing_key
from sim.lockstep.scenarios import random_starts
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS, REPO, free_port

pytestmark = [pytest.mark.timeout(120),
              pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl")]

FLIGHT_TIMEOUT_S = 60.0
"""Generous: start-up and a flight from 3-4 m take 20-30 s of wall time on a loaded
2-core machine."""


def tls(d: Path, ca: Path, name: str) -> dict[str, str]:
    return {"ca": str(ca / "ca.pem"), "cert": str(d / f"{name}.pem"), "key": str(d / f"{name}.key")}


def write_files(tmp: Path, camera_pki: Path, pki: Path) -> tuple[Path, Path, Path]:
    """World (the sim: autopilot + TLS camera) and mission (the companion) on free ports."""
    key = tmp / "mavlink.key"
    write_signing_key(key)
    mav, zen = free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_STREAM)
    world_path = CONFIGS / "worlds" / "default.yaml"
    start = random_starts(load_world(world_path), 1, seed=3, min_dist_m=3.0, max_dist_m=4.0)[0]
    mission = yaml.safe_load((CONFIGS / "missions" / "default.yaml").read_text())
    mission["mavlink"].update({"url": f"udpin:127.0.0.1:{mav}", "signing_key_file": str(key)})
    mission["zenoh"].update({"connect": [f"tls/127.0.0.1:{zen}"], "listen": [],
                             "tls": tls(pki, pki, "companion"),
                             "access_control": {"bearings_from": ["camera"]}})
    (tmp / "mission.yaml").write_text(yaml.safe_dump(mission))
    world = yaml.safe_load(world_path.read_text())
    world.update({"mission": str(tmp / "mission.yaml"), "start": [float(x) for x in start]})
    world["mavlink"] = {**world.get("mavlink", {}), "url": f"udpout:127.0.0.1:{mav}"}
    world["zenoh"] = {"listen": [f"tls/127.0.0.1:{zen}"], "connect": [],
                      "tls": tls(camera_pki, pki, "camera")}
    (tmp / "world.yaml").write_text(yaml.safe_dump(world))
    return tmp / "world.yaml", tmp / "mission.yaml", key


def read_log(log: Path) -> list[dict[str, Any]]:
    if not log.exists():
        return []
    lines = log.read_text().splitlines()
    return [json.loads(line) for line in lines]


def run_flight(tmp: Path, camera_pki: Path, pki: Path) -> tuple[int | None, list[Any], str]:
    """Both processes; wait for the companion to exit, stop both. Returns the companion's
    exit code (None if it was still running at the timeout), its flight log records and its
    stderr."""
    world, mission, key = write_files(tmp, camera_pki, pki)
    log = tmp / "flight.jsonl"
    cmd = [sys.executable, "-m", "companion.cli"]
    with (tmp / "sim.err").open("w") as sim_err, (tmp / "fly.err").open("w") as fly_err:
        sim = subprocess.Popen([*cmd, "sim", str(world), "--signing-key", str(key)],
                               cwd=REPO, stdout=subprocess.DEVNULL, stderr=sim_err)
        fly = subprocess.Popen([*cmd, "fly", str(mission), "--log", str(log)],
                               cwd=REPO, stdout=subprocess.DEVNULL, stderr=fly_err)
        end = time.monotonic() + FLIGHT_TIMEOUT_S
        try:
            while fly.poll() is None and sim.poll() is None and time.monotonic() < end:
                time.sleep(0.1)  # a simulator that died (e.g. its TLS listener) ends the wait
            code = fly.poll()
        finally:
            for proc in (fly, sim):
                if proc.poll() is None:
                    proc.terminate()
                    try:
                        proc.wait(timeout=5)
                    except subprocess.TimeoutExpired:
                        proc.kill()
                        proc.wait()
    return code, read_log(log), (tmp / "fly.err").read_text()


def transitions(records: list[dict[str, Any]]) -> list[tuple[str, str, str]]:
    return [(r["from"], r["to"], r["reason"]) for r in records
            if r.get("kind") != "tick" and r.get("event") == "state"]


def test_tls_camera_and_signed_mavlink_fly_to_arrival(tmp_path: Path) -> None:
    pki = tmp_path / "pki"
    make_certs(pki, ["companion", "camera"])
    code, records, err = run_flight(tmp_path, pki, pki)

    assert code == 0, err + (tmp_path / "sim.err").read_text()
    assert ("HOMING", "ARRIVED", "arrived") in transitions(records), err
    assert "authenticated as camera" in err  # the companion logged the peer it admitted
