"""Soak: ``homing fly`` against ``homing sim`` (real processes, real sockets), one fault a cycle.

Usage::

    python bench/soak.py --minutes 10 [--seed 0] [--world configs/worlds/default.yaml]
                         [--faults F,G] [--out out/soak] [--cycle-s 120] [--json out/soak/soak.json]

Each cycle (20-80 s of wall time; at most ``--cycle-s`` simulated) is one homing run of the networked demo
(:func:`sim.demo.run_demo`: ``homing sim`` with its mock autopilot and Zenoh camera,
``homing fly``, a ground-station pilot) from the world's start, with one fault from a seeded
schedule, injected by real mechanisms while the companion homes:

- ``camera_off``, ``occlude``, ``link_cut`` (MAVLink datagrams dropped both ways),
  ``pilot_takeover`` (the pilot switches to LOITER and back): the simulator's own faults
  (world ``faults``), 3 s from 4 s into the run;
- ``mavlink_garbage``: random datagrams and oversized ones (60 kB) sent to the companion's
  MAVLink port from another socket, for 3 s;
- ``zenoh_garbage``: random and oversized (70 kB) payloads on the bearings key, from a
  separate Zenoh session connected to the companion, for 3 s;
- ``bearing_flood``: 3,000 well-formed frames of unknown landmarks in a burst;
- ``stale_frames`` / ``future_frames``: frames of the true ids stamped 3 s ago / an hour
  ahead, wrong bearings, 30 Hz for 3 s;
- ``home_far`` / ``home_near``: the run starts 2x / 0.25x as far from home.

A cycle passes when the companion declares arrival within 0.3 m of home (truth) and exits 0
with no traceback. A homing run ends the ``homing fly`` process by design (ARRIVED -> DONE,
the hand-over), so each cycle starts the companion (and the simulator: the vehicle back at the
start) anew; "restarts" counts companion runs that ended otherwise (a crash, a non-zero exit,
a traceback). Every few seconds the companion's RSS, open file descriptors and threads are read
from /proc. The flight log is written line by line, synchronously, from the loop (a tick whose
line could not be written would have raised in the loop): a lost line shows as one that does not
parse or a log without its final ``stop`` event. Apart from that, ``stalls`` counts consecutive
ticks further apart than 5 control periods with no ``overrun`` event between them: the loop did
not run (the process was not scheduled, on a loaded machine), nothing was lost.

Not a test (timings and a loaded machine); figures for the record. Loopback only.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import socket
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from companion.config import ZenohConfig  # noqa: E402
from companion.core.types import BearingFrame, Detection  # noqa: E402
from companion.protocol.bearing_codec import encode_bearings  # noqa: E402
from sim.demo import DemoPorts, Watcher, run_demo  # noqa: E402
from sim.lockstep.world import World, load_world  # noqa: E402

FAULTS = ["camera_off", "occlude", "link_cut", "pilot_takeover", "mavlink_garbage",
          "zenoh_garbage", "bearing_flood", "stale_frames", "future_frames", "home_far",
          "home_near"]
FAULT_AFTER_S, FAULT_FOR_S = 2.0, 3.0
"""A fault starts this long after the companion starts homing (simulated s) and lasts this."""

SIM_FAULT_AT_S = 14.0
"""Where the simulator's own faults go before the first cycle has measured when the companion
is ready (the simulator's clock starts before the companion has imported its libraries: on a
loaded 2-core machine its first status comes 4-10 s in)."""


def schedule(seed: int, n: int) -> list[str]:
    """``n`` faults drawn from :data:`FAULTS` with ``seed`` (each once before any repeats)."""
    rng = random.Random(seed)
    out: list[str] = []
    while len(out) < n:
        batch = FAULTS[:]
        rng.shuffle(batch)
        out.extend(batch)
    return out[:n]


def world_overrides(fault: str, world: World, cycle_s: float,
                    at_s: float = SIM_FAULT_AT_S) -> dict[str, Any]:
    """The world keys a fault changes (the simulator's own faults at ``at_s``, the start)."""
    over: dict[str, Any] = {"max_time_s": cycle_s}
    sim_fault = {"camera_off": {"kind": "camera_off"},
                 "occlude": {"kind": "occlude", "landmark": world.landmark_ids[0]},
                 "link_cut": {"kind": "link_cut"},
                 "pilot_takeover": {"kind": "mode", "mode": "LOITER"}}.get(fault)
    if sim_fault is not None:
        over["faults"] = [{**sim_fault, "at_s": at_s, "duration_s": FAULT_FOR_S}]
    if fault in ("home_far", "home_near"):
        scale = 2.0 if fault == "home_far" else 0.25
        start = world.home_m + scale * (world.start_m - world.home_m)
        over["start"] = [float(x) for x in start]
    return over


def proc_figures(pid: int) -> dict[str, float] | None:
    """RSS (MB), open file descriptors and threads of ``pid`` from /proc, or None if gone."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
        fds = len(os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return None
    fields = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
    if "VmRSS" not in fields:  # exited, not yet reaped (a zombie has no memory)
        return None
    return {"rss_mb": int(fields["VmRSS"].split()[0]) / 1024.0, "fds": fds,
            "threads": int(fields["Threads"].strip())}


def find_companion(mission: Path) -> int | None:
    """The pid of the ``homing fly`` process flying ``mission`` (from /proc cmdlines)."""
    needle = str(mission).encode()
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            cmd = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"fly" in cmd and needle in cmd:
            return int(entry)
    return None


class Injector:
    """The ``on_tick`` hook of one cycle: runtime faults and /proc samples."""

    def __init__(self, fault: str, world: World, out_dir: Path, rng: random.Random) -> None:
        self.fault, self.world, self.rng = fault, world, rng
        self.mission = out_dir / "mission.yaml"
        self.pid: int | None = None
        self.samples: list[dict[str, float]] = []
        self.injected = 0
        self._next_sample = 0.0
        self._next_put = 0.0
        self._bus: Any = None
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", 0))
        self._flooded = False
        self.homing_at_s: float | None = None
        """Simulated time of the first status showing HOMING."""

    def __call__(self, watcher: Watcher, ports: DemoPorts) -> None:
        now = time.monotonic()
        if self.pid is None:
            self.pid = find_companion(self.mission)
        # Sampled once the companion publishes its status (start-up done).
        if self.pid is not None and watcher.status is not None and now >= self._next_sample:
            self._next_sample = now + 5.0
            fig = proc_figures(self.pid)
            if fig is not None:
                self.samples.append({"t": watcher.t_s, **fig})
        if self.homing_at_s is None:
            if watcher.status is None or watcher.status.state != "HOMING":
                return
            self.homing_at_s = watcher.t_s
        start = self.homing_at_s + FAULT_AFTER_S
        if not start <= watcher.t_s < start + FAULT_FOR_S:
            return
        if self.fault == "mavlink_garbage":
            for _ in range(5):
                size = self.rng.choice([1, 10, 280, 1500, 60_000])
                self._sock.sendto(self.rng.randbytes(size), ("127.0.0.1", ports.mavlink_udp))
                self.injected += 1
        elif self.fault in ("zenoh_garbage", "bearing_flood", "stale_frames", "future_frames"):
            self._zenoh(ports, now)

    def _zenoh(self, ports: DemoPorts, now: float) -> None:
        key = self.world.mission.zenoh.bearings_key
        if self._bus is None:
            from companion.io.zenoh_bus import ZenohBus  # noqa: PLC0415

            self._bus = ZenohBus(ZenohConfig(mode="peer", connect=[
                f"tcp/127.0.0.1:{ports.fly_zenoh_tcp}"], listen=[]), subscribe_bearings=False)
        if self.fault == "bearing_flood":
            if not self._flooded:
                self._flooded = True
                ids = [f"Z{n}" for n in range(8)]
                for _ in range(3000):
                    self._bus.put(key, self._frame(time.time(), ids))
                    self.injected += 1
            return
        if now < self._next_put:
            return
        self._next_put = now + 1.0 / 30.0
        if self.fault == "zenoh_garbage":
            size = self.rng.choice([0, 5, 300, 70_000])
            self._bus.put(key, self.rng.randbytes(size))
        else:
            lag = 3.0 if self.fault == "stale_frames" else -3600.0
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


def log_check(path: Path, rate_hz: float) -> dict[str, Any]:
    """Flight log lines: ticks, events, unparsable lines, unexplained gaps between ticks."""
    ticks: list[float] = []
    gaps = bad = events = 0
    overrun_since_last = False
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError:
        return {"ticks": 0, "events": 0, "bad_lines": 0, "gaps": 0, "missing": True}
    for line in lines:
        try:
            rec = json.loads(line)
        except ValueError:
            bad += 1
            continue
        if rec.get("kind") == "tick":
            t = float(rec["t"])
            if ticks and t - ticks[-1] > 5.0 / rate_hz and not overrun_since_last:
                gaps += 1
            ticks.append(t)
            overrun_since_last = False
        else:
            events += 1
            overrun_since_last |= rec.get("event") in ("overrun", "clock_step")
    stopped = bool(lines) and '"stop"' in lines[-1]
    return {"ticks": len(ticks), "events": events, "bad_lines": bad, "gaps": gaps,
            "ends_with_stop": stopped}


def homing_span(path: Path, sim_start_unix: float | None) -> tuple[float, float] | None:
    """Simulated times of the first HOMING and of the end of the flight (ARRIVED or the
    log's end), from the flight log's UNIX stamps."""
    if sim_start_unix is None:
        return None
    first = last = None
    end = math.nan
    try:
        for line in path.read_text(encoding="utf-8").splitlines():
            rec = json.loads(line)
            if rec.get("event") == "state" and rec.get("to") == "HOMING" and first is None:
                first = rec["t"]
            if rec.get("event") == "state" and rec.get("to") == "ARRIVED":
                last = rec["t"]
            if last is None and rec.get("kind") == "tick":
                end = rec["t"]
    except (OSError, ValueError):
        return None
    if first is None:
        return None
    return first - sim_start_unix, (last if last is not None else end) - sim_start_unix


def run_cycle(n: int, fault: str, world_path: Path, out: Path, cycle_s: float,
              rng: random.Random, sim_fault_at_s: float = SIM_FAULT_AT_S) -> dict[str, Any]:
    world = load_world(world_path)
    cycle_dir = out / f"cycle{n:03d}_{fault}"
    inj = Injector(fault, world, cycle_dir, rng)
    t0 = time.monotonic()
    try:
        m = run_demo(world_path, cycle_dir, plot=None, log=cycle_dir / "flight.jsonl",
                     json_out=None,
                     world_overrides=world_overrides(fault, world, cycle_s, sim_fault_at_s),
                     quiet=True, on_tick=inj)
    finally:
        inj.close()
    err = m["error_at_declaration_m"]
    declared = bool(m["declared_arrived"]) and err is not None and err <= 0.3
    failure = m["companion_failure"]
    logc = log_check(cycle_dir / "flight.jsonl", world.mission.control.rate_hz)
    status = m["watcher"].status
    extra = status.extra if status is not None else {}
    span = homing_span(cycle_dir / "flight.jsonl", m["sim_start_unix"])
    # Did the fault hit the flight (it starts while the companion homes)?
    if fault in ("home_far", "home_near"):
        hit = span is not None
    elif fault in ("camera_off", "occlude", "link_cut", "pilot_takeover"):
        hit = span is not None and span[0] <= sim_fault_at_s <= span[1]
    else:
        hit = inj.injected > 0
    counters = {k: extra.get(k) for k in ("bearing_msgs_rejected", "mavlink_rejected",
                                          "mavlink_bytes_discarded", "frames_stale",
                                          "frames_future", "overruns", "send_errors")}
    return {"cycle": n, "fault": fault, "declared_within_0p3m": declared,
            "error_at_declaration_m": err, "time_to_arrival_s": m["time_to_arrival_s"],
            "companion_exit": m["companion_exit"], "companion_failure": failure,
            "survived": failure is None and declared, "injected": inj.injected,
            "companion_counters": counters, "fault_hit_flight": hit,
            "homing_from_s": None if span is None else round(span[0], 2),
            "proc": inj.samples, "log": logc, "wall_s": round(time.monotonic() - t0, 1)}


def _lost(logc: dict[str, Any]) -> int:
    return int(logc["bad_lines"]) + (0 if logc.get("ends_with_stop") else 1)


def summary(cycles: list[dict[str, Any]]) -> str:
    rows = [f"{'cycle':>5} {'fault':<16} {'hit':>5} {'declared':>8} {'err m':>7} {'exit':>4} "
            f"{'RSS MB min-max':>15} {'fds':>7} {'thr':>7} {'ticks':>6} {'stalls':>6} {'lost':>4}"]
    for c in cycles:
        p = c["proc"]
        rss = f"{min(s['rss_mb'] for s in p):.1f}-{max(s['rss_mb'] for s in p):.1f}" if p else "-"
        fds = f"{min(s['fds'] for s in p):.0f}-{max(s['fds'] for s in p):.0f}" if p else "-"
        thr = f"{min(s['threads'] for s in p):.0f}-{max(s['threads'] for s in p):.0f}" if p else "-"
        err = c["error_at_declaration_m"]
        rows.append(f"{c['cycle']:>5} {c['fault']:<16} {c['fault_hit_flight']!s:>5} "
                    f"{c['declared_within_0p3m']!s:>8} "
                    f"{err if err is not None else math.nan:>7.3f} {c['companion_exit']!s:>4} "
                    f"{rss:>15} {fds:>7} {thr:>7} {c['log']['ticks']:>6} {c['log']['gaps']:>6} "
                    f"{_lost(c['log']):>4}")
    survived = sum(c["survived"] and c["fault_hit_flight"] for c in cycles)
    restarts = sum(c["companion_failure"] is not None for c in cycles)
    rows.append(f"faults hit the flight and survived {survived}/{len(cycles)}; homing runs "
                f"declared within 0.3 m "
                f"{sum(c['declared_within_0p3m'] for c in cycles)}/{len(cycles)}; companion "
                f"restarts (failed runs) {restarts}; log lines lost "
                f"{sum(_lost(c['log']) for c in cycles)}; loop stalls > 5 periods "
                f"{sum(c['log']['gaps'] for c in cycles)}")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--minutes", type=float, default=10.0)
    p.add_argument("--cycles", type=int, default=None, help="number of cycles (default: minutes)")
    # The simulator's clock runs from its start; on a loaded machine the companion starts
    # homing 5-50 s later: 120 s leaves room for the run after that.
    p.add_argument("--cycle-s", type=float, default=120.0, help="longest run, simulated s")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--world", type=Path, default=REPO / "configs" / "worlds" / "default.yaml")
    p.add_argument("--out", type=Path, default=REPO / "out" / "soak")
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--faults", default=None, help="comma-separated faults instead of the "
                   f"seeded schedule ({', '.join(FAULTS)})")
    args = p.parse_args(argv)
    # A run takes 20-40 s of wall time: enough cycles to fill the minutes (the deadline ends it).
    n = args.cycles if args.cycles is not None else max(1, math.ceil(args.minutes * 6))
    plan = args.faults.split(",") if args.faults else schedule(args.seed, n)
    if any(f not in FAULTS for f in plan):
        p.error(f"--faults: choose from {', '.join(FAULTS)}")
    deadline = time.monotonic() + args.minutes * 60.0
    rng = random.Random(args.seed)
    cycles: list[dict[str, Any]] = []
    at_s = SIM_FAULT_AT_S
    for i, fault in enumerate(plan):
        if time.monotonic() >= deadline and cycles:
            break
        c = run_cycle(i, fault, args.world, args.out, args.cycle_s, rng, at_s)
        if c["homing_from_s"] is not None:  # the next simulator faults 3 s into the homing
            at_s = c["homing_from_s"] + 3.0
        cycles.append(c)
        print(f"cycle {i} {fault}: declared {c['declared_within_0p3m']} "
              f"(err {c['error_at_declaration_m']}), exit {c['companion_exit']}, "
              f"failure {c['companion_failure']}, injected {c['injected']}, "
              f"{c['companion_counters']}, {c['wall_s']} s", file=sys.stderr, flush=True)
    text = summary(cycles)
    print(text)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"seed": args.seed, "cycles": cycles}, indent=1) + "\n")
    return 0 if all(c["survived"] for c in cycles) else 1


if __name__ == "__main__":
    raise SystemExit(main())
