"""A short seeded soak (bench/soak.py): ONE ``homing fly --repeat`` and ONE ``homing sim`` for
three cycles, each a fault while homing, each ended by a declaration and a hand-over, then a
take-back and the next homing, in the same companion process.

Generous on time (a loaded machine runs the processes late; the cycles are simulated time),
strict on behaviour: no companion restart, every homing declared within 0.3 m of home (truth),
the flight log holding every tick the companion counted, and the companion's file descriptors
the same in every sample. About 40 s of wall time (the processes' start-up included).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]

REPO = Path(__file__).resolve().parents[2]
# Faults that fit a short cycle (the reboot, with its 5 s of silence and the estimator's
# 5 s, has its own test: tests/closed_loop/test_autopilot_reboot.py).
POOL = "pilot_takeover,zenoh_restart,link_cut,mavlink_garbage,zenoh_garbage,stale_frames"


def test_a_short_seeded_soak_rehomes_in_one_companion_process(tmp_path: Path) -> None:
    out = tmp_path / "soak"
    cmd = [sys.executable, str(REPO / "bench" / "soak.py"), "--cycles", "3", "--no-baseline",
           "--cycle-s", "8", "--takeback-at-s", "1", "--start-scale", "0.12",
           "--fault-at-s", "2.5", "--fault-for-s", "1.5", "--faults", POOL, "--seed", "0",
           "--out", str(out), "--json", str(tmp_path / "soak.json")]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        stdout, stderr = proc.communicate(timeout=200)
    finally:
        if proc.poll() is None:  # the soak and the processes it started
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 0, stdout + stderr
    report = json.loads((tmp_path / "soak.json").read_text())
    cycles = report["cycles"]
    assert [c["fault"] for c in cycles] == [c["fault"] for c in cycles if c["fault"] in POOL]
    assert len(cycles) == 3
    assert report["restarts"] == []  # one companion process throughout
    assert all(c["state_at_fault"] in ("HOMING", "HOLD") for c in cycles)  # the fault hit it
    assert all(c["declared"] and c["error_m"] <= 0.3 for c in cycles)
    (log,) = report["logs"]
    assert log["counted"] is not None and log["counted"] == log["ticks"] > 0
    assert log["bad_lines"] == 0
    assert len({s["fds"] for s in report["samples"]}) == 1
