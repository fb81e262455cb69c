"""Benchmark: the companion's bearing-in -> setpoint-out latency and CPU share (issue 6, part 2).

Run: ``.venv/bin/python bench/latency.py [--runs N] [--seconds S] [--warmup S]``.
Prints two tables and the machine, and saves ``bench/results/latency.json`` and
``bench/results/latency.txt``. Nothing is asserted: timings are measured, not tested.

Every case starts a real ``homing fly`` process (``python -m companion.cli fly
MISSION --quiet``) and plays both of its peers from this process, everything on
127.0.0.1 (docs/interfaces.md, network rule):

- the autopilot, on a plain UDP socket bound to 127.0.0.1 speaking MAVLink 2
  through pymavlink's generated dialect object (never ``mavutil``, whose
  ``udpout`` binds the wildcard address on its first send): HEARTBEAT at 1 Hz (quadrotor, ArduPilot, armed,
  GUIDED = custom mode 4), LOCAL_POSITION_NED at 25 Hz with small velocities,
  COMMAND_ACK (accepted) for every COMMAND_LONG; every
  SET_POSITION_TARGET_LOCAL_NED is timed on arrival (``time.perf_counter``
  after ``recvmsg``, and the kernel's SO_TIMESTAMPNS receive stamp);
- the camera, a Zenoh peer (multicast scouting off) connected to the
  companion's ``tcp/127.0.0.1:Z`` listener, publishing bearing messages (docs/interfaces.md)
  on ``homing/bearings`` at the camera rate: the bearings of every landmark
  from a point 1.5 m beside and 1 m above home (so the companion keeps homing
  and never declares arrival), each perturbed by 0.2 deg of noise, stamped
  with ``time.time()``; the publish time (``time.perf_counter`` just before
  the put) is kept per frame.

Geometry: ``sim.lockstep.scenarios.random_world_raw`` with k landmarks (seeded); k <= 16
in a 90 deg camera (landmarks within 35 deg of the mean bearing), k = 32 with
landmarks within 40 deg and a 120 deg camera (the 90 deg draw rarely fits 32
landmarks 3 deg apart).

Latency (``control.rate_hz`` 2): the companion steps at once on each frame and
waits up to one control period (0.5 s) for the next, so no periodic tick falls
between frames and the setpoint that follows a frame is that frame's. Matching:
a setpoint belongs to the newest frame published before it; when several
unmatched frames were published before one setpoint (the companion's
RingChannel(1) keeps only the newest, or a setpoint came later than the next
frame), the setpoints that arrive before the next frame's publish go to the
newest of them and the older frames count as "no setpoint". Such groups are
counted as ``ambiguous``. Latency = setpoint receive time - frame publish time;
p50, p99 and max over the frames published in the window (after the companion
reached HOMING and a warm-up).

CPU (``control.rate_hz`` 50, the product's setting): utime + stime of the
companion process from ``/proc/PID/stat`` over the window, divided by the wall
time, as % of one core; ``loop_jitter_ms`` (p99 lateness of the periodic
ticks) and ``overruns`` from the companion's status on ``homing/status``.

Targets (issue 6): p99 bearing -> setpoint <= 2 ms at k = 16; companion CPU <= 5 %
of one core at 50 Hz control and 30 Hz camera.

Per-call figures (issue 22's budget): before the processes, ``navigation_field``, the safety
filter's step, ``Companion.step`` and ``Companion.ingest`` are timed in this process on the
same mission and geometry (bench/latency_micro.py: thread CPU time, the minimum over 30
blocks of 100 calls of the block mean, so that another process's time slices on a shared
machine are not charged). ``--micro`` runs only those. The last line is the budget, one
PASS / FAIL per figure: navigation_field <= 20 us at k = 4 and <= 30 us at k = 16, the safety
filter step <= 60 us at k = 4, Companion.step <= 150 us at k = 4, CPU at 50 Hz control and
30 Hz camera <= 3 % of a core at k = 4 and <= 5 % at k = 16, p99 bearing -> setpoint <= 1 ms
at k = 4 and <= 1.5 ms at k = 16 (30 Hz camera; ``-`` where a figure was not measured: a k
not in ``--ks``, or ``--micro``). With ``--runs N`` the process figures are the best of the
N runs. ``--px4`` adds ``Companion.step`` per tick on PX4's defaults (the inertial velocity
filter running and measuring, bench/step_parts.py's ``--px4`` case) to the in-process figures
and the budget (``step_px4_k4`` against the step's 150 us); the processes stay the ArduPilot
mission (the autopilot peer here speaks ArduPilot's modes; its vehicle does not move, so a PX4
mission's filter would never start there).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shlex
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import step_parts  # bench/ on sys.path
from latency_micro import Timing, micro
from latency_peers import (  # bench/ is on sys.path when this runs as a script
    ABORT,
    Autopilot,
    Camera,
    StatusWatch,
    context_switches,
    free_port,
    match,
    pct,
    proc_cpu_s,
    thread_cpu_s,
    thread_switches,
    write_mission,
)

from companion.config import ZenohConfig
from companion.io.zenoh_bus import ZenohBus

REPO = Path(__file__).resolve().parent.parent
RESULTS = REPO / "bench" / "results"
KS = (3, 8, 16, 32)
CAMERA_HZ = (30.0, 200.0)
LATENCY_CONTROL_HZ = 2.0
PRODUCT_CONTROL_HZ = 50.0
HOMING_TIMEOUT_S = 20.0
STOP_TIMEOUT_S = 5.0


@dataclass
class Case:
    k: int
    camera_hz: float
    control_hz: float
    fov_deg: float = 0.0
    widest_pair_deg: float = 0.0
    reached_homing: bool = False
    frames: int = 0
    setpoints: int = 0
    no_setpoint: int = 0
    extra_setpoints: int = 0
    ambiguous: int = 0
    p50_ms: float = math.nan
    p99_ms: float = math.nan
    max_ms: float = math.nan
    kernel_p50_ms: float = math.nan
    kernel_p99_ms: float = math.nan
    kernel_max_ms: float = math.nan
    window_s: float = math.nan
    cpu_pct: float = math.nan
    cpu_by_thread_pct: dict[str, float] = field(default_factory=dict)
    switches_per_s: tuple[float, float] = (math.nan, math.nan)  # voluntary, involuntary
    wakes_by_thread_per_s: dict[str, float] = field(default_factory=dict)  # voluntary, per name
    loop_jitter_ms: float = math.nan
    overruns: int = -1
    setpoints_sent: int = -1
    state: str = ""
    states_seen: dict[str, int] = field(default_factory=dict)
    statustexts_in_window: list[str] = field(default_factory=list)
    exit_code: int | None = None
    stderr_tail: str = ""


def stop_process(proc: subprocess.Popen[bytes]) -> int | None:
    """SIGINT, then SIGKILL after a timeout; returns the exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(STOP_TIMEOUT_S)
    return proc.returncode


def run_case(k: int, camera_hz: float, control_hz: float, seconds: float, warmup_s: float,
             measure_cpu: bool, workdir: Path, profile: Path | None = None,
             engine: str = "stacked", on_start: Callable[[int], None] | None = None) -> Case:
    """One companion process, its autopilot and camera, one measurement window. ``on_start``
    gets the companion's pid as soon as it is started (bench/cpu_share.py caps it there)."""
    case = Case(k, camera_hz, control_hz)
    udp_port, tcp_port = free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_STREAM)
    mission_path = workdir / f"mission_k{k}_{int(camera_hz)}hz_{int(control_hz)}.yaml"
    scene = write_mission(mission_path, k, control_hz, udp_port, tcp_port, engine)
    case.fov_deg, case.widest_pair_deg = scene["fov_deg"], round(scene["widest_pair_deg"], 1)
    err_path = workdir / f"{mission_path.stem}.stderr"
    with err_path.open("wb") as err:
        # cProfile on the main thread's CPU time (bench/cpu_profile.py), not the wall clock.
        prefix = [str(REPO / "bench" / "cpu_profile.py"), str(profile)] if profile is not None else []
        proc = subprocess.Popen([sys.executable, *prefix, "-m", "companion.cli", "fly", str(mission_path),
                                 "--quiet"],
                                cwd=REPO, stdout=subprocess.DEVNULL, stderr=err)
    autopilot: Autopilot | None = None
    bus: ZenohBus | None = None
    try:
        if on_start is not None:
            on_start(proc.pid)
        autopilot = Autopilot(udp_port)
        bus = ZenohBus(ZenohConfig(mode="peer", connect=[f"tcp/127.0.0.1:{tcp_port}"], listen=[]),
                       subscribe_bearings=False)
        status = StatusWatch(bus)
        camera = Camera(bus, scene["ids"], scene["bearings"], camera_hz)
        poll_stop = threading.Event()

        def poll_status() -> None:
            while not poll_stop.wait(0.05):
                status.latest()

        poller = threading.Thread(target=poll_status, daemon=True)
        poller.start()
        # Publish until the companion is HOMING (link seen, tracks confirmed), then warm up.
        camera.run_until(time.perf_counter() + HOMING_TIMEOUT_S, keep=False, until=status.homing)
        case.reached_homing = status.homing.is_set()
        if case.reached_homing and proc.poll() is None and not ABORT.is_set():
            camera.run_until(time.perf_counter() + warmup_s, keep=False)
            n_sp0 = len(autopilot.setpoints)
            status.count_from_now()
            threads0, switches0 = thread_cpu_s(proc.pid), context_switches(proc.pid)
            wakes0 = thread_switches(proc.pid)
            cpu0, wall0 = proc_cpu_s(proc.pid), time.perf_counter()
            camera.run_until(wall0 + seconds, keep=True)
            cpu1, wall1 = proc_cpu_s(proc.pid), time.perf_counter()
            threads1, switches1 = thread_cpu_s(proc.pid), context_switches(proc.pid)
            wakes1 = thread_switches(proc.pid)
            wakes = {name: n - wakes0.get(name, 0) for name, n in wakes1.items()}
            case.wakes_by_thread_per_s = {
                name: round(n / (wall1 - wall0), 1)
                for name, n in sorted(wakes.items(), key=lambda kv: -kv[1]) if n > 0}
            case.switches_per_s = (round((switches1[0] - switches0[0]) / (wall1 - wall0), 1),
                                   round((switches1[1] - switches0[1]) / (wall1 - wall0), 1))
            case.cpu_by_thread_pct = {
                name: round(100.0 * (t - threads0.get(name, 0.0)) / (wall1 - wall0), 2)
                for name, t in sorted(threads1.items(), key=lambda kv: -kv[1])
                if t - threads0.get(name, 0.0) > 0}
            time.sleep(0.3)  # the last frame's setpoint, and a fresh status
            case.window_s = wall1 - wall0
            case.cpu_pct = 100.0 * (cpu1 - cpu0) / case.window_s
            poll_stop.set()
            poller.join(1.0)
            last = status.latest()
            case.states_seen = dict(status.states)
            if last is not None:
                case.state = last.state
                case.loop_jitter_ms = float(last.extra.get("loop_jitter_ms", math.nan))
                case.overruns = int(last.extra.get("overruns", -1))
                case.setpoints_sent = int(last.extra.get("setpoints_sent", -1))
            case.statustexts_in_window = [text for t, text in autopilot.statustexts if wall0 <= t <= wall1]
            sps = autopilot.setpoints[n_sp0:]
            case.frames = len(camera.published)
            case.setpoints = sum(1 for t, _, _ in sps if t <= wall1)
            if not measure_cpu:
                pub = [p for p, _ in camera.published]
                got, case.extra_setpoints, case.ambiguous = match(pub, [t for t, _, _ in sps])
                lat = [1e3 * (got[i] - pub[i]) for i in sorted(got)]
                kern_rx = {t: kt for t, kt, _ in sps}
                klat = [1e3 * (kern_rx[got[i]] - camera.published[i][1]) for i in sorted(got)
                        if math.isfinite(kern_rx[got[i]])]
                case.no_setpoint = case.frames - len(got)
                case.p50_ms, case.p99_ms, case.max_ms = pct(lat, 50), pct(lat, 99), max(lat, default=math.nan)
                case.kernel_p50_ms, case.kernel_p99_ms = pct(klat, 50), pct(klat, 99)
                case.kernel_max_ms = max(klat, default=math.nan)
        poll_stop.set()
    finally:
        case.exit_code = stop_process(proc)
        if bus is not None:
            bus.close()
        if autopilot is not None:
            autopilot.close()
    tail = err_path.read_text(errors="replace").strip().splitlines()[-3:]
    case.stderr_tail = " | ".join(tail)
    return case


def finite(obj: Any) -> Any:
    """NaN and inf as null, so the JSON is strict."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {key: finite(v) for key, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite(v) for v in obj]
    return obj


def cpu_model() -> str:
    """The CPU's model name (what ``lscpu`` prints), from /proc/cpuinfo; '' if unknown."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


def machine() -> dict[str, Any]:
    return {"cpu_count": os.cpu_count(), "platform": platform.platform(),
            "processor": cpu_model() or platform.processor() or platform.machine(),
            "python": platform.python_version(), "loadavg_1_5_15": list(os.getloadavg())}


def fmt(x: float, digits: int = 2) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{digits}f}"


def failed(c: Case) -> str:
    return f"{c.k:>3} {c.camera_hz:>6.0f}  never reached HOMING (exit {c.exit_code}): {c.stderr_tail}"


def states(c: Case) -> str:
    return " ".join(f"{name} {n}" for name, n in sorted(c.states_seen.items(), key=lambda kv: -kv[1]))


def latency_table(cases: list[Case]) -> list[str]:
    head = (f"{'k':>3} {'cam Hz':>6} {'frames':>6} {'no sp':>5} {'ambig':>5} {'extra':>5} "
            f"{'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} | {'kern p50':>8} {'kern p99':>8} {'kern max':>8}"
            "  states")
    rows = [head, "-" * len(head)]
    for c in cases:
        if not c.reached_homing:
            rows.append(failed(c))
            continue
        rows.append(f"{c.k:>3} {c.camera_hz:>6.0f} {c.frames:>6} {c.no_setpoint:>5} {c.ambiguous:>5} "
                    f"{c.extra_setpoints:>5} {fmt(c.p50_ms):>7} {fmt(c.p99_ms):>7} {fmt(c.max_ms):>7} | "
                    f"{fmt(c.kernel_p50_ms):>8} {fmt(c.kernel_p99_ms):>8} {fmt(c.kernel_max_ms):>8}"
                    f"  {states(c)}")
    return rows


def cpu_table(cases: list[Case]) -> list[str]:
    head = (f"{'k':>3} {'cam Hz':>6} {'ctl Hz':>6} {'CPU % core':>10} {'jitter p99 ms':>13} "
            f"{'overruns':>8} {'setpoints/s':>11}  states in window (status msgs)")
    rows = [head, "-" * len(head)]
    for c in cases:
        if not c.reached_homing:
            rows.append(failed(c))
            continue
        rows.append(f"{c.k:>3} {c.camera_hz:>6.0f} {c.control_hz:>6.0f} {fmt(c.cpu_pct, 1):>10} "
                    f"{fmt(c.loop_jitter_ms, 2):>13} {c.overruns:>8} "
                    f"{fmt(c.setpoints / c.window_s, 0):>11}  {states(c)}")
    return rows


def profile_companion(k: int, seconds: float, warmup_s: float, top: int = 30) -> int:
    """The CPU case under cProfile timed by the main thread's CPU time (bench/cpu_profile.py:
    a wait costs nothing, a system call what the kernel spent in it); prints the top functions
    of the companion's own code by cumulative time and of everything by own time, and saves
    them to ``bench/results/latency_profile.txt``."""
    import io  # noqa: PLC0415
    import pstats  # noqa: PLC0415

    with tempfile.TemporaryDirectory(prefix="homing-profile-") as tmp:
        out = Path(tmp) / "companion.prof"
        case = run_case(k, CAMERA_HZ[0], PRODUCT_CONTROL_HZ, seconds, warmup_s, True, Path(tmp), out)
        text = io.StringIO()
        text.write(f"command: .venv/bin/python bench/latency.py {shlex.join(sys.argv[1:])}\n"
                   f"k {k}, camera {CAMERA_HZ[0]:g} Hz, control {PRODUCT_CONTROL_HZ:g} Hz, "
                   f"{seconds:g} s window: CPU {fmt(case.cpu_pct, 1)} % of one core under cProfile "
                   f"(its overhead included), exit {case.exit_code}; the profile covers the whole "
                   "process life (imports included), main thread only, in thread CPU seconds\n")
        stats = pstats.Stats(str(out), stream=text)
        stats.sort_stats("cumulative").print_stats(r"companion/(app|io|core|protocol)", top)
        stats.sort_stats("tottime").print_stats(top)
    print(text.getvalue())
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "latency_profile.txt").write_text(text.getvalue())
    return 0


TARGETS = (
    # (figure, unit, limit, where it comes from): issue 22's budget on this machine.
    ("field_k4", "us", 20.0), ("field_k16", "us", 30.0), ("safety_k4", "us", 60.0),
    ("step_k4", "us", 150.0), ("cpu_k4", "%", 3.0), ("cpu_k16", "%", 5.0),
    ("p99_k4", "ms", 1.0), ("p99_k16", "ms", 1.5),
    # PX4's defaults (the inertial velocity filter each tick), the step's target (--px4)
    ("step_px4_k4", "us", 150.0),
)


def micro_figures(ks: list[int], engine: str, say: Any) -> dict[str, float]:
    """The in-process per-call figures (bench/latency_micro.py) at each k; printed."""
    figures: dict[str, float] = {}
    say("in-process CPU time per call (bench/latency_micro.py: thread CPU time, min over 30 "
        "blocks of 100 calls of the block mean, median block in brackets), tracker.engine "
        f"{engine}:")
    for k in ks:
        got: dict[str, Timing] = micro(k, engine)
        say(f"  k {k:>2}: navigation_field {got['field'].min_us:6.1f} us "
            f"({got['field'].median_us:.1f}); safety filter step {got['safety'].min_us:6.1f} us "
            f"({got['safety'].median_us:.1f}); Companion.step {got['step'].min_us:6.1f} us "
            f"({got['step'].median_us:.1f}); Companion.ingest (tracker update) per frame "
            f"{got['ingest'].min_us:6.1f} us ({got['ingest'].median_us:.1f})")
        for name in ("field", "safety", "step", "ingest"):
            figures[f"{name}_k{k}"] = got[name].min_us
    return figures


def px4_figures(ks: list[int], say: Any) -> dict[str, float]:
    """``Companion.step`` on PX4's defaults at each k (bench/step_parts.py --px4: the inertial
    velocity filter running and measuring, the vehicle moving near home): thread CPU us per
    tick, the least of 10 blocks of 200 ticks; printed with the filter's share."""
    figures: dict[str, float] = {}
    say("in-process CPU time per tick on PX4's defaults (bench/step_parts.py --px4: the least "
        "of 10 blocks of 200 ticks, median block in brackets):")
    for k in ks:
        got = step_parts.parts(k, 10, px4=True)
        say(f"  k {k:>2}: Companion.step {got['step']:6.1f} us ({got['step median block']:.1f}); "
            f"of which the inertial velocity filter {got.get('inertial velocity', math.nan):.1f}"
            f" us (+ {got.get('inertial (gain_scale, arrival)', math.nan):.1f} us "
            f"gain_scale, arrival), ran in {got.get('inertial on %', 0.0):.0f} % "
            "of the ticks")
        figures[f"step_px4_k{k}"] = got["step"]
    return figures


def summary(figures: dict[str, float]) -> str:
    """One line: every target with its measured figure, PASS / FAIL (or - if not measured)."""
    parts = []
    for name, unit, limit in TARGETS:
        x = figures.get(name, math.nan)
        verdict = "-" if not math.isfinite(x) else ("PASS" if x <= limit else "FAIL")
        parts.append(f"{name} {fmt(x, 1 if unit != 'ms' else 2)}/{limit:g} {unit} {verdict}")
    return "budget (issue 22): " + "; ".join(parts)


def process_figures(lat_cases: list[Case], cpu_cases: list[Case]) -> dict[str, float]:
    """p99 (latency cases) and CPU (50 Hz control, 30 Hz camera) by k."""
    out: dict[str, float] = {}
    for c in lat_cases:
        if c.reached_homing and c.camera_hz == CAMERA_HZ[0]:
            out[f"p99_k{c.k}"] = c.p99_ms
    for c in cpu_cases:
        if c.reached_homing and c.camera_hz == CAMERA_HZ[0]:
            out[f"cpu_k{c.k}"] = c.cpu_pct
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=1, help="repeat the whole suite (noisy machines)")
    ap.add_argument("--seconds", type=float, default=10.0, help="measurement window per case, s")
    ap.add_argument("--warmup", type=float, default=2.0, help="warm-up after HOMING, s")
    ap.add_argument("--ks", type=int, nargs="+", default=list(KS))
    ap.add_argument("--engine", choices=("filterpy", "stacked"), default="stacked",
                    help="the companion's tracker.engine (default stacked, the mission default)")
    ap.add_argument("--out", default=None, help="results name: bench/results/OUT.txt and "
                    "OUT.json (default latency; with --micro only when given)")
    ap.add_argument("--micro", action="store_true", help="only the in-process per-call figures "
                    "(navigation_field, the safety filter step, Companion.step) and the summary")
    ap.add_argument("--px4", action="store_true", help="also Companion.step per tick on PX4's "
                    "defaults, the inertial velocity filter running (in-process only)")
    ap.add_argument("--profile", type=int, metavar="K", help="instead: cProfile the companion in the "
                    "CPU case (50 Hz control, 30 Hz camera) with K landmarks; print the top functions")
    args = ap.parse_args()
    if args.profile is not None:
        return profile_companion(args.profile, args.seconds, args.warmup)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: ABORT.set())
    command = ".venv/bin/python bench/latency.py " + shlex.join(sys.argv[1:])
    started = time.time()
    info = machine()
    runs: list[dict[str, Any]] = []
    lines: list[str] = []

    def say(text: str = "") -> None:
        print(text, flush=True)
        lines.append(text)

    say("bench/latency.py: homing fly, bearing frame (Zenoh, tcp/127.0.0.1) -> "
        "SET_POSITION_TARGET_LOCAL_NED (UDP 127.0.0.1)")
    say(f"machine: {info['cpu_count']} CPUs, {info['platform']}, {info['processor']}, "
        f"Python {info['python']}; load average at start {info['loadavg_1_5_15']}")
    say(f"command: {command}")
    say(f"tracker.engine: {args.engine}")
    figures = micro_figures(sorted(set(args.ks) | {4, 16}), args.engine, say)
    if args.px4:
        figures.update(px4_figures(sorted(set(args.ks) | {4, 16}), say))
    if args.micro:
        say(summary(figures))
        if args.out is not None:  # not over the full run's default record
            save(args.out, lines, {"command": command, "engine": args.engine, "machine": info,
                                   "started_unix": started, "micro_us": figures,
                                   "budget": summary(figures)})
        return 0
    best: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="homing-latency-") as tmp:
        for r in range(args.runs):
            lat_cases: list[Case] = []
            cpu_cases: list[Case] = []
            for control_hz, cpu, out in ((LATENCY_CONTROL_HZ, False, lat_cases),
                                         (PRODUCT_CONTROL_HZ, True, cpu_cases)):
                for k in args.ks:
                    for hz in CAMERA_HZ:
                        if not ABORT.is_set():
                            out.append(run_case(k, hz, control_hz, args.seconds, args.warmup, cpu,
                                                        Path(tmp), engine=args.engine))
            if ABORT.is_set():
                print("interrupted: nothing saved", file=sys.stderr)
                return 130
            say()
            say(f"run {r + 1}/{args.runs} (load average now {list(os.getloadavg())})")
            say(f"latency, control.rate_hz {LATENCY_CONTROL_HZ:g} (one setpoint per frame), "
                f"{args.seconds:g} s per case after HOMING + {args.warmup:g} s warm-up; "
                "publish (perf_counter) -> receive (perf_counter after recvmsg); kern = kernel "
                "SO_TIMESTAMPNS receive stamp - time.time() at publish")
            for row in latency_table(lat_cases):
                say(row)
            say()
            say(f"CPU share at control.rate_hz {PRODUCT_CONTROL_HZ:g}, /proc/PID/stat utime+stime "
                f"over {args.seconds:g} s; jitter and overruns from homing/status")
            for row in cpu_table(cpu_cases):
                say(row)
            for c in lat_cases + cpu_cases:
                if c.statustexts_in_window:
                    say(f"  state changes in the window, k {c.k}, camera {c.camera_hz:g} Hz, control "
                        f"{c.control_hz:g} Hz: " + "; ".join(c.statustexts_in_window))
            say("CPU % of one core by thread (companion threads by name):")
            for c in cpu_cases:
                say(f"  k {c.k:>2}, camera {c.camera_hz:>3.0f} Hz: " + ", ".join(
                    f"{name} {v:.1f}" for name, v in c.cpu_by_thread_pct.items()))
            say("wake-ups per second by thread (voluntary context switches):")
            for c in cpu_cases:
                say(f"  k {c.k:>2}, camera {c.camera_hz:>3.0f} Hz: " + ", ".join(
                    f"{name} {v:.0f}" for name, v in c.wakes_by_thread_per_s.items()))
            runs.append({"latency": [asdict(c) for c in lat_cases], "cpu": [asdict(c) for c in cpu_cases],
                         "loadavg_after": list(os.getloadavg())})
            for name, x in process_figures(lat_cases, cpu_cases).items():
                if math.isfinite(x):
                    best[name] = min(best.get(name, math.inf), x)
    say()
    say("targets (issue 6): p99 bearing -> setpoint <= 2 ms at k = 16; CPU <= 5 % of one core "
        "at 50 Hz control, 30 Hz camera. The machine is shared: timings are noisy.")
    say(f"total {time.time() - started:.0f} s")
    say(summary({**figures, **best}) + (f" (process figures: best of {args.runs} runs)"
                                        if args.runs > 1 else ""))
    save(args.out or "latency", lines,
         {"command": command, "engine": args.engine, "machine": info, "started_unix": started,
          "seconds": args.seconds, "micro_us": figures, "budget": summary({**figures, **best}),
          "warmup_s": args.warmup, "runs": runs})
    return 0


def save(name: str, lines: list[str], record: dict[str, Any]) -> None:
    """bench/results/NAME.txt (the printed lines) and NAME.json (``record``)."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{name}.json").write_text(json.dumps(finite(record), indent=1,
                                                     allow_nan=False) + "\n")
    (RESULTS / f"{name}.txt").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    raise SystemExit(main())
