"""The companion under test: ``homing fly`` as its own process, and the status it publishes.

``python -m companion.cli fly MISSION --log flight.jsonl`` from this interpreter, in its own
session, stderr to ``fly.stderr.txt``; stopped with SIGINT (it brakes with zero-velocity
setpoints and exits). Its status comes back on Zenoh (docs/interfaces.md) and is kept with
its receive time: the measures' time 0 is the first status in HOMING.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from bench.sitl import REPO
from bench.sitl.detect_process import proc_cpu_s
from companion.protocol.bearing_codec import StatusMessage, decode_status

log = logging.getLogger("sitl_flight")


class StatusLog:
    """Every status the companion publishes, with its receive time (a Zenoh decode hook)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.items: list[tuple[float, StatusMessage]] = []

    def decode(self, payload: bytes) -> StatusMessage:
        """Decode one status payload and keep it (UNIX receive time)."""
        status = decode_status(payload)
        with self._lock:
            self.items.append((time.time(), status))
        return status

    def snapshot(self) -> list[tuple[float, StatusMessage]]:
        with self._lock:
            return list(self.items)

    def latest(self) -> tuple[float, StatusMessage] | None:
        with self._lock:
            return self.items[-1] if self.items else None

    def first(self, pred: Callable[[StatusMessage], bool]) -> float | None:
        """The receive time of the first status for which ``pred`` holds, or None."""
        with self._lock:
            return next((t for t, s in self.items if pred(s)), None)


CPU_SAMPLE_S = 0.5
"""How often :meth:`CompanionProcess.poll` reads the companion's CPU time (s)."""


class CompanionProcess:
    """``python -m companion.cli fly MISSION --log LOG``, its own session, stderr to a file."""

    def __init__(self, mission: Path, flight_log: Path, stderr_path: Path) -> None:
        self.stderr_path = stderr_path
        self._err = stderr_path.open("w")
        self.started_s = time.time()
        # It inherits this process's nice value (--renice) and passes it to all its threads.
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "companion.cli", "fly", str(mission), "--log", str(flight_log)],
            cwd=REPO, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=self._err,
            start_new_session=True)
        self.exited_s: float | None = None
        self.cpu_samples: list[tuple[float, float]] = []
        """(UNIX s, the process's CPU s) read at most every :data:`CPU_SAMPLE_S` by
        :meth:`poll` while it runs (the flight polls it from the hand-over on)."""
        log.info("homing fly started (pid %d): %s", self.proc.pid, mission)

    def poll(self) -> int | None:
        """The exit status, or None while it runs (the first time it is seen, logged and timed);
        while it runs, its CPU time is sampled (:attr:`cpu_samples`)."""
        code = self.proc.poll()
        if code is None:
            now = time.time()
            if not self.cpu_samples or now - self.cpu_samples[-1][0] >= CPU_SAMPLE_S:
                cpu = proc_cpu_s(self.proc.pid)
                if cpu is not None:
                    self.cpu_samples.append((now, cpu))
        if code is not None and self.exited_s is None:
            self.exited_s = time.time()
            log.info("homing fly exited with status %d", code)
        return code

    def cpu_percent(self, since_s: float | None = None) -> float | None:
        """The companion's CPU from its first sample at or after ``since_s`` (UNIX s: the first
        HOMING status, so that its start-up, imports and the Zenoh session, is outside; None:
        the first sample) to the last before it exited, % of one core. None under 2 s."""
        samples = [x for x in self.cpu_samples if since_s is None or x[0] >= since_s]
        if len(samples) < 2:
            return None
        (t0, c0), (t1, c1) = samples[0], samples[-1]
        if t1 - t0 < 2.0:
            return None
        return round(100.0 * (c1 - c0) / (t1 - t0), 1)

    def stop(self) -> int | None:
        """SIGINT (the companion brakes with zero-velocity setpoints and exits), SIGKILL after 8 s."""
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(8.0)
            except subprocess.TimeoutExpired:
                log.warning("homing fly ignored SIGINT for 8 s; killing it")
                self.proc.kill()
                self.proc.wait(5.0)
        self.poll()
        self._err.close()
        return self.proc.returncode
