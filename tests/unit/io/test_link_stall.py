"""After a stall of the companion's loop the MAVLink link drops what queued meanwhile, unread.

Real sockets on 127.0.0.1 (UDP and TCP), a peer that writes frames packed by pymavlink itself,
and the link's clock passed in (a stall is a jump of ``now_s``: the loop did not poll). A UDP
socket's full buffer keeps the stall's oldest datagrams, so a link that read its backlog would
take a heartbeat, a mode and a velocity from seconds ago for news (seen in a CI run of
tests/integration/test_fly_stall.py). The expected values come from what the peer sent, not
from the link.
"""

from __future__ import annotations

import io
import socket
import time
from collections.abc import Iterator

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.config import MavlinkConfig
from companion.io.mavlink_link import STALL_DISCARD_S, MavlinkLink
from companion.io.mavlink_transport import SerialTransport
from tests.conftest import free_port

GUIDED, LOITER = 4, 5  # ArduCopter custom modes


class Autopilot:
    """Packs an ArduCopter's HEARTBEAT and LOCAL_POSITION_NED (system 1, component 1)."""

    def __init__(self) -> None:
        self.mav = mav.MAVLink(io.BytesIO(), srcSystem=1, srcComponent=1)
        self.boot_ms = 1000

    def heartbeat(self, mode: int) -> bytes:
        return bytes(self.mav.heartbeat_encode(
            mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
            mav.MAV_MODE_FLAG_SAFETY_ARMED | mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode,
            mav.MAV_STATE_ACTIVE).pack(self.mav))

    def velocity(self, v: tuple[float, float, float]) -> bytes:
        self.boot_ms += 40
        return bytes(self.mav.local_position_ned_encode(self.boot_ms, 0.0, 0.0, 0.0, *v)
                     .pack(self.mav))


@pytest.fixture
def udp() -> Iterator[tuple[MavlinkLink, socket.socket, tuple[str, int]]]:
    port = free_port()
    link = MavlinkLink(MavlinkConfig(url=f"udpin:127.0.0.1:{port}"))
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    try:
        yield link, peer, ("127.0.0.1", port)
    finally:
        peer.close()
        link.close()


def _send(peer: socket.socket, to: tuple[str, int], *frames: bytes) -> None:
    for f in frames:
        peer.sendto(f, to)
    time.sleep(0.05)  # loopback delivers at once; a margin for a busy machine


def test_after_a_stall_the_queued_heartbeat_mode_and_velocity_are_not_taken_for_news(
        udp: tuple[MavlinkLink, socket.socket, tuple[str, int]]) -> None:
    link, peer, to = udp
    ap = Autopilot()
    link.poll(100.0)
    _send(peer, to, ap.heartbeat(GUIDED), ap.velocity((1.0, 0.0, 0.0)))
    link.poll(100.02)
    assert link.status is not None and link.status.mode == "GUIDED"
    report = link.velocity()
    assert report is not None and np.array_equal(report.velocity_ned_m_s, [1.0, 0.0, 0.0])

    # The loop stalls 3.5 s; meanwhile the autopilot switched to LOITER and sped up.
    stale = [ap.heartbeat(LOITER), ap.velocity((5.0, 5.0, 5.0)), ap.velocity((6.0, 6.0, 6.0))]
    _send(peer, to, *stale)
    link.poll(103.52)

    assert link.status.mode == "GUIDED"  # the old news was not read...
    report = link.velocity()
    assert report is not None and np.array_equal(report.velocity_ned_m_s, [1.0, 0.0, 0.0])
    assert report.stamp_s == 100.02  # ... so what is known is as old as it is:
    assert not link.autopilot_alive(103.52)  # the heartbeat 3.5 s old (lost after 3 s)
    assert link.velocity_age_s(103.52) > 0.5  # the velocity stale
    assert link.stale_bytes == sum(len(f) for f in stale)

    # Fresh reports restore it at once.
    _send(peer, to, ap.heartbeat(LOITER), ap.velocity((2.0, 0.0, 0.0)))
    link.poll(103.54)
    assert link.status.mode == "LOITER" and link.autopilot_alive(103.54)
    report = link.velocity()
    assert report is not None and np.array_equal(report.velocity_ned_m_s, [2.0, 0.0, 0.0])
    assert link.stale_bytes == sum(len(f) for f in stale)  # nothing more dropped


def test_a_gap_shorter_than_the_velocity_staleness_reads_what_queued(
        udp: tuple[MavlinkLink, socket.socket, tuple[str, int]]) -> None:
    link, peer, to = udp
    ap = Autopilot()
    link.poll(100.0)
    _send(peer, to, ap.heartbeat(GUIDED), ap.velocity((1.0, 2.0, 3.0)))
    link.poll(100.0 + 0.9 * STALL_DISCARD_S)

    assert link.status is not None and link.status.mode == "GUIDED"
    report = link.velocity()
    assert report is not None and np.array_equal(report.velocity_ned_m_s, [1.0, 2.0, 3.0])
    assert link.stale_bytes == 0


def test_the_first_poll_reads_what_queued_before_it(
        udp: tuple[MavlinkLink, socket.socket, tuple[str, int]]) -> None:
    """No poll before it, so no gap: the start-up (Zenoh, the mission) is not a stall."""
    link, peer, to = udp
    ap = Autopilot()
    _send(peer, to, ap.heartbeat(GUIDED))
    link.poll(100.0)
    assert link.status is not None and link.status.mode == "GUIDED" and link.stale_bytes == 0


def test_a_stream_drops_its_partial_frame_with_the_backlog() -> None:
    """TCP: half a frame read before the stall, its rest and a whole frame queued during it.
    Dropping the socket's backlog alone would leave the half in the codec, and the next fresh
    bytes would be read as garbage after it."""
    port = free_port(socket.SOCK_STREAM)
    link = MavlinkLink(MavlinkConfig(url=f"tcpin:127.0.0.1:{port}"))
    peer = socket.create_connection(("127.0.0.1", port))
    try:
        ap = Autopilot()
        first = ap.heartbeat(GUIDED)
        link.poll(100.0)  # accepts the connection
        peer.sendall(first[:7])
        time.sleep(0.05)
        link.poll(100.02)
        assert link.status is None
        rest = first[7:] + ap.heartbeat(LOITER)
        peer.sendall(rest)
        time.sleep(0.05)
        link.poll(103.52)
        assert link.status is None
        assert link.stale_bytes == 7 + len(rest)  # the codec's half frame and the backlog

        peer.sendall(ap.heartbeat(LOITER))
        time.sleep(0.05)
        link.poll(103.54)
        assert link.status is not None and link.status.mode == "LOITER"
        assert link.bytes_discarded == 0  # no garbage: the half frame went with the backlog
    finally:
        peer.close()
        link.close()


class _Port:
    def __init__(self, chunks: list[bytes]) -> None:
        self.chunks = chunks

    def recv(self, n: int) -> bytes:
        return self.chunks.pop(0) if self.chunks else b""

    def write(self, data: bytes) -> None:
        pass

    def close(self) -> None:
        pass


def test_a_serial_port_drops_what_it_holds_and_stays_open() -> None:
    port = _Port([b"\xfd" * 10, b"\x01" * 5])
    tr = SerialTransport("/dev/x", "/dev/x", 57600, opener=lambda d, b: port)

    assert tr.discard(0.0) == 15
    assert tr.recv(0.0) == [] and tr._port is port
