"""Soak: ONE ``homing fly --repeat`` against ONE ``homing sim`` for the whole run, a fault a cycle.

Usage::

    python bench/soak.py --minutes 60 [--seed 0] [--world configs/worlds/default.yaml]
                         [--cycle-s 60] [--faults F,G] [--out out/soak] [--json FILE]

Real processes, real sockets (loopback): the mock autopilot and its Zenoh camera
(``homing sim``), the companion (``homing fly --repeat``: after each hand-over it waits for
the pilot's take-back and homes again), and in this process a ground-station pilot on the
simulator's ``--gcs`` endpoint, the truth stream and the companion's status. Each cycle of
``--cycle-s`` simulated seconds the pilot takes the vehicle (LOITER), it is put back at the
start, the pilot selects GUIDED and the companion homes, and one fault from a seeded schedule
hits the flight 3 s into the homing (bench/soak_inject.py):

- ``camera_off``, ``occlude``, ``link_cut``: the simulator's own faults, 3 s;
- ``pilot_takeover``: the pilot selects LOITER for 3 s, then GUIDED again;
- ``reboot``: the autopilot restarts in flight (5 s of silence, then sequence numbers, boot
  time, message intervals and mode reset, GUIDED refused until the estimator is ready); the
  pilot selects GUIDED again until it is taken;
- ``zenoh_restart``: the camera simulator's Zenoh session closed for 3 s and opened again;
- ``mavlink_garbage``, ``zenoh_garbage``, ``bearing_flood``, ``stale_frames``,
  ``future_frames``: sent from other sockets / sessions for 3 s;
- ``home_far`` / ``home_near``: the cycle starts 2x / 0.25x as far from home.

Report: per cycle whether the companion was homing when the fault hit, whether it declared
arrival in the cycle within 0.3 m of home (truth), the error; the companion's RSS, open file
descriptors (/proc/PID/fd) and threads (/proc/PID/task) every minute; companion restarts (the
process exiting before the end: it is started again and counted); log lines lost (the
companion's own tick count, in the flight log's final ``stop`` event, minus the ticks the log
holds, plus lines that do not parse). ``stalls`` counts consecutive ticks further apart than
5 control periods without an ``overrun`` event between them (the loop was not scheduled).

Not a test (timings, a loaded machine); figures for the record.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import random
import select
import signal
import socket
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
for path in (REPO, REPO / "bench"):
    if str(path) not in sys.path:
        sys.path.insert(0, str(path))

from soak_inject import (  # noqa: E402
    FAULTS,
    Injector,
    SoakPilot,
    Timing,
    proc_figures,
    schedule,
    start_of,
    world_faults,
)

from companion.config import ZenohConfig  # noqa: E402
from companion.protocol.bearing_codec import decode_status  # noqa: E402
from sim.demo import DemoFiles, _spawn, _stop, _wait_for_companion, free_port, write_inputs  # noqa: E402
from sim.lockstep.world import load_world  # noqa: E402

SAMPLE_S = 60.0


def log_check(path: Path, rate_hz: float) -> dict[str, Any]:
    """Flight log: ticks, events, unparsable lines, stalls, the companion's own tick count."""
    ticks = gaps = bad = events = 0
    last_t: float | None = None
    overrun = False
    counted: int | None = None
    try:
        fh = path.open(encoding="utf-8")
    except OSError:
        return {"ticks": 0, "events": 0, "bad_lines": 0, "gaps": 0, "counted": None}
    with fh:
        for line in fh:
            try:
                rec = json.loads(line)
            except ValueError:
                bad += 1
                continue
            if rec.get("kind") == "tick":
                t = float(rec["t"])
                if last_t is not None and t - last_t > 5.0 / rate_hz and not overrun:
                    gaps += 1
                last_t, overrun = t, False
                ticks += 1
            else:
                events += 1
                # A long tick, a clock step or the hand-over's confirmation (up to 3 s
                # without ticks, by design) explains a gap.
                overrun |= rec.get("event") in ("overrun", "clock_step", "handover")
                if rec.get("event") == "stop":
                    counted = rec.get("ticks")
    return {"ticks": ticks, "events": events, "bad_lines": bad, "gaps": gaps,
            "counted": counted}


def lost(logc: dict[str, Any]) -> int | None:
    """Ticks the companion counted that its log lacks, plus unparsable lines (None: no
    final count, the process did not end cleanly)."""
    if logc["counted"] is None:
        return None
    return int(logc["counted"]) - int(logc["ticks"]) + int(logc["bad_lines"])


class Cycles:
    """Per-cycle outcomes from the status (arrivals, state at the fault) and the truth."""

    def __init__(self, plan: list[str], cycle_s: float, fault_at_s: float) -> None:
        self.plan, self.cycle_s, self.fault_at_s = plan, cycle_s, fault_at_s
        self.rows = [{"cycle": i, "fault": f, "state_at_fault": None, "declared": False,
                      "error_m": None, "declared_at_s": None} for i, f in enumerate(plan)]
        self.arrivals = 0

    def index(self, t_s: float) -> int:
        return min(int(t_s // self.cycle_s), len(self.plan) - 1)

    def on_status(self, t_s: float, state: str, arrivals: int, distance_m: float) -> None:
        row = self.rows[self.index(t_s)]
        phase = t_s - row["cycle"] * self.cycle_s
        if phase < self.fault_at_s:  # the last state before the fault starts
            row["state_at_fault"] = state
        if arrivals > self.arrivals:
            self.arrivals = arrivals
            if not row["declared"]:
                row.update(declared=True, error_m=round(distance_m, 3),
                           declared_at_s=round(phase, 2))

    def arrived(self, t_s: float) -> bool:
        return bool(self.rows[self.index(t_s)]["declared"])


def run(args: argparse.Namespace, plan: list[str]) -> dict[str, Any]:
    world = load_world(args.world)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    total_s = len(plan) * args.cycle_s
    files = DemoFiles(out, out / "world.yaml", out / "mission.yaml", out / "flight.jsonl",
                      None, None)
    mav, zen, zen_fly, truth_port, pilot_port = (
        free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_STREAM),
        free_port(socket.SOCK_STREAM), free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_DGRAM))
    timing = Timing(args.fault_at_s, args.fault_for_s, args.reboot_gap_s, args.takeback_at_s)
    flavour = args.flavour or world.file.mavlink.flavour
    write_inputs(world, files, mav, zen, zen_fly, {
        "mavlink": {"flavour": flavour},
        "max_time_s": total_s + args.cycle_s + 30.0, "start": start_of(plan[0], world, args.start_scale),
        "faults": world_faults(plan, world, args.cycle_s, args.start_scale, timing)})
    world = load_world(files.world)
    from companion.io.zenoh_bus import ZenohBus  # noqa: PLC0415

    rng = random.Random(args.seed)
    cycles = Cycles(plan, args.cycle_s, timing.fault_at_s)
    samples: list[dict[str, float]] = []
    restarts: list[dict[str, Any]] = []
    logs = [files.log]
    truth_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    truth_sock.bind(("127.0.0.1", truth_port))
    truth_sock.setblocking(False)
    pilot = SoakPilot(pilot_port, plan, args.cycle_s, timing, flavour)
    inj = Injector(world, mav, zen_fly, rng, timing)
    fly_err = files.fly_log.open("w")
    sim_err = files.sim_log.open("w")

    def spawn_fly(log: Path) -> Any:
        return _spawn(["fly", str(files.mission), "--repeat", "--log", str(log)], fly_err)

    fly = spawn_fly(files.log)
    bus = ZenohBus(ZenohConfig(mode="peer", connect=[f"tcp/127.0.0.1:{zen_fly}"], listen=[],
                               status_key=world.mission.zenoh.status_key),
                   subscribe_bearings=False)
    status_sub = bus.subscribe(world.mission.zenoh.status_key, decode_status)
    waited = _wait_for_companion(status_sub, fly, True)
    print(f"soak: companion up after {waited:.1f} s; {len(plan)} cycles of {args.cycle_s} s",
          file=sys.stderr, flush=True)
    sim = _spawn(["sim", str(files.world), "--truth-out", f"udp:127.0.0.1:{truth_port}",
                  "--gcs", f"udpout:127.0.0.1:{pilot_port}"], sim_err)
    t_s, distance, seq = 0.0, math.nan, 0
    t_wall0 = time.monotonic()
    next_sample = t_wall0 + 5.0  # the first sample once the loop runs, then every minute
    printed = -1
    try:
        # The last cycle may finish its homing for one more cycle's length.
        while (t_s < total_s or (not cycles.rows[-1]["declared"]
                                 and t_s < total_s + args.cycle_s)) and sim.poll() is None:
            select.select([truth_sock], [], [], 0.02)
            with contextlib.suppress(BlockingIOError):
                while True:
                    msg = json.loads(truth_sock.recv(65536))
                    t_s = float(msg["t"])
                    distance = float(np.linalg.norm(np.asarray(msg["position"]) - world.home_m))
            got = status_sub.latest()
            if got is not None and got.seq != seq:
                seq = got.seq
                st = got.value
                cycles.on_status(t_s, st.state, int(st.extra.get("arrivals", 0)), distance)
            pilot.step(t_s, cycles.arrived(t_s))
            i = cycles.index(t_s)
            inj.step(plan[i], i, t_s - i * args.cycle_s)
            if i != printed and i > 0:
                printed = i
                r = cycles.rows[i - 1]
                print(f"soak: cycle {i - 1} {r['fault']}: at the fault {r['state_at_fault']}, "
                      f"declared {r['declared']} err {r['error_m']} m", file=sys.stderr,
                      flush=True)
            now = time.monotonic()
            if now >= next_sample:
                next_sample = now + args.sample_s
                fig = proc_figures(fly.pid)
                if fig is not None:
                    samples.append({"wall_min": round((now - t_wall0) / 60.0, 2),
                                    "sim_s": round(t_s, 1), **fig})
            if fly.poll() is not None:  # a companion restart: count it, start another
                restarts.append({"sim_s": round(t_s, 1), "exit": fly.returncode})
                logs.append(out / f"flight.{len(logs)}.jsonl")
                fly = spawn_fly(logs[-1])
    finally:
        sim_early = sim.poll()  # the simulator ended before the run did (None: it ran on)
        if sim_early is not None:
            print(f"soak: the simulator exited early (status {sim_early}); see "
                  f"{files.sim_log}", file=sys.stderr, flush=True)
        fly_exit = _stop(fly, signal.SIGINT, 10.0)
        _stop(sim, signal.SIGTERM, 10.0)
        bus.close()
        inj.close()
        pilot.close()
        truth_sock.close()
        fly_err.close()
        sim_err.close()
    checks = [log_check(p, world.mission.control.rate_hz) for p in logs]
    return {"seed": args.seed, "flavour": flavour, "cycle_s": args.cycle_s, "sim_s": round(t_s, 1),
            "wall_s": round(time.monotonic() - t_wall0, 1), "cycles": cycles.rows,
            "samples": samples, "restarts": restarts, "companion_exit": fly_exit,
            "simulator_exited_early": sim_early,
            "logs": checks, "injected": inj.injected, "pilot_requests": pilot.requests}


def summary(r: dict[str, Any]) -> str:
    rows = [f"{'cycle':>5} {'fault':<16} {'at the fault':<12} {'declared':>8} {'err m':>7} "
            f"{'at s':>6}"]
    for c in r["cycles"]:
        err = c["error_m"]
        rows.append(f"{c['cycle']:>5} {c['fault']:<16} {c['state_at_fault']!s:<12} "
                    f"{c['declared']!s:>8} {err if err is not None else math.nan:>7.3f} "
                    f"{c['declared_at_s'] if c['declared_at_s'] is not None else '-':>6}")
    rows.append(f"{'min':>6} {'RSS MB':>8} {'fds':>4} {'threads':>7}")
    for s in r["samples"]:
        rows.append(f"{s['wall_min']:>6.1f} {s['rss_mb']:>8.1f} {s['fds']:>4.0f} "
                    f"{s['threads']:>7.0f}")
    cyc = r["cycles"]
    faulted = [c for c in cyc if c["fault"] != "none"]
    hit = [c for c in faulted if c["state_at_fault"] in ("HOMING", "HOLD")]
    within = [c for c in cyc if c["declared"] and c["error_m"] is not None and c["error_m"] <= 0.3]
    survived = [c for c in hit if c in within]
    s = r["samples"]
    growth = s[-1]["rss_mb"] - s[0]["rss_mb"] if s else math.nan
    fds = sorted({int(x["fds"]) for x in s})
    thr = sorted({int(x["threads"]) for x in s})
    losses = [lost(c) for c in r["logs"]]
    lost_text = "unknown (no final count)" if None in losses else str(sum(x or 0 for x in losses))
    rows.append(
        f"faults that hit the homing and were survived (declared within 0.3 m in the cycle) "
        f"{len(survived)}/{len(hit)} (of {len(faulted)} faults); homing runs declared within "
        f"0.3 m {len(within)}/{len(cyc)}; companion restarts {len(r['restarts'])}; RSS growth "
        f"{growth:+.1f} MB (first to last sample); fds {fds}; threads {thr}; log lines lost "
        f"{lost_text} ({sum(c['ticks'] for c in r['logs'])} ticks logged); loop stalls > 5 "
        f"periods {sum(c['gaps'] for c in r['logs'])}; {r['sim_s']} s simulated in "
        f"{r['wall_s']} s")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--minutes", type=float, default=10.0, help="length of the run (simulated "
                   "time, real time on an idle machine)")
    p.add_argument("--cycles", type=int, default=None, help="number of cycles instead")
    p.add_argument("--cycle-s", type=float, default=60.0, help="simulated s per cycle")
    p.add_argument("--start-scale", type=float, default=1.0, help="start this fraction of the "
                   "world's start-home distance from home (short runs for tests)")
    p.add_argument("--fault-at-s", type=float, default=Timing.fault_at_s,
                   help="simulated s into a cycle when its fault starts (the take-back is at 2)")
    p.add_argument("--fault-for-s", type=float, default=Timing.fault_for_s)
    p.add_argument("--reboot-gap-s", type=float, default=Timing.reboot_gap_s,
                   help="the rebooting autopilot's silence")
    p.add_argument("--takeback-at-s", type=float, default=Timing.takeback_at_s,
                   help="simulated s into a cycle when the pilot selects GUIDED")
    p.add_argument("--no-baseline", action="store_true",
                   help="no fault-free cycle 0: every cycle has a fault")
    p.add_argument("--sample-s", type=float, default=SAMPLE_S,
                   help="wall s between two /proc samples of the companion")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--world", type=Path, default=REPO / "configs" / "worlds" / "default.yaml")
    p.add_argument("--flavour", choices=["ardupilot", "px4"], default=None,
                   help="the mock autopilot's flavour (default: the world's)")
    p.add_argument("--out", type=Path, default=REPO / "out" / "soak")
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--faults", default=None, help="comma-separated faults to draw from "
                   f"(default all: {', '.join(FAULTS)})")
    args = p.parse_args(argv)
    pool = args.faults.split(",") if args.faults else None
    if pool and any(f not in FAULTS for f in pool):
        p.error(f"--faults: choose from {', '.join(FAULTS)}")
    n = args.cycles if args.cycles is not None else max(
        2, math.floor(args.minutes * 60.0 / args.cycle_s))
    plan = (schedule(args.seed, n, pool) if args.no_baseline
            else ["none", *schedule(args.seed, n - 1, pool)])
    report = run(args, plan)
    print(summary(report))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1) + "\n")
    ok = (not report["restarts"] and all(c["declared"] for c in report["cycles"])
          and all(lost(c) == 0 for c in report["logs"]))
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
