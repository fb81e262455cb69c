"""The flight log as a flight recorder: a SIGKILLed writer leaves a file the ``mcap`` reader
reads up to its last complete chunk, and a full disk ends the log with one warning while the
companion flies on."""

from __future__ import annotations

import errno
import io
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader

from companion.core.supervisor import State
from companion.logs.jsonl import JsonlSink
from companion.logs.mcap_sink import CHUNK_SPAN_S, McapSink
from companion.logs.reader import read_flight
from tests.conftest import REPO
from tests.unit.logs.helpers import fly_into

T0 = 1.8e9
TICKS = 500  # 10 s at 50 Hz

CHILD = textwrap.dedent(f"""
    import sys, time
    from pathlib import Path
    from companion.logs.mcap_sink import McapSink
    sink = McapSink(Path(sys.argv[1]))
    sink.header({{"landmark_ids": ["A", "B"], "home_bearings": [[0, 0, 1], [0.6, 0, 0.8]],
                 "fov_deg": 90.0}})
    for k in range({TICKS}):
        t = {T0} + 0.02 * k
        sink.tick({{"t": t, "state": "HOMING", "action": "accel", "visible": ["A", "B"],
                   "velocity": [0.1, 0.0, 0.0], "accel_cmd": [k * 1e-3, 0.0, 0.0],
                   "accel_nominal": [k * 1e-3, 0.0, 0.0], "accel_filtered": [k * 1e-3, 0, 0],
                   "axis": [0.3, 0.0, 0.95], "delta_min": 0.01, "fov_margin_deg": 30.0,
                   "tracked": {{"ids": ["A", "B"], "bearings": [[0, 0, 1], [0.6, 0, 0.8]],
                               "rate_sigma": [0.01, 0.01]}}}})
    print("ready", flush=True)
    time.sleep(60)
""")


def _read_until_the_end(path: Path) -> tuple[list[int], Exception | None]:
    """Log times (ns) of /homing/accel as the mcap reader reads the file in order, and the
    error that stopped it (None if it read to the end)."""
    times: list[int] = []
    with path.open("rb") as f:
        try:
            for _s, ch, m in NonSeekingReader(f).iter_messages(log_time_order=False):
                if ch.topic == "/homing/accel":
                    json.loads(m.data)
                    times.append(m.log_time)
        except McapError as exc:
            return times, exc
    return times, None


def test_a_sigkilled_writer_leaves_everything_but_the_last_chunk(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], cwd=REPO,
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "ready"
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    times, stop = _read_until_the_end(path)
    assert stop is not None  # no summary, no footer: the file was never finished
    last_written = T0 + 0.02 * (TICKS - 1)
    assert times and times[-1] / 1e9 >= last_written - CHUNK_SPAN_S - 0.021
    # What was read is every message up to there, in order (5 Hz on the 0.2 s grid).
    assert len(times) == round((times[-1] / 1e9 - T0) / 0.2) + 1
    fl = read_flight([path])
    assert fl.truncated is not None and fl.header["landmark_ids"] == ["A", "B"]


def test_a_file_cut_inside_a_chunk_reads_up_to_the_chunk_before(tmp_path: Path) -> None:
    path = tmp_path / "whole.mcap"
    sink = McapSink(path)
    for k in range(TICKS):
        sink.tick({"t": T0 + 0.02 * k, "state": "HOMING", "accel_cmd": [0.0, 0.0, 0.0]})
    sink.close()
    whole, stop = _read_until_the_end(path)
    assert stop is None and len(whole) == TICKS // 10
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) >= 10 / CHUNK_SPAN_S  # 10 s in chunks of CHUNK_SPAN_S
    assert all((c.message_end_time - c.message_start_time) / 1e9 <= CHUNK_SPAN_S for c in chunks)
    last = chunks[-2]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: last.chunk_start_offset + last.chunk_length // 2])
    times, stop = _read_until_the_end(cut)
    assert stop is not None
    assert times == [t for t in whole if t < last.message_start_time]
    assert read_flight([cut]).truncated is not None


def test_homing_log_reads_a_file_cut_anywhere(tmp_path: Path) -> None:
    """Cut at 40 places through the file (inside chunks, message indexes, the summary):
    ``homing log``'s reader never fails, and reads a prefix of the flight."""
    path = tmp_path / "whole.mcap"
    sink = McapSink(path)
    for k in range(TICKS):
        sink.tick({"t": T0 + 0.02 * k, "state": "HOMING", "accel_cmd": [0.0, 0.0, 0.0],
                   "fov_margin_deg": 30.0 - 0.01 * k})
    sink.close()
    data = path.read_bytes()
    whole = read_flight([path]).series["fov_margin_deg"].v
    assert read_flight([path]).truncated is None
    cut = tmp_path / "cut.mcap"
    for n in range(40):
        cut.write_bytes(data[: len(data) * n // 40 + 17])
        got = read_flight([cut]).series.get("fov_margin_deg")
        values = got.v if got is not None else []
        assert values == whole[: len(values)]


class FillsUp(io.RawIOBase):
    """A disk with ``room`` bytes left: then every write fails with ENOSPC."""

    def __init__(self, room: int) -> None:
        self.room = room
        self.data = bytearray()

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def seek(self, offset: int, whence: int = 0) -> int:  # tell() only (the writer's offsets)
        if (offset, whence) not in ((0, io.SEEK_CUR), (len(self.data), io.SEEK_SET)):
            raise io.UnsupportedOperation("seek")
        return len(self.data)

    def write(self, b: bytes) -> int:  # type: ignore[override]
        if len(self.data) + len(b) > self.room:
            raise OSError(errno.ENOSPC, "No space left on device")
        self.data.extend(b)
        return len(b)


def test_a_disk_that_fills_mid_flight_ends_the_log_with_one_warning(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    disk = FillsUp(30_000)
    sink = McapSink(tmp_path / "f.mcap", stream=io.BufferedWriter(disk))
    for k in range(3000):
        sink.tick({"t": T0 + 0.02 * k, "state": "HOMING", "accel_cmd": [0.0, 0.0, 0.0]})
        sink.event("overrun", t=T0 + 0.02 * k, loop_ms=25.0)
    sink.close()
    assert sink.failed is not None and "No space left" in sink.failed
    assert len([r for r in caplog.records if "write failed" in r.getMessage()]) == 1
    assert 10_000 < len(disk.data) <= 30_000


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full here")
@pytest.mark.parametrize("suffix", [".mcap", ".jsonl"])
def test_the_companion_flies_on_with_its_log_on_a_full_disk(
        tmp_path: Path, suffix: str, caplog: pytest.LogCaptureFixture) -> None:
    path = tmp_path / f"full{suffix}"
    path.symlink_to("/dev/full")
    app = fly_into([path], seconds=2.0)
    assert app.supervisor.state is State.HOMING and app.send_errors == 0
    assert len([r for r in caplog.records if "write failed" in r.getMessage()]) == 1


def test_a_record_the_jsonl_cannot_encode_ends_that_log_not_the_caller(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    sink = JsonlSink(tmp_path / "f.jsonl")
    sink.tick({"t": T0, "state": "HOMING"})
    sink.tick({"t": T0 + 0.02, "state": object()})  # not JSON
    sink.tick({"t": T0 + 0.04, "state": "HOMING"})
    sink.close()
    assert len((tmp_path / "f.jsonl").read_text().splitlines()) == 1
    assert len([r for r in caplog.records if "write failed" in r.getMessage()]) == 1
