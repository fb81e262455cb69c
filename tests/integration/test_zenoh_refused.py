"""The companion counts and reports the Zenoh connections it refuses (issue 22 section 3);
``homing detect`` too, where the camera's node is the one that listens.

``homing fly`` as a real process, listening on a ``tls/`` endpoint with mutual TLS and
user-password authentication; no autopilot (it waits for one, publishing its status).
A legitimate ground station (the CA's certificate, a user of the dictionary) reads the status.
Three intruders try in turn: one with a certificate of another CA (a refused TLS handshake),
one with a good certificate and a wrong password (a refused session), one with no
certificate at all. The status's
``zenoh_refused`` must grow with each, the companion must say so on stderr and in its flight
log, and neither intruder ever opens a link.
"""

from __future__ import annotations

import json
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import pytest
import yaml

from companion.certs import make_certs
from companion.config import ZenohAuth, ZenohConfig, ZenohTls
from companion.io.zenoh_bus import LatestSubscriber, ZenohBus
from companion.protocol.bearing_codec import StatusMessage, decode_status
from tests.conftest import CONFIGS, REPO, free_port

pytestmark = [pytest.mark.timeout(120),
              pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl")]

STATUS = "homing/status"


def wait_for(pred: Callable[[], bool], timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.05)
    return pred()


def homing(stack: ExitStack, err: Path, *args: str) -> subprocess.Popen[bytes]:
    """``homing ARGS`` as a process, its stderr in ``err``; ended by ``stack`` (SIGINT, then
    kill)."""
    out = err.open("w")
    stack.callback(out.close)
    proc = subprocess.Popen([sys.executable, "-m", "companion.cli", *args], cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=out)
    stack.callback(stop, proc)
    return proc


def stop(proc: subprocess.Popen[bytes]) -> None:
    """SIGINT (the commands' clean stop), then kill after 15 s."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture
def stack() -> Iterator[ExitStack]:
    with ExitStack() as s:
        yield s


def test_refused_tls_and_password_peers_are_counted_told_and_never_linked(
        tmp_path: Path, stack: ExitStack) -> None:
    good, rogue = tmp_path / "pki", tmp_path / "rogue"
    make_certs(good, ["companion", "ground"])
    make_certs(rogue, ["ground"])  # the same common name, another CA
    users = tmp_path / "users.txt"
    users.write_text("ground:good-password\n")
    port = free_port(socket.SOCK_STREAM)
    mission = yaml.safe_load((CONFIGS / "missions" / "default.yaml").read_text())
    mission["mavlink"]["url"] = f"udpin:127.0.0.1:{free_port()}"  # nobody there: WAIT_LINK
    mission["zenoh"].update({
        "connect": [], "listen": [f"tls/127.0.0.1:{port}"],
        "tls": {"ca": str(good / "ca.pem"), "cert": str(good / "companion.pem"),
                "key": str(good / "companion.key")},
        "auth": {"user": "companion", "password": "x", "dictionary_file": str(users)}})
    (tmp_path / "mission.yaml").write_text(yaml.safe_dump(mission))
    log = tmp_path / "flight.jsonl"
    fly = homing(stack, tmp_path / "fly.err", "fly", str(tmp_path / "mission.yaml"), "--log",
                 str(log))

    def peer(pki: Path, password: str) -> ZenohBus:
        bus = ZenohBus(ZenohConfig(
            mode="peer", connect=[f"tls/127.0.0.1:{port}"], listen=[], status_key=STATUS,
            tls=ZenohTls(ca=str(good / "ca.pem"), cert=str(pki / "ground.pem"),
                         key=str(pki / "ground.key")),
            auth=ZenohAuth(user="ground", password=password)), subscribe_bearings=False)
        stack.callback(bus.close)
        return bus

    ground = peer(good, "good-password")
    status: LatestSubscriber[StatusMessage] = ground.subscribe(STATUS, decode_status)

    def refused() -> int:
        got = status.latest()
        return -1 if got is None else int(got.value.extra["zenoh_refused"])

    assert wait_for(lambda: refused() >= 0, 60.0), "no status from the companion"
    assert refused() == 0  # the ground station itself was admitted

    tls_intruder = peer(rogue, "good-password")
    assert wait_for(lambda: refused() >= 1, 20.0), "the rogue certificate was not counted"
    tls_intruder.peers.poll()
    assert tls_intruder.peers.opened == 0
    tls_intruder.close()
    time.sleep(0.5)  # its last attempt lands
    after_tls = refused()

    password_intruder = peer(good, "wrong-password")
    assert wait_for(lambda: refused() > after_tls, 20.0), "the wrong password was not counted"
    password_intruder.peers.poll()
    assert password_intruder.peers.opened == 0
    password_intruder.close()
    time.sleep(0.5)
    after_password = refused()

    # No certificate at all (TLS that only checks the listener), the right password.
    bare = ZenohBus(ZenohConfig(
        mode="peer", connect=[f"tls/127.0.0.1:{port}"], listen=[], status_key=STATUS,
        tls=ZenohTls(ca=str(good / "ca.pem"), mutual=False),
        auth=ZenohAuth(user="ground", password="good-password")), subscribe_bearings=False)
    stack.callback(bare.close)
    assert wait_for(lambda: refused() > after_password, 20.0), "no certificate was not counted"
    bare.peers.poll()
    assert bare.peers.opened == 0
    bare.close()
    ground.peers.poll()
    assert ground.peers.opened == 1  # the ground station's one link, to the companion

    stop(fly)
    assert fly.returncode == 130
    text = (tmp_path / "fly.err").read_text()
    assert "zenoh refused a connection (TLS handshake: invalid peer certificate" in text, text
    records: list[dict[str, Any]] = [json.loads(x) for x in log.read_text().splitlines()]
    events = [r for r in records if r.get("event") == "zenoh_refused"]
    assert sum(e["attempts"] for e in events) >= 3, events


def test_homing_detect_counts_the_connections_it_refuses(tmp_path: Path, stack: ExitStack) -> None:
    """The camera listens (docs/security.md section 2) with mutual TLS; a peer with another
    CA's certificate is refused, and the detector's own status says so. No frames are needed:
    the detector publishes its status while it waits for them."""
    pytest.importorskip("cv2")
    good, rogue = tmp_path / "pki", tmp_path / "rogue"
    make_certs(good, ["camera", "ground"])
    make_certs(rogue, ["ground"])
    port = free_port(socket.SOCK_STREAM)
    camera = {
        "source": "zenoh:test/camera/image",
        "calibration": {"width": 640, "height": 480,
                        "camera_matrix": [[240, 0, 319.5], [0, 240, 239.5], [0, 0, 1]]},
        "markers": {"ids": {0: "A", 1: "B"}},
        "attitude": {"source": "frame"},
        "zenoh": {"connect": [], "listen": [f"tls/127.0.0.1:{port}"],
                  "tls": {"ca": str(good / "ca.pem"), "cert": str(good / "camera.pem"),
                          "key": str(good / "camera.key")}}}
    (tmp_path / "camera.yaml").write_text(yaml.safe_dump(camera))
    det = homing(stack, tmp_path / "detect.err", "detect", str(tmp_path / "camera.yaml"),
                 "--duration", "100")

    def peer(pki: Path) -> ZenohBus:
        bus = ZenohBus(ZenohConfig(
            mode="peer", connect=[f"tls/127.0.0.1:{port}"], listen=[],
            tls=ZenohTls(ca=str(good / "ca.pem"), cert=str(pki / "ground.pem"),
                         key=str(pki / "ground.key"))), subscribe_bearings=False)
        stack.callback(bus.close)
        return bus

    ground = peer(good)
    status = ground.subscribe("homing/detect/status", json.loads)

    def refused() -> int:
        got = status.latest()
        return -1 if got is None else int(got.value["zenoh_refused"])

    assert wait_for(lambda: refused() >= 0, 60.0), "no status from homing detect"
    assert refused() == 0
    intruder = peer(rogue)
    assert wait_for(lambda: refused() >= 1, 20.0), "the rogue certificate was not counted"
    intruder.peers.poll()
    assert intruder.peers.opened == 0
    stop(det)
    assert det.returncode == 0
    assert "zenoh refused a connection (TLS handshake: invalid peer certificate" in \
        (tmp_path / "detect.err").read_text()
