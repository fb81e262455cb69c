"""Benchmark: ``homing fly``'s setpoint rate and the intervals between setpoints under load.

Run: ``.venv/bin/python bench/loop_rate.py TREE [TREE ...] [--rounds N] [--seconds S]
[--busy 0 6] [--k 4] [--log] [--out NAME]``. A tree is a checkout of this repository (``.``,
or ``git archive COMMIT | tar -x -C DIR``); its ``homing fly`` runs with the tree as the working
directory (this venv's packages). Prints one line per case and the medians per tree and load;
saves ``bench/results/NAME.json`` and ``NAME.txt``. Nothing is asserted.

Each case is bench/latency.py's CPU case (its peers from bench/latency_peers.py: the
ArduPilot-like autopilot on loopback UDP, HEARTBEAT 1 Hz and LOCAL_POSITION_NED 25 Hz, every
SET_POSITION_TARGET_LOCAL_NED stamped by the kernel on arrival, SO_TIMESTAMPNS; the camera
publishing k landmarks' frames at 30 Hz on Zenoh; ``control.rate_hz`` 50) with ``--busy B``
extra processes of this interpreter spinning (``while True: pass``, nice 0), started once the
companion is HOMING (so its start-up is not slowed past the bench's timeout), a second before
the warm-up, and ended (SIGTERM, by pid) after the window: the machine's load made on
purpose, the same for every tree. The trees run alternately, the order rotated
every round, so every tree sees the same load.

Per case: setpoints a second over the window, frames published a second, the intervals
between consecutive setpoints (the kernel's receive stamps, ms: p50, p90, p99, max, and the
share over 1.5 control periods), the setpoints per camera frame interval (0, 1, 2, 3+), and
``/proc/loadavg`` at the start and the end. ``--nice N`` runs the companion under ``nice -n N``
(all its threads). ``--log`` also records the companion's flight log
(JSONL) and reads from it the share of steps that ran on a frame and the wall time of a step
(its ``loop_ms``: the step itself, preemption included), p50 / p99 / max; the last case's log
per tree is left in the temporary folder as ``loop_rate_last_TREE.jsonl``.
"""

from __future__ import annotations

import argparse
import bisect
import itertools
import json
import math
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import latency  # bench/ is on sys.path when this runs as a script
from latency_peers import ABORT, Autopilot, Camera, StatusWatch, free_port, write_mission

from companion.config import ZenohConfig
from companion.io.zenoh_bus import ZenohBus

RESULTS = Path(__file__).resolve().parent / "results"
CONTROL_HZ = 50.0
CAMERA_HZ = 30.0
HOMING_TIMEOUT_S = 60.0
SPIN = "while True:\n    pass\n"


def loadavg() -> str:
    """The first three fields of /proc/loadavg."""
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def pcts(values: list[float]) -> dict[str, float]:
    if not values:
        return {}
    s = sorted(values)

    def q(p: float) -> float:
        return s[min(len(s) - 1, max(0, math.ceil(p / 100.0 * len(s)) - 1))]

    return {"p50": round(q(50), 2), "p90": round(q(90), 2), "p99": round(q(99), 2),
            "max": round(s[-1], 2)}


def start_busy(n: int) -> list[subprocess.Popen[bytes]]:
    return [subprocess.Popen([sys.executable, "-c", SPIN], stdin=subprocess.DEVNULL,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for _ in range(n)]


def stop_busy(procs: list[subprocess.Popen[bytes]]) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(5.0)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5.0)


def log_figures(path: Path, t0: float, t1: float) -> dict[str, Any]:
    """Share of frame steps and the steps' wall time in the window, from the flight log."""
    frames = ticks = 0
    loop_ms: list[float] = []
    if not path.is_file():
        return {}
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
        except ValueError:
            continue
        if rec.get("kind") != "tick" or not t0 <= float(rec.get("t", -1.0)) <= t1:
            continue  # ticks only (an overrun event carries a loop_ms too)
        ticks += 1
        frames += bool(rec.get("frame"))
        loop_ms.append(float(rec["loop_ms"]))
    return {"log_ticks_per_s": round(ticks / (t1 - t0), 1),
            "log_frame_steps_per_s": round(frames / (t1 - t0), 1),
            "step_wall_ms": pcts(loop_ms)}


def case(tree: Path, k: int, seconds: float, warmup_s: float, busy: int, workdir: Path,
         flight_log: bool, nice: int = 0) -> dict[str, Any]:
    """One ``homing fly`` of ``tree`` (at ``nice``) with its peers and ``busy`` spinning
    processes."""
    row: dict[str, Any] = {"tree": str(tree), "k": k, "busy": busy, "nice": nice}
    spinners: list[subprocess.Popen[bytes]] = []
    udp_port, tcp_port = free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_STREAM)
    mission = workdir / f"rate_k{k}.yaml"
    scene = write_mission(mission, k, CONTROL_HZ, udp_port, tcp_port)
    log_path = workdir / "fly.jsonl"
    log_path.unlink(missing_ok=True)
    extra = ["--log", str(log_path)] if flight_log else []
    err_path = workdir / "fly.stderr"
    autopilot = bus = None
    with err_path.open("wb") as err:
        prefix = ["nice", "-n", str(nice)] if nice else []  # every thread inherits it
        proc = subprocess.Popen([*prefix, sys.executable, "-m", "companion.cli", "fly",
                                 str(mission), "--quiet", *extra], cwd=tree,
                                stdout=subprocess.DEVNULL, stderr=err)
    try:
        autopilot = Autopilot(udp_port)
        bus = ZenohBus(ZenohConfig(mode="peer", connect=[f"tcp/127.0.0.1:{tcp_port}"], listen=[]),
                       subscribe_bearings=False)
        status = StatusWatch(bus)
        camera = Camera(bus, scene["ids"], scene["bearings"], CAMERA_HZ)
        stop_poll = threading.Event()

        def poll() -> None:
            while not stop_poll.wait(0.05):
                status.latest()

        poller = threading.Thread(target=poll, daemon=True)
        poller.start()
        camera.run_until(time.perf_counter() + HOMING_TIMEOUT_S, keep=False,
                         until=status.homing)
        row["reached_homing"] = status.homing.is_set()
        if row["reached_homing"] and proc.poll() is None and not ABORT.is_set():
            spinners = start_busy(busy)
            camera.run_until(time.perf_counter() + 1.0, keep=False)
            row["load_start"] = loadavg()
            camera.run_until(time.perf_counter() + warmup_s, keep=False)
            status.count_from_now()
            w0 = time.time()
            camera.run_until(time.perf_counter() + seconds, keep=True)
            w1 = time.time()
            row["load_end"] = loadavg()
            stop_busy(spinners)
            time.sleep(0.3)
            stop_poll.set()
            poller.join(1.0)
            window = [(kt, mask) for _, kt, mask in list(autopilot.setpoints) if w0 <= kt <= w1]
            rx = sorted(kt for kt, _ in window)
            masks: dict[str, int] = {}
            for _, mask in window:
                masks[str(mask)] = masks.get(str(mask), 0) + 1
            pub = [wall for _, wall in camera.published]
            gaps = [1e3 * (b - a) for a, b in itertools.pairwise(rx)]
            per_frame = [0, 0, 0, 0]
            for a, b in itertools.pairwise(pub):
                n = bisect.bisect_left(rx, b) - bisect.bisect_left(rx, a)
                per_frame[min(n, 3)] += 1
            period_ms = 1e3 / CONTROL_HZ
            last = status.latest()
            row.update(
                window_s=round(w1 - w0, 3), setpoints_per_s=round(len(rx) / (w1 - w0), 2),
                frames_per_s=round(len(pub) / (w1 - w0), 2), gap_ms=pcts(gaps),
                gaps_over_1_5_periods=round(sum(g > 1.5 * period_ms for g in gaps)
                                            / max(1, len(gaps)), 4),
                setpoints_per_frame_interval=per_frame,
                setpoint_masks=masks, states_seen=dict(status.states),
                loop_jitter_ms=last.extra.get("loop_jitter_ms") if last else None,
                overruns=last.extra.get("overruns") if last else None)
            if flight_log:
                row.update(log_figures(log_path, w0, w1))
                keep = Path(tempfile.gettempdir()) / f"loop_rate_last_{Path(tree).name}.jsonl"
                if log_path.is_file():
                    keep.write_bytes(log_path.read_bytes())  # the last case's log, for a look
        stop_poll.set()
    finally:
        row["exit_code"] = latency.stop_process(proc)
        if bus is not None:
            bus.close()
        if autopilot is not None:
            autopilot.close()
        stop_busy(spinners)
    row["stderr_tail"] = " | ".join(err_path.read_text(errors="replace").strip().splitlines()[-3:])
    return row


def line(r: dict[str, Any]) -> str:
    if "setpoints_per_s" not in r:
        return (f"{r['tree']} busy={r['busy']} k={r['k']}: no window (homing "
                f"{r.get('reached_homing')}, exit {r.get('exit_code')}) {r.get('stderr_tail')}")
    text = (f"{Path(r['tree']).name} busy={r['busy']} nice={r['nice']} k={r['k']} load {r['load_start']} -> "
            f"{r['load_end']}: {r['setpoints_per_s']:.1f} setpoints/s, {r['frames_per_s']:.1f} "
            f"frames/s, gap ms {r['gap_ms']}, >1.5T {100 * r['gaps_over_1_5_periods']:.1f} %, "
            f"per frame {r['setpoints_per_frame_interval']}, jitter {r['loop_jitter_ms']} ms, "
            f"masks {r.get('setpoint_masks')}, states {r.get('states_seen')}")
    if "log_ticks_per_s" in r:
        text += (f"; log: {r['log_ticks_per_s']} steps/s, {r['log_frame_steps_per_s']} on a "
                 f"frame, step wall ms {r['step_wall_ms']}")
    return text


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("trees", type=Path, nargs="+")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--warmup", type=float, default=2.0)
    ap.add_argument("--busy", type=int, nargs="+", default=[0, 6],
                    help="spinning processes per case (one value per load level)")
    ap.add_argument("--k", type=int, default=4)
    ap.add_argument("--log", action="store_true", help="also read the companion's flight log")
    ap.add_argument("--nice", type=int, default=0,
                    help="run the companion at this niceness (negative: needs the privilege)")
    ap.add_argument("--out", default="loop_rate")
    args = ap.parse_args()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: ABORT.set())
    trees = [t.resolve() for t in args.trees]
    rows: list[dict[str, Any]] = []
    out_lines: list[str] = [f"# {' '.join(sys.argv)}", f"# loadavg at start: {loadavg()}"]
    print(out_lines[0], flush=True)
    with tempfile.TemporaryDirectory(prefix="loop_rate_") as tmp:
        for rnd in range(args.rounds):
            for busy in args.busy:
                order = trees[rnd % len(trees):] + trees[:rnd % len(trees)]
                for tree in order:
                    if ABORT.is_set():
                        break
                    r = case(tree, args.k, args.seconds, args.warmup, busy, Path(tmp), args.log,
                             args.nice)
                    r["round"] = rnd
                    rows.append(r)
                    out_lines.append(line(r))
                    print(out_lines[-1], flush=True)
    out_lines.append("# medians: setpoints/s, gap p99 ms, gap max ms, share of gaps > 1.5 T")
    for busy in args.busy:
        for tree in trees:
            got = [r for r in rows if r["tree"] == str(tree) and r["busy"] == busy
                   and "setpoints_per_s" in r]
            if not got:
                continue
            out_lines.append(
                f"{tree.name} busy={busy}: {statistics.median(r['setpoints_per_s'] for r in got):.1f}"
                f" ({min(r['setpoints_per_s'] for r in got):.1f}-"
                f"{max(r['setpoints_per_s'] for r in got):.1f}) setpoints/s, gap p99 "
                f"{statistics.median(r['gap_ms']['p99'] for r in got):.1f} ms, max "
                f"{statistics.median(r['gap_ms']['max'] for r in got):.1f} ms, >1.5T "
                f"{100 * statistics.median(r['gaps_over_1_5_periods'] for r in got):.1f} %, "
                f"{len(got)} cases")
            print(out_lines[-1], flush=True)
    if not ABORT.is_set():
        RESULTS.mkdir(exist_ok=True)
        (RESULTS / f"{args.out}.json").write_text(json.dumps(rows, indent=1) + "\n")
        (RESULTS / f"{args.out}.txt").write_text("\n".join(out_lines) + "\n")
    return 1 if ABORT.is_set() else 0


if __name__ == "__main__":
    sys.exit(main())
