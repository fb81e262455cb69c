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

from companion.config import ZenohConfig
from companion.core.types import BearingFrame, Detection
from companion.io.zenoh_bus import BEARINGS_RX_LIMIT_BYTES, ZenohBus
from companion.protocol.bearing_codec import MAX_DETECTIONS, MAX_PAYLOAD_BYTES, encode_bearings
from tests.conftest import free_port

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


@pytest.fixture
def linked() -> Iterator[tuple[ZenohBus, zenoh.Publisher]]:
    """(the companion's bus listening, a default-config peer's publisher), linked."""
    port = free_port(socket.SOCK_STREAM)
    bus = ZenohBus(ZenohConfig(mode="peer", connect=[], listen=[f"tcp/127.0.0.1:{port}"],
                               bearings_key=KEY, status_key="test/rx/status"))
    zc = zenoh.Config()
    zc.insert_json5("mode", '"peer"')
    zc.insert_json5("scouting/multicast/enabled", "false")
    zc.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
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
    # Between the codec's limit and the reassembly cap: reaches the codec, counted.
    pub.put(b"x" * (MAX_PAYLOAD_BYTES + 1000))
    assert wait_until(lambda: bus.bearings_rejected == 1)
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
    assert bus.bearings_rejected == 1  # the over-cap message never reached the codec
