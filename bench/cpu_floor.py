"""Benchmark: the CPU floor under the companion's per-tick budget (issue 22, section 1).

Run: ``.venv/bin/python bench/cpu_floor.py [--rounds N] [--seconds S] [--ks 4 16]
[--variants fly io udp timer] [--latency] [--out NAME]``. Prints one line per case and a table of medians;
saves ``bench/results/NAME.json`` and ``NAME.txt``. Nothing is asserted.

The question: how much of a core does a process take that wakes and talks like the companion
but does no homing work? Each variant is a process measured exactly as bench/latency.py
measures ``homing fly`` in its CPU case (its ``run_case``: utime + stime from
``/proc/PID/stat`` over the window, the same peers from bench/latency_peers.py: the
ArduPilot-like autopilot on loopback UDP sending HEARTBEAT at 1 Hz and LOCAL_POSITION_NED at
25 Hz, the camera publishing k landmarks' bearing frames at 30 Hz on Zenoh), and the variants
run interleaved in one run, the order rotated every round:

- ``fly``: the real ``homing fly`` (bench/latency.py's ``run_case``, 50 Hz control);
- ``io``: this file's ``--child io``: the companion's loop without its work. A 50 Hz monotonic
  timer loop that, like ``Companion.run``, waits for a new frame with a timeout of the time to
  the next tick and steps at once on a frame (so about 60 steps a second at a 30 Hz camera),
  the deadlines on the companion's grid (``companion.core.tick_grid.TickGrid``; before the
  fifth session of 2026-12-24, the period restarting after each step). Zenoh: one session from
  the companion's own config (``companion.io.zenoh_bus.ZenohBus``: peer, listening on
  ``tcp/127.0.0.1:Z``, multicast scouting and shared memory off, the bearings' receive cap) and
  its newest-wins subscriber on ``homing/bearings`` (Zenoh's ring, the reader thread, the
  condition variable), the decoder the identity (no bearing decoding); a status of the
  companion's size (``encode_status``, encoded once) put on ``homing/status`` every 0.2 s.
  MAVLink: every step drains the non-blocking UDP socket (``recvfrom`` until empty) and parses
  what came with pymavlink's dialect object, sends a HEARTBEAT once a second and, every step, a
  SET_POSITION_TARGET_LOCAL_NED (acceleration mask) encoded by pymavlink
  (``set_position_target_local_ned_encode(...).pack``) to the autopilot's address;
- ``link``: the same loop on the companion's own I/O classes instead (its ``ZenohBus`` from the
  mission, decoding the bearings with the codec; its ``MavlinkLink``: ``poll`` every step, decoding
  with the companion's codec, its heartbeat and stream requests, ``send_accel`` every step, packed
  by ``companion.protocol.mavlink_fastpack``; a ``StatusMessage`` encoded and published every
  0.2 s): everything ``homing fly`` does but the tracker, the law, the filter, the arrival test
  and the supervisor;
- ``udp``: the ``io`` loop without Zenoh at all (the timer and the MAVLink side: 50 steps a second);
- ``timer``: the 50 Hz timer loop alone (a condition variable's timed wait, as the loop's).

``--latency``: the same variants (``fly``, ``link``, ``io``) at bench/latency.py's latency
setting instead (``control.rate_hz`` 2, so each frame is stepped at once and the setpoint that
follows it is its own), timed and matched exactly as bench/latency.py does (publish before the
put -> the setpoint's receipt; its ``match``), p50 / p99 / max per case: the latency of the
companion's wake-ups and I/O with no homing work, the floor under the p99 target.

``io``, ``link`` and ``fly`` run at every k (the frame's size follows k); ``udp`` and ``timer`` once per
round (nothing in them depends on k). The camera publishes in every case, into no listener for
``udp`` and ``timer`` (its connect retries), so this process's own load is alike across cases.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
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
from latency_peers import (
    ABORT,
    Autopilot,
    Camera,
    context_switches,
    free_port,
    match,
    pct,
    proc_cpu_s,
    thread_cpu_s,
    thread_switches,
    write_mission,
)

from companion.core.tick_grid import TickGrid

REPO = Path(__file__).resolve().parent.parent
RESULTS = REPO / "bench" / "results"
CONTROL_HZ = 50.0
LATENCY_CONTROL_HZ = 2.0
"""``--latency``: bench/latency.py's latency case (each frame stepped at once, no periodic tick
between frames)."""
CAMERA_HZ = 30.0
STATUS_PERIOD_S = 0.2
HEARTBEAT_PERIOD_S = 1.0
READY_TIMEOUT_S = 20.0
VARIANTS = ("fly", "link", "io", "udp", "timer")


# --- the child: the companion's wake pattern and I/O, no homing work ------------------------


def child(mode: str, udp_port: int, tcp_port: int, mission_path: Path | None = None,
          control_hz: float = CONTROL_HZ) -> int:
    """The floor process (see the module docstring); SIGINT ends it and it prints its counts."""
    if mode == "link":
        assert mission_path is not None
        return child_link(mission_path)
    from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: PLC0415

    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda signum, frame: stop.set())
    signal.signal(signal.SIGTERM, lambda signum, frame: stop.set())
    period = 1.0 / control_hz
    bus = sub = None
    status_payload = b""
    if mode == "io":
        from companion.config import ZenohConfig  # noqa: PLC0415
        from companion.io.zenoh_bus import BEARINGS_RX_LIMIT_BYTES, ZenohBus  # noqa: PLC0415
        from companion.protocol.bearing_codec import StatusMessage, encode_status  # noqa: PLC0415

        bus = ZenohBus(ZenohConfig(mode="peer", connect=[], listen=[f"tcp/127.0.0.1:{tcp_port}"]),
                       subscribe_bearings=False, max_message_bytes=BEARINGS_RX_LIMIT_BYTES)
        sub = bus.subscribe("homing/bearings", lambda payload: payload)
        status_payload = encode_status(StatusMessage(  # the companion's status, its size
            stamp_s=time.time(), state="HOMING", visible=("L0", "L1", "L2", "L3"),
            angle_to_home_deg=12.3456, delta_min=0.123456, accel_cmd_ned_m_s2=(0.1, -0.2, 0.05),
            fov_margin_deg=20.5, extra={
                "loop_jitter_ms": 0.321, "overruns": 0, "setpoints_sent": 1234,
                "bearing_msgs_rejected": 0, "mavlink_rejected": 0, "mavlink_bytes_discarded": 0,
                "mavlink_stale_bytes": 0,
                "gated_out": 0, "declared": False, "arrivals": 0, "send_errors": 0,
                "frames_stale": 0, "frames_future": 0, "clock_steps": 0,
                "landmarks": {"missing": [], "unknown": []},
                "safety": {"active": False, "barrier": 0.1234, "worst_margin_deg": 20.1,
                           "correction_m_s2": 0.0, "ticks_active": 0}}))
    sock = None
    codec = mav.MAVLink(None, 255, 190)
    codec.robust_parsing = True
    if mode in ("io", "udp"):
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.setblocking(False)
        sock.bind(("127.0.0.1", udp_port))
    cond = threading.Condition()
    peer: tuple[str, int] | None = None
    seq = steps = frames = msgs = 0
    grid = TickGrid(period, time.monotonic())
    next_hb = next_status = -math.inf
    boot = time.monotonic()
    ready = mode == "timer"
    if ready:
        print("ready", flush=True)
    while not stop.is_set():
        timeout = grid.timeout_s(time.monotonic())
        if sub is not None:
            got = sub.wait_newer(seq, timeout)
            if got is not None:
                seq = got.seq
                frames += 1
        else:
            with cond:
                cond.wait(timeout)
        now = woke = time.monotonic()
        if sock is not None:
            while True:
                try:
                    data, addr = sock.recvfrom(65535)
                except BlockingIOError:
                    break
                peer = addr
                msgs += len(codec.parse_buffer(data) or [])
            if peer is not None:
                if now >= next_hb:
                    next_hb = now + HEARTBEAT_PERIOD_S
                    sock.sendto(codec.heartbeat_encode(
                        mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID, 0, 0,
                        mav.MAV_STATE_ACTIVE).pack(codec), peer)
                sock.sendto(codec.set_position_target_local_ned_encode(
                    int((now - boot) * 1000) & 0xFFFFFFFF, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0x0C3F,
                    0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, -0.2, 0.05, 0.0, 0.0).pack(codec), peer)
        if bus is not None and now >= next_status:
            next_status = now + STATUS_PERIOD_S
            bus.put("homing/status", status_payload)
        steps += 1
        if not ready and (frames if mode == "io" else peer is not None):
            ready = True
            print("ready", flush=True)
        grid.stepped(woke, time.monotonic())
    print(json.dumps({"steps": steps, "frames": frames, "mavlink_msgs": msgs,
                      "status_bytes": len(status_payload)}), flush=True)
    if sock is not None:
        sock.close()
    if bus is not None:
        bus.close()
    return 0


def child_link(mission_path: Path) -> int:
    """``--child link``: the loop on the companion's own bus and link (module docstring)."""
    from companion.config import load_mission  # noqa: PLC0415
    from companion.io.mavlink_link import MavlinkLink  # noqa: PLC0415
    from companion.io.zenoh_bus import ZenohBus  # noqa: PLC0415
    from companion.protocol.bearing_codec import StatusMessage  # noqa: PLC0415

    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda signum, frame: stop.set())
    signal.signal(signal.SIGTERM, lambda signum, frame: stop.set())
    mission = load_mission(mission_path)
    link = MavlinkLink(mission.mavlink)
    bus = ZenohBus(mission.zenoh)
    period = 1.0 / mission.control.rate_hz
    accel = [0.1, -0.2, 0.05]
    seq = steps = frames = 0
    grid = TickGrid(period, time.monotonic())
    next_status = -math.inf
    ready = False
    while not stop.is_set():
        got = bus.wait_bearings(seq, grid.timeout_s(time.monotonic()))
        if got is not None:
            seq = got.seq
            frames += 1
        now = woke = time.monotonic()
        link.poll(now)
        if link.autopilot_alive(now):
            link.send_accel(accel)
        if now >= next_status:
            next_status = now + STATUS_PERIOD_S
            bus.publish_status(StatusMessage(
                stamp_s=time.time(), state="HOMING", visible=tuple(mission.landmark_ids),
                angle_to_home_deg=12.3456, delta_min=0.123456, accel_cmd_ned_m_s2=(0.1, -0.2, 0.05),
                fov_margin_deg=20.5, extra={
                    "loop_jitter_ms": 0.321, "overruns": 0, "setpoints_sent": link.setpoints_sent,
                    "bearing_msgs_rejected": bus.bearings_rejected,
                    "mavlink_rejected": link.frames_rejected,
                    "mavlink_bytes_discarded": link.bytes_discarded, "mavlink_stale_bytes": 0,
                    "gated_out": 0,
                    "declared": False, "arrivals": 0, "send_errors": 0, "frames_stale": 0,
                    "frames_future": 0, "clock_steps": 0,
                    "landmarks": {"unknown": [], "missing": []},
                    "safety": {"active": False, "barrier_deg": 1.234, "margin_deg": 20.1,
                               "correction_m_s2": 0.0, "ticks_active": 0}}))
        steps += 1
        if not ready and frames and link.setpoints_sent:
            ready = True
            print("ready", flush=True)
        grid.stepped(woke, time.monotonic())
    print(json.dumps({"steps": steps, "frames": frames, "setpoints": link.setpoints_sent}),
          flush=True)
    link.close()
    bus.close()
    return 0


# --- the parent: one case of a variant, measured like bench/latency.py's CPU case -----------


def floor_case(mode: str, k: int, seconds: float, warmup_s: float, workdir: Path,
               control_hz: float = CONTROL_HZ) -> dict[str, Any]:
    """One floor process (``--child mode``) with bench/latency.py's peers, one window; at a
    ``control_hz`` other than 50, its latency (bench/latency.py's latency case) too."""
    udp_port, tcp_port = free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_STREAM)
    mission = workdir / f"floor_k{k}.yaml"
    scene = write_mission(mission, k, control_hz, udp_port, tcp_port)
    proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--child", mode,
                             "--udp", str(udp_port), "--tcp", str(tcp_port), "--mission",
                             str(mission), "--control-hz", repr(control_hz)],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    lines: list[str] = []
    ready = threading.Event()

    def read() -> None:
        assert proc.stdout is not None
        for raw in proc.stdout:
            lines.append(raw.decode(errors="replace").strip())
            if lines[-1] == "ready":
                ready.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    autopilot = bus = None
    row: dict[str, Any] = {"variant": mode, "k": k, "load1": round(os.getloadavg()[0], 2)}
    try:
        from companion.config import ZenohConfig  # noqa: PLC0415
        from companion.io.zenoh_bus import ZenohBus  # noqa: PLC0415

        autopilot = Autopilot(udp_port)
        bus = ZenohBus(ZenohConfig(mode="peer", connect=[f"tcp/127.0.0.1:{tcp_port}"], listen=[]),
                       subscribe_bearings=False)
        camera = Camera(bus, scene["ids"], scene["bearings"], CAMERA_HZ)
        camera.run_until(time.perf_counter() + READY_TIMEOUT_S, keep=False, until=ready)
        row["ready"] = ready.is_set()
        if ready.is_set() and proc.poll() is None and not ABORT.is_set():
            camera.run_until(time.perf_counter() + warmup_s, keep=False)
            n_sp0 = len(autopilot.setpoints)
            threads0, switches0, wakes0 = (thread_cpu_s(proc.pid), context_switches(proc.pid),
                                           thread_switches(proc.pid))
            cpu0, wall0 = proc_cpu_s(proc.pid), time.perf_counter()
            camera.run_until(wall0 + seconds, keep=True)
            cpu1, wall1 = proc_cpu_s(proc.pid), time.perf_counter()
            threads1, switches1, wakes1 = (thread_cpu_s(proc.pid), context_switches(proc.pid),
                                           thread_switches(proc.pid))
            dt = wall1 - wall0
            row.update(window_s=dt, cpu_pct=100.0 * (cpu1 - cpu0) / dt,
                       setpoints_per_s=round((len(autopilot.setpoints) - n_sp0) / dt, 1),
                       frames_published=len(camera.published),
                       switches_per_s=(round((switches1[0] - switches0[0]) / dt, 1),
                                       round((switches1[1] - switches0[1]) / dt, 1)),
                       cpu_by_thread_pct={n: round(100.0 * (t - threads0.get(n, 0.0)) / dt, 2)
                                          for n, t in threads1.items()
                                          if t - threads0.get(n, 0.0) > 0},
                       wakes_by_thread_per_s={n: round((w - wakes0.get(n, 0)) / dt, 1)
                                              for n, w in wakes1.items() if w > wakes0.get(n, 0)})
            if control_hz != CONTROL_HZ:
                time.sleep(0.3)  # the last frame's setpoint
                row.update(latency_of(camera.published, autopilot.setpoints[n_sp0:]))
    finally:
        row["exit_code"] = latency.stop_process(proc)
        reader.join(2.0)
        if bus is not None:
            bus.close()
        if autopilot is not None:
            autopilot.close()
    counts = [json.loads(x) for x in lines if x.startswith("{")]
    row["child_counts"] = counts[-1] if counts else {}
    if proc.stderr is not None:
        row["stderr_tail"] = " | ".join(proc.stderr.read().decode(errors="replace").strip()
                                        .splitlines()[-3:])
    return row


def latency_of(published: list[tuple[float, float]],
               setpoints: list[tuple[float, float, Any]]) -> dict[str, Any]:
    """bench/latency.py's latency figures (ms) of one window: each published frame matched to
    the setpoint that follows it (``latency_peers.match``), p50, p99, max, frames without one."""
    pub = [p for p, _ in published]
    got, extra, ambiguous = match(pub, [t for t, _, _ in setpoints])
    lat = [1e3 * (got[i] - pub[i]) for i in sorted(got)]
    return {"p50_ms": pct(lat, 50), "p99_ms": pct(lat, 99), "max_ms": max(lat, default=math.nan),
            "frames": len(pub), "no_setpoint": len(pub) - len(got), "ambiguous": ambiguous,
            "extra_setpoints": extra}


def fly_case(k: int, seconds: float, warmup_s: float, workdir: Path,
             control_hz: float = CONTROL_HZ) -> dict[str, Any]:
    """The real ``homing fly``: bench/latency.py's CPU case (50 Hz control, 30 Hz camera), or
    at another ``control_hz`` its latency case."""
    load = round(os.getloadavg()[0], 2)
    c = latency.run_case(k, CAMERA_HZ, control_hz, seconds, warmup_s, control_hz == CONTROL_HZ,
                         workdir)
    lat = ({} if control_hz == CONTROL_HZ else
           {"p50_ms": c.p50_ms, "p99_ms": c.p99_ms, "max_ms": c.max_ms, "frames": c.frames,
            "no_setpoint": c.no_setpoint, "ambiguous": c.ambiguous,
            "extra_setpoints": c.extra_setpoints})
    return {**lat, "variant": "fly", "k": k, "load1": load, "ready": c.reached_homing,
            "cpu_pct": c.cpu_pct, "window_s": c.window_s,
            "setpoints_per_s": round(c.setpoints / c.window_s, 1) if c.reached_homing else None,
            "switches_per_s": c.switches_per_s, "cpu_by_thread_pct": c.cpu_by_thread_pct,
            "wakes_by_thread_per_s": c.wakes_by_thread_per_s, "exit_code": c.exit_code,
            "stderr_tail": c.stderr_tail}


def med(values: list[float]) -> float:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return statistics.median(finite) if finite else math.nan


def latency_table(rows: list[dict[str, Any]], ks: list[int], variants: list[str]) -> list[str]:
    """``--latency``: medians (min-max over the rounds) of p50 and p99 per variant and k, ms."""
    out = [f"{'variant':>7} {'k':>3} {'n':>2} {'p50 ms median (min-max)':>24} "
           f"{'p99 ms median (min-max)':>24} {'max ms':>7} {'no setpoint':>11}"]
    for v in variants:
        for k in ks:
            mine = [r for r in rows if r["variant"] == v and r["k"] == k and r.get("ready")
                    and r.get("p99_ms") is not None and math.isfinite(r["p99_ms"])]
            if not mine:
                continue
            p50, p99 = [r["p50_ms"] for r in mine], [r["p99_ms"] for r in mine]
            out.append(f"{v:>7} {k:>3} {len(mine):>2} "
                       f"{f'{med(p50):.2f} ({min(p50):.2f}-{max(p50):.2f})':>24} "
                       f"{f'{med(p99):.2f} ({min(p99):.2f}-{max(p99):.2f})':>24} "
                       f"{max(r['max_ms'] for r in mine):>7.2f} "
                       f"{sum(r['no_setpoint'] for r in mine):>11}")
    return out


def table(rows: list[dict[str, Any]], ks: list[int], variants: list[str]) -> list[str]:
    """Medians (min-max) of the CPU, setpoints, wake-ups per variant and k."""
    out = [f"{'variant':>7} {'k':>3} {'n':>2} {'CPU % core median (min-max)':>28} "
           f"{'setpoints/s':>11} {'wake-ups/s':>10}  by thread (CPU %, medians)"]
    for v in variants:
        for k in ks if v in ("fly", "link", "io") else [0]:
            mine = [r for r in rows if r["variant"] == v and r["k"] == k and r.get("ready")]
            if not mine:
                continue
            cpu = [r["cpu_pct"] for r in mine]
            names = sorted({n for r in mine for n in r["cpu_by_thread_pct"]})
            by = {n: med([r["cpu_by_thread_pct"].get(n, 0.0) for r in mine]) for n in names}
            by_text = ", ".join(f"{n} {x:.2f}" for n, x in sorted(by.items(), key=lambda kv: -kv[1])
                                if x >= 0.05)
            out.append(f"{v:>7} {k or '-':>3} {len(mine):>2} "
                       f"{f'{med(cpu):.2f} ({min(cpu):.2f}-{max(cpu):.2f})':>28} "
                       f"{med([r['setpoints_per_s'] for r in mine]):>11.1f} "
                       f"{med([r['switches_per_s'][0] for r in mine]):>10.0f}  {by_text}")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=15.0, help="measurement window per case, s")
    ap.add_argument("--warmup", type=float, default=2.0, help="warm-up after ready, s")
    ap.add_argument("--ks", type=int, nargs="+", default=[4, 16])
    ap.add_argument("--variants", nargs="+", choices=VARIANTS, default=list(VARIANTS))
    ap.add_argument("--latency", action="store_true",
                    help="instead of the CPU at 50 Hz: bearing -> setpoint latency at control.rate_hz "
                         "2 (bench/latency.py's latency case) of fly, link and io")
    ap.add_argument("--out", default="cpu_floor")
    ap.add_argument("--child", choices=("link", "io", "udp", "timer"), help=argparse.SUPPRESS)
    ap.add_argument("--control-hz", type=float, default=CONTROL_HZ, help=argparse.SUPPRESS)
    ap.add_argument("--mission", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--udp", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--tcp", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        return child(args.child, args.udp, args.tcp, args.mission, args.control_hz)
    control_hz = LATENCY_CONTROL_HZ if args.latency else CONTROL_HZ
    if args.latency:
        args.variants = [v for v in args.variants if v in ("fly", "link", "io")]
        if not args.variants:
            ap.error("--latency measures fly, link and io only")
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: ABORT.set())
    command = ".venv/bin/python bench/cpu_floor.py " + shlex.join(sys.argv[1:])
    info = latency.machine()
    lines: list[str] = []

    def say(text: str = "") -> None:
        print(text, flush=True)
        lines.append(text)

    say("bench/cpu_floor.py: the companion's wake pattern and I/O without its work, against "
        "homing fly (CPU % of one core, /proc/PID/stat over the window)")
    say(f"machine: {info['cpu_count']} CPUs, {info['platform']}, {info['processor']}, "
        f"Python {info['python']}; load average at start {info['loadavg_1_5_15']}")
    say(f"command: {command}")
    cases = [(v, k) for v in args.variants for k in (args.ks if v in ("fly", "link", "io") else [0])]
    rows: list[dict[str, Any]] = []
    started = time.time()
    with tempfile.TemporaryDirectory(prefix="homing-cpu-floor-") as tmp:
        for r in range(args.rounds):
            shift = r % len(cases)
            for v, k in cases[shift:] + cases[:shift]:
                if ABORT.is_set():
                    print("interrupted: nothing saved", file=sys.stderr)
                    return 130
                row = (fly_case(k, args.seconds, args.warmup, Path(tmp), control_hz) if v == "fly" else
                       floor_case(v, k or 4, args.seconds, args.warmup, Path(tmp), control_hz))
                row.update(round=r + 1, k=k)
                rows.append(row)
                if row.get("ready"):
                    say(f"round {r + 1} {v:>5} k {k or '-':>2} load {row['load1']:5.2f}: CPU "
                        f"{row['cpu_pct']:.2f} %, setpoints {row['setpoints_per_s']:.0f} /s, "
                        f"wake-ups {row['switches_per_s'][0]:.0f} + {row['switches_per_s'][1]:.0f} "
                        f"/s" + (f", latency p50 {row['p50_ms']:.2f} p99 {row['p99_ms']:.2f} ms"
                                 if args.latency else f", child {row.get('child_counts', '')}"))
                else:
                    say(f"round {r + 1} {v:>5} k {k or '-':>2}: not ready (exit "
                        f"{row.get('exit_code')}): {row.get('stderr_tail', '')}")
    say()
    say(f"medians over {args.rounds} rounds, {args.seconds:g} s windows, {control_hz:g} Hz control, "
        f"30 Hz camera (load average now {list(os.getloadavg())}, {time.time() - started:.0f} s):")
    for line in (latency_table if args.latency else table)(rows, args.ks, args.variants):
        say(line)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{args.out}.json").write_text(json.dumps(latency.finite(
        {"command": command, "machine": info, "started_unix": started, "seconds": args.seconds,
         "rows": rows}), indent=1, allow_nan=False) + "\n")
    (RESULTS / f"{args.out}.txt").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
