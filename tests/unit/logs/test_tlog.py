"""``--tlog``: every frame the link sends and receives, read back by pymavlink's own tlog reader
(``mavutil.mavlink_connection(FILE.tlog)``, as MAVProxy replays one) with the link's counts."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pymavlink import mavutil

from companion.config import MavlinkConfig
from companion.io.mavlink_link import MavlinkLink
from companion.logs.tlog import TlogTransport, TlogWriter
from sim.autopilot.mock import AutopilotParams, MockAutopilot
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS
from tests.unit.io.test_mavlink_link import DT, AutopilotWire

START_UNIX = 1.765e9


class Chunked:
    """The wire as a byte stream (TCP, serial): received bytes in 7-byte pieces, with garbage."""

    datagram = False

    def __init__(self, inner: AutopilotWire) -> None:
        self.inner = inner
        self.url = inner.url
        self.errors = 0

    def recv(self, now_s: float) -> list[bytes]:
        data = b"\x00garbage\xfd" + b"".join(self.inner.recv(now_s))
        return [data[i:i + 7] for i in range(0, len(data), 7)]

    def send(self, data: bytes, now_s: float) -> None:
        self.inner.send(data, now_s)

    def close(self) -> None:
        self.inner.close()


def _read_tlog(path: Path, monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """Every message pymavlink reads from the tlog (MAVLink 2 dialect, as MAVProxy sets it)."""
    saved = (mavutil.mavlink, mavutil.current_dialect)
    monkeypatch.setenv("MAVLINK20", "1")
    mavutil.set_dialect("ardupilotmega")
    try:
        conn = mavutil.mavlink_connection(str(path))
        out = []
        while (msg := conn.recv_msg()) is not None:
            out.append(msg)
        conn.close()
        return out
    finally:
        mavutil.mavlink, mavutil.current_dialect = saved


@pytest.mark.parametrize("stream", [False, True], ids=["datagrams", "byte-stream"])
def test_pymavlink_reads_the_tlog_with_the_links_counts(tmp_path: Path, stream: bool,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    ap = MockAutopilot(world, links=1, start_unix_s=START_UNIX,
                       params=AutopilotParams(flavour="ardupilot", system_id=1))
    wire: Any = AutopilotWire(ap)
    if stream:
        wire = Chunked(wire)
    clock = [START_UNIX]
    path = tmp_path / "flight.tlog"
    tlog = TlogTransport(wire, TlogWriter(path, wall=lambda: clock[0]))
    link = MavlinkLink(MavlinkConfig(autopilot="ardupilot"), transport=tlog)  # type: ignore[arg-type]
    now = 100.0
    for k in range(300):
        ap.step(DT)
        now += DT
        clock[0] += DT
        link.poll(now)
        if k % 5 == 0 and link.status is not None:
            link.send_accel(np.array([0.1, 0.0, 0.0]))
    link.close()
    msgs = [m for m in _read_tlog(path, monkeypatch) if m.get_type() != "BAD_DATA"]
    received = link.codec.stats.frames
    assert received > 100 and link.frames_sent > 10
    assert len(msgs) == link.frames_sent + received
    ours = [m for m in msgs if m.get_srcComponent() == 191]
    assert len(ours) == link.frames_sent
    kinds = Counter(m.get_type() for m in ours)
    assert kinds["SET_POSITION_TARGET_LOCAL_NED"] == link.setpoints_sent > 0
    assert kinds["HEARTBEAT"] == 3  # 1 Hz over 3 s
    # Timestamps: the writer's clock, microseconds, in order.
    stamps = [m._timestamp for m in msgs]
    assert stamps == sorted(stamps)
    assert stamps[0] >= START_UNIX and stamps[-1] <= START_UNIX + 3.0 + 1e-6
    if not stream:
        # pymavlink's own command-line tool, run as a user runs it on a flight's tlog.
        dumped = _mavlogdump(path)
        assert len(dumped) == len(msgs)
        assert Counter(t for t, _ in dumped) == Counter(m.get_type() for m in msgs)
        assert sum(1 for _, comp in dumped if comp == 191) == link.frames_sent


def _mavlogdump(path: Path) -> list[tuple[str, int]]:
    """(type, source component) of every message ``mavlogdump.py --format json --show-source``
    (pymavlink's tool, run as a process) prints, bad data left out."""
    tool = Path(sys.executable).parent / "mavlogdump.py"
    if not tool.exists():
        pytest.skip("pymavlink's mavlogdump.py is not installed beside this Python")
    done = subprocess.run([sys.executable, str(tool), "--format", "json", "--no-bad-data",
                           "--show-source", str(path)], capture_output=True, text=True,
                          timeout=60, check=True, env={**os.environ, "MAVLINK20": "1"})
    out = []
    for line in done.stdout.splitlines():
        if line.startswith("{"):
            meta = json.loads(line)["meta"]
            out.append((meta["type"], int(meta["srcComponent"])))
    return out


def test_the_record_format_is_a_big_endian_microsecond_stamp_then_the_frame(tmp_path: Path) -> None:
    path = tmp_path / "x.tlog"
    w = TlogWriter(path, wall=lambda: 1.5)
    w.write(b"\xfe\x01")
    w.write(b"\xfd\x02\x03")
    w.close()
    assert path.read_bytes() == struct.pack(">Q", 1_500_000) + b"\xfe\x01" + \
        struct.pack(">Q", 1_500_000) + b"\xfd\x02\x03"


def test_a_full_disk_ends_the_tlog_with_one_warning_not_the_link(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full here")
    path = tmp_path / "full.tlog"
    path.symlink_to("/dev/full")
    w = TlogWriter(path)
    for _ in range(2000):  # past the write buffer: the device refuses every byte
        w.write(b"\xfe" * 40)
        w.flush()
    w.close()
    warnings = [r for r in caplog.records if "write failed" in r.getMessage()]
    assert len(warnings) == 1
