"""Nobody else steers it (issue 22 section 3): real Zenoh sessions on loopback, the companion
side being :class:`companion.io.zenoh_bus.ZenohBus` as ``homing fly`` opens it.

Each test starts the companion's bus, a legitimate camera that gets through (so the bus is
demonstrably listening and delivering), and intruders that publish on the same key all the
while: without a certificate, with a certificate of another CA (same common name), over
plain tcp/ to the tls/ port, with a wrong password, or authenticated but not the camera
(access control). Every payload the companion decodes is recorded; an intruder's stamp
(its own range) must never be among them. Refused handshakes never open a link, so the
companion's link count (``bus.peers``) counts only the admitted peers; the refusals
themselves are counted by ``homing fly`` from Zenoh's own log (test_zenoh_refused.py).
"""

from __future__ import annotations

import shutil
import socket
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion import certs
from companion.config import ZenohAccessControl, ZenohAuth, ZenohConfig, ZenohTls
from companion.core.types import BearingFrame, Detection
from companion.io.zenoh_bus import ZenohBus
from companion.protocol.bearing_codec import (
    StatusMessage,
    decode_bearings,
    decode_status,
    encode_bearings,
)
from tests.conftest import free_port

pytestmark = [pytest.mark.timeout(60),
              pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl")]

BEARINGS = "test/bearings"
STATUS = "test/status"
CAMERA_STAMPS = 1000.0
"""The camera's frames are stamped 1000 + n s, an intruder's 5000 + n s."""
INTRUDER_STAMPS = 5000.0


@dataclass(frozen=True)
class Pki:
    good: Path
    other: Path

    def tls(self, name: str, *, ca: Path | None = None, mutual: bool = True) -> ZenohTls:
        d = self.good if ca is None else ca
        return ZenohTls(ca=str(self.good / "ca.pem"), cert=str(d / f"{name}.pem"),
                        key=str(d / f"{name}.key"), mutual=mutual)


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> Pki:
    good, other = tmp_path_factory.mktemp("pki"), tmp_path_factory.mktemp("rogue_pki")
    certs.make_certs(good, ["companion", "camera", "ground"])
    certs.make_certs(other, ["camera"])  # same common name, another CA
    return Pki(good, other)


def frame(stamp: float) -> bytes:
    rows = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [-1.0, 0.2, 1.0]])
    rows /= np.linalg.norm(rows, axis=1, keepdims=True)
    return encode_bearings(BearingFrame(stamp, tuple(Detection(f"L{i}", r)
                                                     for i, r in enumerate(rows))))


def status_msg(state: str) -> StatusMessage:
    return StatusMessage(1.0, state, ("L0",), None, None, (0.0, 0.0, 0.0), None)


class Recorder:
    """A companion-side decoder that keeps every decoded stamp (the bus's own subscriber
    keeps only the newest)."""

    def __init__(self) -> None:
        self.stamps: list[float] = []
        self._lock = threading.Lock()

    def __call__(self, payload: bytes) -> BearingFrame:
        f = decode_bearings(payload)
        with self._lock:
            self.stamps.append(f.stamp_s)
        return f

    def seen(self, pred: Callable[[float], bool]) -> bool:
        with self._lock:
            return any(pred(s) for s in self.stamps)


class Publisher:
    """A peer that keeps publishing stamped frames on the bearings key from a thread
    (a raw :class:`ZenohBus` without the bearings subscriber, as the camera node opens it)."""

    def __init__(self, cfg: ZenohConfig, first_stamp: float) -> None:
        self.bus = ZenohBus(cfg, subscribe_bearings=False)
        self.sent = 0
        self._stamp = first_stamp
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(0.01):
            self.bus.put(BEARINGS, frame(self._stamp + self.sent))
            self.sent += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.bus.close()


def wait_until(pred: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return pred()


def is_camera(s: float) -> bool:
    return CAMERA_STAMPS <= s < INTRUDER_STAMPS


def is_intruder(s: float) -> bool:
    return s >= INTRUDER_STAMPS


@pytest.fixture
def stack() -> Iterator[ExitStack]:
    with ExitStack() as s:
        yield s


def companion_bus(stack: ExitStack, port: int, proto: str, **security: Any
                  ) -> tuple[ZenohBus, Recorder]:
    bus = ZenohBus(ZenohConfig(mode="peer", connect=[], listen=[f"{proto}/127.0.0.1:{port}"],
                               bearings_key=BEARINGS, status_key=STATUS, **security),
                   subscribe_bearings=True)
    stack.callback(bus.close)
    rec = Recorder()
    bus.subscribe(BEARINGS, rec)
    return bus, rec


def peer(stack: ExitStack, port: int, proto: str, first_stamp: float, **security: Any
         ) -> Publisher:
    p = Publisher(ZenohConfig(mode="peer", connect=[f"{proto}/127.0.0.1:{port}"], listen=[],
                              bearings_key=BEARINGS, status_key=STATUS, **security),
                  first_stamp)
    stack.callback(p.close)
    return p


def prove_refused(bus: ZenohBus, rec: Recorder, intruders: list[Publisher],
                  camera: Publisher) -> None:
    """The camera's frames arrive while every intruder has sent for at least 1 s; none of
    theirs ever does, and only the camera's link opened."""
    assert wait_until(lambda: rec.seen(is_camera)), "the signed camera's bearings never came"
    assert wait_until(lambda: all(p.sent >= 100 for p in intruders))  # ~1 s of frames each
    time.sleep(0.5)  # anything in flight lands
    bus.peers.poll()

    assert rec.seen(is_camera) and not rec.seen(is_intruder)
    got = bus.wait_bearings(0, 0.0)
    assert got is not None and is_camera(got.value.stamp_s)
    assert camera.sent > 0


def test_mutual_tls_delivers_the_signed_camera_only(pki: Pki, stack: ExitStack) -> None:
    port = free_port(socket.SOCK_STREAM)
    bus, rec = companion_bus(stack, port, "tls", tls=pki.tls("companion"))
    intruders = [
        # No certificate (it still trusts the CA, so it would talk to the companion).
        peer(stack, port, "tls", INTRUDER_STAMPS,
             tls=ZenohTls(ca=str(pki.good / "ca.pem"), mutual=False)),
        # A certificate named camera, signed by another CA.
        peer(stack, port, "tls", INTRUDER_STAMPS + 1e5, tls=pki.tls("camera", ca=pki.other)),
        # Plain TCP to the TLS port.
        peer(stack, port, "tcp", INTRUDER_STAMPS + 2e5),
    ]
    camera = peer(stack, port, "tls", CAMERA_STAMPS, tls=pki.tls("camera"))

    prove_refused(bus, rec, intruders, camera)
    assert bus.peers.opened == 1 and bus.peers.names == ["camera"]
    assert all(p.bus.peers.opened == 0 for p in intruders)


def test_user_password_refuses_a_wrong_password(pki: Pki, stack: ExitStack,
                                                tmp_path: Path) -> None:
    users = tmp_path / "users.txt"
    users.write_text("camera:camera-secret\n")
    users.chmod(0o600)
    port = free_port(socket.SOCK_STREAM)
    bus, rec = companion_bus(stack, port, "tcp", auth=ZenohAuth(dictionary_file=str(users)))
    intruders = [peer(stack, port, "tcp", INTRUDER_STAMPS,
                      auth=ZenohAuth(user="camera", password="guess")),
                 peer(stack, port, "tcp", INTRUDER_STAMPS + 1e5)]  # no credentials at all
    camera = peer(stack, port, "tcp", CAMERA_STAMPS,
                  auth=ZenohAuth(user="camera", password="camera-secret"))

    prove_refused(bus, rec, intruders, camera)
    assert bus.peers.opened == 1


def test_access_control_admits_a_signed_peer_but_not_its_bearings(pki: Pki,
                                                                   stack: ExitStack) -> None:
    """The ground station has a certificate of the vehicle's CA: it connects and reads the
    companion's status, but its bearings are dropped (only the camera may publish them)."""
    port = free_port(socket.SOCK_STREAM)
    bus, rec = companion_bus(stack, port, "tls", tls=pki.tls("companion"),
                             access_control=ZenohAccessControl(bearings_from=["camera"]))
    ground = peer(stack, port, "tls", INTRUDER_STAMPS, tls=pki.tls("ground"))
    status = ground.bus.subscribe(STATUS, decode_status)
    camera = peer(stack, port, "tls", CAMERA_STAMPS, tls=pki.tls("camera"))

    prove_refused(bus, rec, [ground], camera)
    assert bus.peers.opened == 2 and sorted(map(str, bus.peers.names)) == ["camera", "ground"]
    msg = status_msg("HOMING")

    def status_arrived() -> bool:
        bus.publish_status(msg)
        return status.latest() is not None

    assert wait_until(status_arrived), "the admitted ground station got no status"


def test_access_control_on_a_status_reader_takes_status_from_the_companion_only(
        pki: Pki, stack: ExitStack) -> None:
    """A ground station with ``status_from: [companion]`` takes the companion's status and
    drops the same key published by the camera (another signed node)."""
    port = free_port(socket.SOCK_STREAM)
    ground = ZenohBus(ZenohConfig(mode="peer", connect=[], listen=[f"tls/127.0.0.1:{port}"],
                                  bearings_key=BEARINGS, status_key=STATUS,
                                  tls=pki.tls("ground"),
                                  access_control=ZenohAccessControl(status_from=["companion"])),
                      subscribe_bearings=False)
    stack.callback(ground.close)
    states: list[str] = []
    lock = threading.Lock()

    def record(payload: bytes) -> Any:
        s = decode_status(payload)
        with lock:
            states.append(s.state)
        return s

    ground.subscribe(STATUS, record)
    nodes = {}
    for name in ("companion", "camera"):
        b = ZenohBus(ZenohConfig(mode="peer", connect=[f"tls/127.0.0.1:{port}"], listen=[],
                                 bearings_key=BEARINGS, status_key=STATUS, tls=pki.tls(name)),
                     subscribe_bearings=False)
        stack.callback(b.close)
        nodes[name] = b
    def say(name: str, state: str) -> None:
        nodes[name].publish_status(status_msg(state))

    def companion_heard() -> bool:
        say("camera", "FORGED")
        say("companion", "HOMING")
        with lock:
            return "HOMING" in states

    assert wait_until(companion_heard)
    for _ in range(50):
        say("camera", "FORGED")
        time.sleep(0.01)
    say("companion", "ARRIVED")
    assert wait_until(lambda: "ARRIVED" in states)
    time.sleep(0.2)
    with lock:
        assert "FORGED" not in states


@pytest.mark.parametrize("signed_by_our_ca", [True, False])
def test_the_camera_file_tls_reaches_the_detect_session(pki: Pki, stack: ExitStack,
                                                        signed_by_our_ca: bool) -> None:
    """``homing detect`` opens its bus from the camera file (``CameraSetup.zenoh``): its
    ``zenoh.tls`` is what the companion checks."""
    from companion.detect.camera_file import build_camera  # noqa: PLC0415
    from tests.unit.detect.test_camera_file import CONFIGS, INLINE  # noqa: PLC0415

    port = free_port(socket.SOCK_STREAM)
    bus, rec = companion_bus(stack, port, "tls", tls=pki.tls("companion"),
                             access_control=ZenohAccessControl(bearings_from=["camera"]))
    certs_dir = pki.good if signed_by_our_ca else pki.other
    tls = {"ca": str(pki.good / "ca.pem"), "cert": str(certs_dir / "camera.pem"),
           "key": str(certs_dir / "camera.key")}
    setup = build_camera({**INLINE, "zenoh": {"connect": [f"tls/127.0.0.1:{port}"],
                                              "bearings_key": BEARINGS, "tls": tls}},
                         "cam.yaml", CONFIGS)
    detect = Publisher(setup.zenoh, CAMERA_STAMPS)
    stack.callback(detect.close)

    if signed_by_our_ca:
        assert wait_until(lambda: rec.seen(is_camera))
        bus.peers.poll()  # the companion polls on every status put
        assert bus.peers.names == ["camera"]
    else:
        assert wait_until(lambda: detect.sent >= 100)
        time.sleep(0.5)
        bus.peers.poll()
        assert not rec.stamps and bus.peers.opened == 0
