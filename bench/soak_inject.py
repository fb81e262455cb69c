"""The soak's schedule, its pilot and its runtime faults (bench/soak.py).

One cycle of ``cycle_s`` simulated seconds per fault, all in one ``homing sim`` and one
``homing fly --repeat``:

- ``t_i`` (the cycle's start): the pilot selects LOITER (if the companion's hand-over has not
  already); ``t_i + 1``: the vehicle is put back at a start (world fault ``reposition``);
  ``t_i + 2``: the pilot selects GUIDED again (the take-back), and the companion homes;
- ``t_i + FAULT_AT_S``: the cycle's fault, for ``FAULT_FOR_S`` (a reboot's silence lasts
  ``REBOOT_GAP_S``);
- the companion declares arrival and hands over (LOITER); the pilot leaves it there until
  the next cycle. After a reboot the pilot selects GUIDED again every second until the
  autopilot takes it (it refuses GUIDED until its estimator is ready).

Cycle 0 starts at the world's start without a reposition. Loopback only. Mode names are
ArduPilot's; with the PX4 flavour (``bench/soak.py --flavour px4``) the pilot's LOITER is
Hold (AUTO_LOITER) and GUIDED is OFFBOARD.
"""

from __future__ import annotations

import contextlib
import os
import random
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from companion.config import ZenohConfig
from companion.core.types import BearingFrame, Detection
from companion.protocol.bearing_codec import encode_bearings
from companion.protocol.mavlink_events import Flavour, intent_mode
from sim.lockstep.world import World
from sim.pilot import DemoPilot

SIM_FAULTS = {"camera_off": {"kind": "camera_off"}, "link_cut": {"kind": "link_cut"},
              "reboot": {"kind": "reboot"}, "zenoh_restart": {"kind": "zenoh_restart"}}
RUNTIME_FAULTS = ("mavlink_garbage", "zenoh_garbage", "bearing_flood", "stale_frames",
                  "future_frames")
FAULTS = ["camera_off", "occlude", "link_cut", "pilot_takeover", "reboot", "zenoh_restart",
          *RUNTIME_FAULTS, "home_far", "home_near"]
TAKEBACK_AT_S = 2.0
"""Into a cycle: the pilot's GUIDED (the vehicle is put back at the start half-way there)."""
FAULT_AT_S, FAULT_FOR_S = 5.0, 3.0
"""Into a cycle (simulated s): when the fault starts (about 3 s into the homing) and lasts."""
REBOOT_GAP_S = 5.0
"""The rebooting autopilot's silence: longer than the companion's ``timeouts.autopilot_s``."""
PILOT_RETRY_S = 1.0


@dataclass(frozen=True)
class Timing:
    """Where a cycle's fault goes (simulated s into the cycle) and how long it lasts."""

    fault_at_s: float = FAULT_AT_S
    fault_for_s: float = FAULT_FOR_S
    reboot_gap_s: float = REBOOT_GAP_S
    takeback_at_s: float = TAKEBACK_AT_S
    """The pilot's GUIDED; the vehicle is put back at the start half-way there."""

    def in_fault(self, phase_s: float) -> bool:
        return self.fault_at_s <= phase_s < self.fault_at_s + self.fault_for_s


def schedule(seed: int, n: int, faults: list[str] | None = None) -> list[str]:
    """``n`` faults drawn from ``faults`` (default :data:`FAULTS`) with ``seed``, each once
    before any repeats."""
    rng = random.Random(seed)
    pool = faults or FAULTS
    out: list[str] = []
    while len(out) < n:
        batch = pool[:]
        rng.shuffle(batch)
        out.extend(batch)
    return out[:n]


def start_of(fault: str, world: World, start_scale: float) -> list[float]:
    """Where a cycle starts: the world's start (scaled toward home by ``start_scale``),
    twice / a quarter as far for ``home_far`` / ``home_near``."""
    scale = start_scale * {"home_far": 2.0, "home_near": 0.25}.get(fault, 1.0)
    return [float(x) for x in world.home_m + scale * (world.start_m - world.home_m)]


def world_faults(plan: list[str], world: World, cycle_s: float, start_scale: float,
                 timing: Timing = Timing()) -> list[dict[str, Any]]:
    """The world's ``faults`` for a plan (``plan[0]`` flies from the world's start, which the
    caller sets to :func:`start_of` it)."""
    out: list[dict[str, Any]] = []
    for i, fault in enumerate(plan):
        t0 = i * cycle_s
        if i > 0:
            out.append({"kind": "reposition", "at_s": t0 + timing.takeback_at_s / 2.0,
                        "duration_s": 1.0,
                        "position": start_of(fault, world, start_scale)})
        at = t0 + timing.fault_at_s
        if fault in SIM_FAULTS:
            dur = timing.reboot_gap_s if fault == "reboot" else timing.fault_for_s
            out.append({**SIM_FAULTS[fault], "at_s": at, "duration_s": dur})
        elif fault == "occlude":
            out.append({"kind": "occlude", "landmark": world.landmark_ids[0], "at_s": at,
                        "duration_s": timing.fault_for_s})
    return out


class SoakPilot:
    """The ground-station pilot of the soak (module docstring), on the simulator's ``--gcs``
    endpoint; asks for the mode the schedule wants at most every :data:`PILOT_RETRY_S`."""

    def __init__(self, port: int, plan: list[str], cycle_s: float,
                 timing: Timing = Timing(), flavour: Flavour = "ardupilot") -> None:
        self.flavour: Flavour = flavour
        self.hold, self.control = intent_mode(flavour, "hold"), intent_mode(flavour, "control")
        self.link = DemoPilot(port, flavour)
        self.plan, self.cycle_s, self.timing = plan, cycle_s, timing
        self.requests = 0
        self._next_s = -1e9

    def wanted(self, t_s: float, arrived_in_cycle: bool) -> str | None:
        """The mode the pilot wants at simulated ``t_s`` (None: leave it as it is)."""
        i = min(int(t_s // self.cycle_s), len(self.plan) - 1)
        phase = t_s - i * self.cycle_s
        if i > 0 and phase < self.timing.takeback_at_s:
            return self.hold
        if self.plan[i] == "pilot_takeover" and self.timing.in_fault(phase):
            return self.hold
        return None if arrived_in_cycle else self.control

    def step(self, t_s: float, arrived_in_cycle: bool) -> None:
        self.link.poll()
        want = self.wanted(t_s, arrived_in_cycle)
        now = time.monotonic()
        if want is None or self.link.mode == want or self.link.peer is None or now < self._next_s:
            return
        self._next_s = now + PILOT_RETRY_S
        frame = self.link.codec.set_mode(1, 1, self.flavour, want)
        with contextlib.suppress(OSError):
            self.link.sock.sendto(frame, self.link.peer)
            self.requests += 1

    def close(self) -> None:
        self.link.close()


def proc_figures(pid: int) -> dict[str, float] | None:
    """RSS (MB), open file descriptors and threads of ``pid`` from /proc, or None if gone."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        fds = len(os.listdir(f"/proc/{pid}/fd"))
        threads = len(os.listdir(f"/proc/{pid}/task"))
    except OSError:
        return None
    fields = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
    if "VmRSS" not in fields:  # exited, not yet reaped (a zombie has no memory)
        return None
    return {"rss_mb": int(fields["VmRSS"].split()[0]) / 1024.0, "fds": fds, "threads": threads}


class Injector:
    """The runtime faults (garbage, floods, stale and future frames) during their window."""

    def __init__(self, world: World, mavlink_port: int, fly_zenoh_port: int,
                 rng: random.Random, timing: Timing = Timing()) -> None:
        self.world, self.rng, self.timing = world, rng, timing
        self.mavlink_port, self.fly_zenoh_port = mavlink_port, fly_zenoh_port
        self.injected = 0
        self._next_put = 0.0
        self._bus: Any = None
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 0))
        self._flooded: set[int] = set()

    def step(self, fault: str, cycle: int, phase_s: float) -> None:
        """Inject ``fault`` if ``phase_s`` (simulated s into the cycle) is in its window."""
        if fault not in RUNTIME_FAULTS or not self.timing.in_fault(phase_s):
            return
        if fault == "mavlink_garbage":
            for _ in range(5):
                size = self.rng.choice([1, 10, 280, 1500, 60_000])
                self._sock.sendto(self.rng.randbytes(size), ("127.0.0.1", self.mavlink_port))
                self.injected += 1
            return
        key = self.world.mission.zenoh.bearings_key
        if self._bus is None:
            from companion.io.zenoh_bus import ZenohBus  # noqa: PLC0415

            self._bus = ZenohBus(ZenohConfig(mode="peer", connect=[
                f"tcp/127.0.0.1:{self.fly_zenoh_port}"], listen=[]), subscribe_bearings=False)
        now = time.monotonic()
        if fault == "bearing_flood":
            if cycle not in self._flooded:
                self._flooded.add(cycle)
                ids = [f"Z{n}" for n in range(8)]
                for _ in range(3000):
                    self._bus.put(key, self._frame(time.time(), ids))
                    self.injected += 1
            return
        if now < self._next_put:
            return
        self._next_put = now + 1.0 / 30.0
        if fault == "zenoh_garbage":
            self._bus.put(key, self.rng.randbytes(self.rng.choice([0, 5, 300, 70_000])))
        else:
            lag = 3.0 if fault == "stale_frames" else -3600.0
            self._bus.put(key, self._frame(time.time() - lag, list(self.world.landmark_ids)))
        self.injected += 1

    def _frame(self, stamp: float, ids: list[str]) -> bytes:
        dets = []
        for lid in ids:
            v = np.array([self.rng.uniform(-1, 1), self.rng.uniform(-1, 1), 1.0])
            dets.append(Detection(lid, v / np.linalg.norm(v)))
        return encode_bearings(BearingFrame(stamp, tuple(dets)))

    def close(self) -> None:
        if self._bus is not None:
            self._bus.close()
        self._sock.close()
