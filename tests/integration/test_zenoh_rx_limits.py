"""What the companion's Zenoh session accepts from a same-host peer, with real sessions.

The peer is a bare Zenoh session with Zenoh's default configuration (shared memory
on, as a third-party camera pipeline would run it): the companion's bus must not map
the peer's shared-memory pool (it cost the companion +19.5 MB resident in the hour's
soak), must refuse messages over its reassembly cap, count those between the codec's
limit and the cap, and still deliver the largest frame the codec allows and the next
normal frame.
"""

from __future__ import annotations

import json
import socket
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest
import zenoh

from companion.app import Companion
from companion.config import ZenohConfig
from companion.core.types import BearingFrame, Detection
from companion.io.zenoh_bus import BEARINGS_RX_LIMIT_BYTES, ZenohBus
from companion.protocol.bearing_codec import MAX_DETECTIONS, MAX_PAYLOAD_BYTES, encode_bearings
from companion.tick_report import STATUS_PERIOD_S
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS, free_port
from tests.unit.test_app import Clock, FakeLink

pytestmark = pytest.mark.timeout(60)

KEY = "test/rx/bearings"


def wait_until(pred: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.005)
    return pred()


def shm_mappings() -> set[str]:
    """This process's mappings of files under /dev/shm (Zenoh's pools and watchdogs)."""
    with open("/proc/self/maps", encoding="ascii", errors="replace") as f:
        return {line.split()[-1] for line in f if "/dev/shm/" in line}


def frame(n: int, stamp: float) -> BearingFrame:
    """n detections with ids L0..L{n-1} and unit bearings in a cone about +z."""
    rng = np.random.default_rng(n)
    rows = np.column_stack([rng.uniform(-0.5, 0.5, (n, 2)), np.ones(n)])
    rows /= np.linalg.norm(rows, axis=1, keepdims=True)
    return BearingFrame(stamp, tuple(Detection(f"L{i}", r, 0.005)
                                     for i, r in enumerate(rows)))


def peer_config(bus: ZenohBus) -> zenoh.Config:
    """Zenoh's default config (shared memory on), connected to ``bus``'s listener only."""
    zc = zenoh.Config()
    zc.insert_json5("mode", '"peer"')
    zc.insert_json5("scouting/multicast/enabled", "false")
    zc.insert_json5("connect/endpoints", json.dumps(bus.config.listen))
    return zc


@pytest.fixture
def linked() -> Iterator[tuple[ZenohBus, zenoh.Publisher]]:
    """(the companion's bus listening, a default-config peer's publisher), linked."""
    port = free_port(socket.SOCK_STREAM)
    bus = ZenohBus(ZenohConfig(mode="peer", connect=[], listen=[f"tcp/127.0.0.1:{port}"],
                               bearings_key=KEY, status_key="test/rx/status"))
    zc = peer_config(bus)
    assert json.loads(zc.get_json("transport/shared_memory/enabled")) is True
    peer = zenoh.open(zc)
    pub = peer.declare_publisher(KEY)
    try:
        warm = encode_bearings(frame(3, time.time()))
        assert wait_until(lambda: (pub.put(warm), bus.bearings is not None
                                   and bus.bearings.received > 0)[1])
        yield bus, pub
    finally:
        pub.undeclare()  # type: ignore[no-untyped-call]
        peer.close()  # type: ignore[no-untyped-call]
        bus.close()


def test_largest_frame_arrives_without_shared_memory(
        linked: tuple[ZenohBus, zenoh.Publisher]) -> None:
    bus, pub = linked
    assert bus.bearings is not None
    before = shm_mappings()
    big = frame(MAX_DETECTIONS, time.time())
    payload = encode_bearings(big)
    assert 3072 < len(payload) <= MAX_PAYLOAD_BYTES  # over Zenoh's shared-memory threshold
    pub.put(payload)
    assert wait_until(lambda: (r := bus.latest_bearings()) is not None
                      and len(r.value.detections) == MAX_DETECTIONS)
    got = bus.latest_bearings()
    assert got is not None
    assert [d.landmark_id for d in got.value.detections] == [d.landmark_id for d in big.detections]
    assert shm_mappings() == before  # no peer pool mapped into the companion
    assert bus.bearings_rejected == 0


def test_oversized_refused_counted_and_link_kept(
        linked: tuple[ZenohBus, zenoh.Publisher]) -> None:
    bus, pub = linked
    assert bus.bearings is not None
    # Between the codec's limit and the reassembly cap: reaches the bus, refused by its
    # length, counted as rejected and as oversized.
    pub.put(b"x" * (MAX_PAYLOAD_BYTES + 1000))
    assert wait_until(lambda: bus.bearings_rejected == 1)
    assert bus.bearings_oversized == 1
    # A small malformed payload is rejected, not oversized.
    pub.put(b"{not json")
    assert wait_until(lambda: bus.bearings_rejected == 2)
    assert bus.bearings_oversized == 1
    # Over the cap: Zenoh drops it before reassembly; the codec never sees it.
    pub.put(b"y" * (BEARINGS_RX_LIMIT_BYTES + 1000))
    time.sleep(0.5)  # let it arrive (and be dropped) before the next frame
    received = bus.bearings.received
    stamp = time.time()
    pub.put(encode_bearings(frame(16, stamp)))
    assert wait_until(lambda: bus.bearings is not None and bus.bearings.received > received)
    got = bus.latest_bearings()
    assert got is not None
    assert got.value.stamp_s == pytest.approx(stamp, abs=1e-3)
    assert len(got.value.detections) == 16
    # The over-cap message never reached the bus: Zenoh dropped it, and says so to nothing
    # the bus can read (companion.io.zenoh_bus, module docstring).
    assert bus.bearings_rejected == 2
    assert bus.bearings_oversized == 1


def test_the_status_carries_the_oversized_count(
        linked: tuple[ZenohBus, zenoh.Publisher]) -> None:
    """The companion's status on Zenoh (from a real bus) counts the oversized payload."""
    bus, pub = linked
    got: list[dict[str, object]] = []
    listener = zenoh.open(peer_config(bus))
    sub = listener.declare_subscriber("test/rx/status", lambda sample: got.append(
        json.loads(sample.payload.to_bytes())))
    try:
        # One at a time: the bus's ring keeps only the newest payload, so a second put before
        # the reader took the first may replace it (seen once on CI).
        pub.put(b"z" * (MAX_PAYLOAD_BYTES + 1))  # one byte over the limit
        assert wait_until(lambda: bus.bearings_rejected == 1)
        pub.put(b"z" * MAX_PAYLOAD_BYTES)  # at the limit: decoded (and rejected as garbage)
        assert wait_until(lambda: bus.bearings_rejected == 2)
        world = load_world(CONFIGS / "worlds" / "default.yaml")
        clock = Clock()
        app = Companion(world.mission, FakeLink(), bus, mono=clock, wall=clock)

        def status_seen() -> bool:
            app.step()  # the first step publishes a status (and on every state change)
            clock.t += STATUS_PERIOD_S
            return any("bearing_msgs_oversized" in m for m in got)

        assert wait_until(status_seen)
        last = [m for m in got if "bearing_msgs_oversized" in m][-1]
        assert last["bearing_msgs_oversized"] == 1
        assert last["bearing_msgs_rejected"] == 2
    finally:
        sub.undeclare()  # type: ignore[no-untyped-call]
        listener.close()  # type: ignore[no-untyped-call]
