"""``homing detect`` as its own process for ``--camera render``: start, statuses, CPU, stop.

:class:`DetectProcess` runs ``python -m companion.cli detect CAMERA --json OUT`` in its own
session (stderr to a file), keeps the statuses it publishes on Zenoh with their receive times,
reads its CPU time from ``/proc`` before stopping it with SIGINT, and sums it up
(:func:`latency_over`: the latency seen during homing).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench.sitl import REPO

log = logging.getLogger("sitl_flight")


def proc_cpu_s(pid: int) -> float | None:
    """User + system CPU time (s) of a live process from /proc (None if unreadable)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class DetectProcess:
    """``python -m companion.cli detect CAMERA --json OUT`` in its own session, stderr to a file;
    its Zenoh statuses (JSON) are kept by :meth:`on_status`."""

    def __init__(self, camera_file: Path, json_path: Path, stderr_path: Path) -> None:
        self.json_path = json_path
        self._err = stderr_path.open("w")
        self.started_mono = time.monotonic()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "companion.cli", "detect", str(camera_file), "--json",
             str(json_path)], cwd=REPO, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=self._err, start_new_session=True)
        self._lock = threading.Lock()
        self.statuses: list[tuple[float, dict[str, Any]]] = []
        self.cpu_s: float | None = None
        self.wall_s: float | None = None
        self.exit_code: int | None = None
        log.info("homing detect started (pid %d): %s", self.proc.pid, camera_file)

    def on_status(self, payload: bytes) -> dict[str, Any]:
        """A Zenoh decode hook: keep one status with its receive time."""
        status: dict[str, Any] = json.loads(payload)
        with self._lock:
            self.statuses.append((time.time(), status))
        return status

    def latest(self) -> dict[str, Any] | None:
        with self._lock:
            return self.statuses[-1][1] if self.statuses else None

    def wait_publishing(self, timeout_s: float) -> bool:
        """Wait until the detector has published a frame with a detection (False on time-out
        or exit)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and self.proc.poll() is None:
            st = self.latest()
            if st is not None and st.get("published", 0) > 0 and any(st.get("detections", {}).values()):
                return True
            time.sleep(0.1)
        return False

    def stop(self) -> int | None:
        """CPU time read, then SIGINT (it writes its final status), SIGKILL after 6 s."""
        if self.proc.poll() is None:
            self.cpu_s = proc_cpu_s(self.proc.pid)
            self.wall_s = time.monotonic() - self.started_mono
            with contextlib.suppress(ProcessLookupError):
                self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(6.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5.0)
        self.exit_code = self.proc.returncode
        self._err.close()
        return self.exit_code

    def summary(self, t0: float | None = None, t1: float | None = None) -> dict[str, Any]:
        """The detector's figures: final status, CPU % of one core, the latency p50/p99 seen in
        the statuses received between ``t0`` and ``t1`` (UNIX s; each covers 200 frames)."""
        final: dict[str, Any] = {}
        with contextlib.suppress(OSError, ValueError):
            final = json.loads(self.json_path.read_text(encoding="utf-8"))
        with self._lock:
            statuses = list(self.statuses)
        out: dict[str, Any] = {
            "exit": self.exit_code,
            "cpu_percent": (round(100.0 * self.cpu_s / self.wall_s, 1)
                            if self.cpu_s is not None and self.wall_s else None),
            "frames": final.get("frames"), "published": final.get("published"),
            "rejected": final.get("rejected"), "frames_skipped": final.get("frames_skipped"),
            "latency_ms_final": final.get("latency_ms"),
        }
        homing = latency_over(statuses, t0, t1)
        if homing is not None:
            out["latency_ms_homing"] = homing
        return out


def latency_over(statuses: list[tuple[float, dict[str, Any]]], t0: float | None,
                 t1: float | None) -> dict[str, float] | None:
    """Over the detector statuses received in [t0, t1] (UNIX s; None: unbounded), each with
    ``latency_ms`` over its last 200 frames: the median of their p50, the largest p99 and max
    (ms); None without one."""
    lat = [s["latency_ms"] for t, s in statuses
           if (t0 is None or t >= t0) and (t1 is None or t <= t1)
           and isinstance(s.get("latency_ms"), dict) and s["latency_ms"].get("p50") is not None]
    if not lat:
        return None
    return {"p50_median": round(float(np.median([x["p50"] for x in lat])), 1),
            "p99_max": round(max(float(x["p99"]) for x in lat), 1),
            "max": round(max(float(x["max"]) for x in lat), 1)}
