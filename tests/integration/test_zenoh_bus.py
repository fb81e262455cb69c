"""The Zenoh bus with real sessions on loopback TCP (CONTRACT sections 5 and 9)."""

from __future__ import annotations

import logging
import math
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from companion.config import ZenohConfig
from companion.core.types import BearingFrame, Detection
from companion.errors import ConfigError
from companion.io.zenoh_bus import ZenohBus
from companion.protocol.bearing_codec import (
    StatusMessage,
    decode_bearings,
    decode_status,
    encode_bearings,
)
from tests.conftest import REPO, free_port
from tests.unit.protocol.test_bearing_codec import BAD_MESSAGES, RAW_BAD, raw

pytestmark = pytest.mark.timeout(60)

KEY = "test/bearings"


def listen_cfg(port: int) -> ZenohConfig:
    return ZenohConfig(mode="peer", connect=[], listen=[f"tcp/127.0.0.1:{port}"],
                       bearings_key=KEY, status_key="test/status")


def connect_cfg(port: int) -> ZenohConfig:
    return ZenohConfig(mode="peer", connect=[f"tcp/127.0.0.1:{port}"], listen=[],
                       bearings_key=KEY, status_key="test/status")


def wait_until(pred: Callable[[], bool], timeout_s: float = 5.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.002)
    return pred()


def sample_frame(stamp: float, n: int = 3) -> BearingFrame:
    rows = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [-1.0, 0.2, 1.0], [0.3, -1.0, 1.0]])[:n]
    rows /= np.linalg.norm(rows, axis=1, keepdims=True)
    return BearingFrame(stamp, tuple(Detection(f"L{i}", r) for i, r in enumerate(rows)))


@pytest.fixture
def buses() -> Iterator[tuple[ZenohBus, ZenohBus]]:
    """(publisher side listening, subscriber side connecting), linked and warmed up."""
    port = free_port(socket.SOCK_STREAM)
    pub = ZenohBus(listen_cfg(port), subscribe_bearings=False)
    sub = ZenohBus(connect_cfg(port))
    try:
        warm = encode_bearings(sample_frame(0.0))
        assert wait_until(lambda: (pub.put(KEY, warm), sub.latest_bearings() is not None)[1])
        time.sleep(0.2)  # let the warm-up frames still in flight land
        yield pub, sub
    finally:
        sub.close()
        pub.close()


def test_zenoh_bus_round_trip_between_two_sessions(buses: tuple[ZenohBus, ZenohBus]) -> None:
    pub, sub = buses
    seq = sub.bearings.latest().seq if sub.bearings and sub.bearings.latest() else 0
    frame = sample_frame(1765540000.25, n=4)

    pub.put(KEY, encode_bearings(frame))
    got = sub.wait_bearings(seq, timeout_s=2.0)

    assert got is not None and got.value.stamp_s == 1765540000.25
    assert [d.landmark_id for d in got.value.detections] == ["L0", "L1", "L2", "L3"]
    for a, b in zip(got.value.detections, frame.detections, strict=True):
        np.testing.assert_allclose(a.bearing_ned, b.bearing_ned, atol=1e-15)
    assert abs(got.received_s - time.time()) < 1.0


def test_zenoh_bus_status_round_trip(buses: tuple[ZenohBus, ZenohBus]) -> None:
    pub, sub = buses
    status_sub = pub.subscribe("test/status", decode_status)
    status = StatusMessage(5.0, "HOMING", ("L0",), 2.0, 0.01, (0.1, 0.0, -0.2), 10.0,
                           {"loop_jitter_ms": 0.4})

    assert wait_until(lambda: (sub.publish_status(status), status_sub.latest() is not None)[1])
    got = status_sub.latest()

    assert got is not None and got.value == status


def test_zenoh_bus_camera_frame_arrives_in_ned(buses: tuple[ZenohBus, ZenohBus]) -> None:
    pub, sub = buses
    seq = sub.bearings.latest().seq if sub.bearings and sub.bearings.latest() else 0
    frame = sample_frame(7.0, n=4)
    half = math.radians(35.0) / 2
    q = np.array([math.cos(half), 0.0, 0.0, math.sin(half)])  # camera yawed 35 deg

    payload = encode_bearings(frame, "camera", q)
    pub.put(KEY, payload)
    got = sub.wait_bearings(seq, timeout_s=2.0)

    assert b'"camera"' in payload
    assert got is not None
    for a, b in zip(got.value.detections, frame.detections, strict=True):
        np.testing.assert_allclose(a.bearing_ned, b.bearing_ned, atol=1e-12)


def malformed_payloads(count: int) -> list[bytes]:
    kinds = [raw(m) for m in BAD_MESSAGES.values()] + list(RAW_BAD.values())
    return [kinds[i % len(kinds)] for i in range(count)]


def test_zenoh_bus_drops_and_counts_malformed_payloads(
    buses: tuple[ZenohBus, ZenohBus], caplog: pytest.LogCaptureFixture
) -> None:
    pub, sub = buses
    caplog.set_level(logging.WARNING, logger="companion.io.zenoh_bus")
    assert sub.bearings is not None
    seq = sub.bearings.latest().seq if sub.bearings.latest() else 0
    good_received: list[BearingFrame] = []
    t0 = time.monotonic()

    for i, bad in enumerate(malformed_payloads(200)):
        pub.put(KEY, bad)
        assert wait_until(lambda i=i: sub.bearings_rejected == i + 1)  # type: ignore[misc]
        if i % 10 == 9:
            pub.put(KEY, encode_bearings(sample_frame(float(i))))
            got = sub.wait_bearings(seq, timeout_s=2.0)
            assert got is not None
            seq = got.seq
            good_received.append(got.value)

    assert sub.bearings_rejected == 200
    assert [f.stamp_s for f in good_received] == [float(i) for i in range(9, 200, 10)]
    for f in good_received:
        np.testing.assert_allclose(
            [d.bearing_ned for d in f.detections],
            [d.bearing_ned for d in sample_frame(0.0).detections], atol=1e-15,
        )
    elapsed_s = time.monotonic() - t0
    warnings = [r for r in caplog.records if "malformed" in r.getMessage()]
    # Rate-limited to one line per 5 s, however long a loaded machine took for the 200.
    assert 1 <= len(warnings) <= 1 + math.ceil(elapsed_s / 5.0)


def rss_bytes() -> int:
    for line in Path(f"/proc/{os.getpid()}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    return 0


def test_zenoh_bus_1khz_publisher_newest_wins_no_backlog(
    buses: tuple[ZenohBus, ZenohBus],
) -> None:
    pub, sub = buses
    assert sub.bearings is not None

    def slow_decode(payload: bytes) -> BearingFrame:
        time.sleep(0.005)  # a consumer 5x slower than the publisher
        return decode_bearings(payload)

    slow = sub.subscribe(KEY, slow_decode)
    lags: list[float] = []
    slow_lags: list[float] = []
    rss: list[int] = []
    start = time.monotonic()
    i = 0
    # A count of frames, not 5 wall seconds of them: how many a loaded machine publishes in a
    # given time is its speed, not the bus's behaviour.
    while i < 5000:
        now = time.monotonic()
        pub.put(KEY, encode_bearings(sample_frame(float(i), n=4)))
        if i % 100 == 50:
            got, got_slow = sub.latest_bearings(), slow.latest()
            if got is not None and got_slow is not None:
                lags.append(i - got.value.stamp_s)
                slow_lags.append(i - got_slow.value.stamp_s)
            rss.append(rss_bytes())
        i += 1
        next_t = start + i * 1e-3
        if next_t > now:
            time.sleep(next_t - now)
    last = float(i - 1)
    at_stop = slow.received
    assert wait_until(lambda: (sub.latest_bearings() or None) is not None
                      and sub.latest_bearings().value.stamp_s == last, 2.0)  # type: ignore[union-attr]
    time.sleep(0.3)
    after = slow.received

    # Frames behind the publisher. A queue would make the slow consumer (5x slower) fall
    # behind by most of what was sent, thousands of frames by the end; newest-wins keeps both
    # within a few frames, and within a few hundred even when a loaded machine stalls a thread.
    assert np.median(lags) <= 50 and np.median(slow_lags) <= 100
    assert max(slow_lags) < 1000
    assert slow.received < i / 2  # the slow consumer really skipped frames ...
    assert after - at_stop <= 3  # ... and had no backlog left to drain
    assert wait_until(lambda: slow.latest() is not None
                      and slow.latest().value.stamp_s == last, 2.0)  # type: ignore[union-attr]
    assert rss[-1] - rss[len(rss) // 5] < 20 * 1024 * 1024  # flat after warm-up


def test_zenoh_bus_open_close_25_times_leaves_no_thread() -> None:
    baseline = threading.active_count()
    os_threads: list[int] = []

    for _ in range(25):  # a thread or OS thread leaked per cycle shows by the fifth
        port = free_port(socket.SOCK_STREAM)
        with ZenohBus(listen_cfg(port), subscribe_bearings=False) as a, \
                ZenohBus(connect_cfg(port)) as b:
            a.put(KEY, encode_bearings(sample_frame(1.0)))
            b.subscribe("test/status", decode_status)
            inside = threading.active_count()
            assert b.bearings is not None
        os_threads.append(len(os.listdir(f"/proc/{os.getpid()}/task")))

    # The status subscriber's reader thread, while open (the bearings subscriber decodes on
    # read: no thread of its own).
    assert inside == baseline + 1
    assert threading.active_count() == baseline
    assert os_threads[-1] <= os_threads[0] + 4  # Zenoh's runtime pool does not grow


def test_zenoh_bus_unclosed_session_does_not_hang_interpreter_exit() -> None:
    port = free_port(socket.SOCK_STREAM)
    code = (
        "from companion.config import ZenohConfig\n"
        "from companion.io.zenoh_bus import ZenohBus\n"
        f"bus = ZenohBus(ZenohConfig(listen=['tcp/127.0.0.1:{port}'], connect=[]))\n"
        "bus.subscribe('x', bytes)\n"
        "print('open')\n"
    )

    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                          text=True, timeout=20, check=False)

    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "open"


def test_zenoh_bus_rejects_bad_endpoint() -> None:
    with pytest.raises(ConfigError, match=r"zenoh\.connect"):
        ZenohBus(ZenohConfig(connect=["nonsense"], listen=[]))
