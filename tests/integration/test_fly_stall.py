"""``homing fly`` stopped for 3 s (SIGSTOP ... SIGCONT) in mid-flight against ``homing sim``.

Real processes (:func:`sim.demo.run_demo`). While the companion is stopped the camera goes on
publishing and the autopilot on streaming; on resume the companion must not fly on what it had
before the stall (a 3 s old bearing or decision) nor on what queued during it (the link drops
that backlog unread, and logs it): its first tick brakes or sends nothing, it
holds (HOLD on stale bearings, or WAIT_LINK on a stale link) until fresh bearings confirm its
tracks, then homes and declares arrival. Checked from the flight log, which
stamps every tick (UNIX s) with the action sent. The wall-clock step has no process test (it
would need to set the machine's clock); tests/unit/test_app_clocks.py covers it with fake clocks.

A guard more than a regression test: the tracker's hold_s (0.3 s) already kept the old loop from
flying on 3 s old tracks here; the unit tests are the ones that fail on the old loop. Measured
81 s with a 13 m start and 1.5 m/s on a machine loaded by a fuzz run and a soak; a 5-6 m start
keeps it shorter.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import time
from pathlib import Path
from typing import Any

import pytest

from sim.demo import DemoPorts, Watcher, run_demo
from tests.conftest import CONFIGS
from tests.integration.test_demo_e2e import close_start

pytestmark = pytest.mark.slow

STALL_S = 3.0


def _companion_pid(mission: Path) -> int | None:
    needle = str(mission).encode()
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                cmd = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if b"fly" in cmd and needle in cmd:
                return int(entry)
    return None


class Staller:
    """on_tick hook: SIGSTOP the companion 2 s (wall) into HOMING, SIGCONT 3 s later."""

    def __init__(self, mission: Path) -> None:
        self.mission = mission
        self.pid: int | None = None
        self.homing_at: float | None = None
        self.stopped_at: float | None = None
        self.resumed_at: float | None = None

    def __call__(self, watcher: Watcher, ports: DemoPorts) -> None:
        now = time.monotonic()
        if self.homing_at is None:
            if watcher.status is not None and watcher.status.state == "HOMING":
                self.homing_at = now
                self.pid = _companion_pid(self.mission)
            return
        if self.pid is None:
            return
        if self.stopped_at is None and now - self.homing_at >= 2.0:
            os.kill(self.pid, signal.SIGSTOP)
            self.stopped_at = now
        elif self.stopped_at is not None and self.resumed_at is None and \
                now - self.stopped_at >= STALL_S:
            os.kill(self.pid, signal.SIGCONT)
            self.resumed_at = now

    def close(self) -> None:
        if self.pid is not None and self.stopped_at is not None and self.resumed_at is None:
            os.kill(self.pid, signal.SIGCONT)  # never leave a stopped process behind


def test_after_a_3_s_sigstop_the_companion_brakes_holds_and_homes_again(tmp_path: Path) -> None:
    hook = Staller(tmp_path / "mission.yaml")
    overrides = {"start": close_start(CONFIGS / "worlds" / "default.yaml")}
    try:
        m = run_demo(CONFIGS / "worlds" / "default.yaml", tmp_path, plot=None,
                     log=tmp_path / "flight.jsonl", json_out=None, world_overrides=overrides,
                     quiet=True, on_tick=hook)
    finally:
        hook.close()
    assert hook.resumed_at is not None, "the companion was never stalled"
    records: list[dict[str, Any]] = [json.loads(x) for x in
                                     (tmp_path / "flight.jsonl").read_text().splitlines()]
    ticks = [r for r in records if r["kind"] == "tick"]
    # The stall: the one gap of about 3 s between two ticks (the loop did not run).
    gaps = [(a["t"], b["t"]) for a, b in itertools.pairwise(ticks)
            if b["t"] - a["t"] > 0.8 * STALL_S]
    assert len(gaps) == 1, gaps
    resumed = gaps[0][1]
    after = [r for r in records if r["t"] >= resumed]
    first_tick = next(r for r in after if r["kind"] == "tick")
    # Not the decision of 3 s ago: a brake, or nothing at all where the link's news is old too.
    # The link drops unread what its UDP socket queued during the stall (a full receive buffer
    # keeps the stall's oldest datagrams: a 3 s old heartbeat, mode and velocity), so the
    # autopilot counts as last seen before the stall: lost (WAIT_LINK, which sends nothing)
    # until its next heartbeat, at most 1 s later.
    dropped = [r for r in after if r.get("event") == "mavlink_backlog_dropped"]
    assert dropped and dropped[0]["bytes"] > 0, dropped
    assert first_tick["action"] in ("stop", "silent"), first_tick
    # No acceleration before the companion stopped flying (HOLD on the stale bearings, or
    # WAIT_LINK on the stale link) and came back to HOMING on fresh bearings.
    first_accel = next(r["t"] for r in after if r["kind"] == "tick" and r["action"] == "accel")
    states = [(r["t"], r["to"], r["reason"]) for r in after if r.get("event") == "state"]
    assert any(to in ("HOLD", "WAIT_LINK") and t < first_accel for t, to, _ in states), states
    assert any(to == "HOMING" and why in ("bearings back", "homing") and t <= first_accel
               for t, to, why in states), states
    # ... and it survived: arrival declared within the world's radius, exit 0, no traceback.
    assert m["companion_failure"] is None and m["companion_exit"] == 0
    assert m["declared_arrived"] and m["error_at_declaration_m"] <= 0.3
