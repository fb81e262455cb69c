"""SerialTransport with a fake port (the real one over a pty: tests/integration/test_serial_flight.py):
URL parsing, bytes in and out, reopening after an error, and saying why a port does not open."""

from __future__ import annotations

import logging
from typing import Any

import pytest

from companion.io.mavlink_transport import RECONNECT_S, SerialTransport, open_transport


class FakePort:
    def __init__(self, incoming: list[Any]) -> None:
        self.incoming = incoming
        self.written: list[bytes] = []
        self.closed = False

    def recv(self, n: int) -> Any:
        item = self.incoming.pop(0) if self.incoming else b""
        if isinstance(item, Exception):
            raise item
        return item

    def write(self, data: bytes) -> None:
        self.written.append(data)

    def close(self) -> None:
        self.closed = True


class Opener:
    """Fails with the given errors first, then hands out the given ports."""

    def __init__(self, results: list[Any]) -> None:
        self.results = results
        self.calls: list[tuple[str, int]] = []

    def __call__(self, device: str, baud: int) -> Any:
        self.calls.append((device, baud))
        result = self.results.pop(0)
        if isinstance(result, Exception):
            raise result
        return result


def test_serial_url_gives_device_and_baud() -> None:
    tr = open_transport("/dev/ttyAMA0,921600")
    default = open_transport("/dev/ttyUSB0")

    assert isinstance(tr, SerialTransport) and (tr.device, tr.baud) == ("/dev/ttyAMA0", 921600)
    assert isinstance(default, SerialTransport) and default.baud == 115200
    assert not tr.datagram  # a byte stream: frames may straddle reads


def test_serial_bytes_in_and_out_str_reads_become_bytes() -> None:
    port = FakePort([b"\xfd\x01", "\xfe\x02"])  # pymavlink's serial may return str (latin-1)
    tr = SerialTransport("/dev/x,57600", "/dev/x", 57600, opener=Opener([port]))

    got = tr.recv(0.0) + tr.recv(0.0) + tr.recv(0.0)
    tr.send(b"abc", 0.0)

    assert got == [b"\xfd\x01", b"\xfe\x02"]
    assert port.written == [b"abc"]


def test_serial_read_error_closes_and_reopens_after_a_second() -> None:
    first, second = FakePort([OSError("device reports readiness to read but returned no data")]), \
        FakePort([b"ok"])
    opener = Opener([first, second])
    tr = SerialTransport("/dev/x,57600", "/dev/x", 57600, opener=opener)

    lost = tr.recv(0.0)
    too_soon = tr.recv(0.5)
    opens_so_far = len(opener.calls)
    back = tr.recv(0.0 + RECONNECT_S + 0.01)

    assert lost == [] and first.closed and tr.errors == 1
    assert too_soon == [] and opens_so_far == 1
    assert back == [b"ok"] and len(opener.calls) == 2


def test_serial_open_failure_is_logged_once_per_reason(caplog: pytest.LogCaptureFixture) -> None:
    missing = FileNotFoundError(2, "No such file or directory")
    opener = Opener([missing, FileNotFoundError(2, "No such file or directory"),
                     ModuleNotFoundError("No module named 'serial'"), FakePort([b"x"])])
    tr = SerialTransport("/dev/ttyAMA0,921600", "/dev/ttyAMA0", 921600, opener=opener)

    with caplog.at_level(logging.INFO, logger="companion.io.mavlink_transport"):
        for k in range(4):
            tr.recv(k * (RECONNECT_S + 0.01))

    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 2 and tr.errors == 3
    assert "/dev/ttyAMA0,921600" in warnings[0] and "No such file" in warnings[0]
    assert "No module named 'serial'" in warnings[1]
    assert any("serial port open" in r.getMessage() for r in caplog.records)
