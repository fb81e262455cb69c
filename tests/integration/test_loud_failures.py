"""Loud failures of the real processes (issue 20): `homing fly` says what it waits for and
exits 128 + the signal; `homing detect` exits 1 when its camera never opens.

The signal test while flying (the braking stop, then the exit status) is
tests/integration/test_fly_signals.py; this one signals a companion that waits for an
autopilot and a camera that are not there (a few seconds each, both signals in parallel).
"""

from __future__ import annotations

import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from tests.conftest import CONFIGS, REPO, free_port

WAIT_LINE_S = 40.0  # generous: the first line comes 5 s after start, imports on a loaded machine


def _homing(args: list[str]) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "companion.cli", *args], cwd=REPO,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL, text=True)


def _end(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.wait(10)
    if proc.stderr is not None:
        proc.stderr.close()


def _read_until(proc: subprocess.Popen[str], needle: str, timeout_s: float) -> list[str]:
    assert proc.stderr is not None
    lines: list[str] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stderr], [], [], 0.2)
        if ready:
            line = proc.stderr.readline()
            if not line:
                break
            lines.append(line.rstrip("\n"))
            if needle in line:
                return lines
    raise AssertionError(f"no {needle!r} in {lines}")


def test_fly_says_what_it_waits_for_and_exits_130_on_sigint_and_143_on_sigterm() -> None:
    procs = {}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            url = f"udpin:127.0.0.1:{free_port()}"
            locator = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
            procs[sig] = (url, locator, _homing(
                ["fly", str(CONFIGS / "missions" / "default.yaml"), "--mavlink", url,
                 "--connect", locator]))
        for sig, (url, locator, proc) in procs.items():
            lines = _read_until(proc, "waiting", WAIT_LINE_S)
            wait = lines[-1]
            assert f"the autopilot's heartbeat on {url}" in wait, lines
            assert f"bearings on homing/bearings from zenoh peer connecting to {locator}" in wait
            proc.send_signal(sig)
        for sig, (_, _, proc) in procs.items():
            assert proc.wait(15) == 128 + sig
            assert proc.stderr is not None
            assert "Traceback" not in proc.stderr.read()
    finally:
        for _, _, proc in procs.values():
            _end(proc)


def test_fly_quiet_prints_no_waiting_line(tmp_path: Path) -> None:
    log = tmp_path / "flight.jsonl"
    proc = _homing(["fly", str(CONFIGS / "missions" / "default.yaml"), "--quiet", "--mavlink",
                    f"udpin:127.0.0.1:{free_port()}", "--connect",
                    f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}", "--log", str(log)])
    try:
        deadline = time.monotonic() + WAIT_LINE_S
        while time.monotonic() < deadline and '"event":"start"' not in (
                log.read_text() if log.exists() else ""):
            time.sleep(0.2)
        assert log.exists(), "the loop never started"
        time.sleep(6.0)  # past the first waiting line (5 s into the loop)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(15) == 128 + signal.SIGTERM
        assert proc.stderr is not None
        assert "waiting" not in proc.stderr.read()
    finally:
        _end(proc)


def test_detect_exits_1_when_its_camera_never_opens(tmp_path: Path) -> None:
    proc = _homing(["detect", str(CONFIGS / "cameras" / "sim_default.yaml"),
                    "--source", str(tmp_path / "video9"),  # no such camera or file
                    "--source-timeout", "1",
                    "--set", f"attitude.mavlink_url=udpin:127.0.0.1:{free_port()}",
                    "--set", "zenoh.connect=[]",
                    "--set", f"zenoh.listen=[tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}]"])
    try:
        assert proc.wait(60) == 1
        assert proc.stderr is not None
        err = proc.stderr.read()
        assert "gave up after 1 s (--source-timeout)" in err and "Traceback" not in err
    finally:
        _end(proc)
