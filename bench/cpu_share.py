"""Benchmark: the companion on a share of one core (issue 22: a companion light enough for a
Raspberry Pi). A proxy for a slower computer, not a Raspberry Pi.

Run (root, or a delegated cgroup; Linux):
``.venv/bin/python bench/cpu_share.py [--shares 100 50 20 10 5] [--ks 4 16] [--seconds 15]``

For each share of one core, bench/latency.py's two cases run with the ``homing fly`` process
(its imports included) moved into a cgroup capped at that share (bench/cpu_cap.py: a CFS quota
of 1 ms in a period of 1 ms / share), the autopilot and camera peers uncapped in this process,
everything on 127.0.0.1:

- 50 Hz control, 30 Hz camera (the product's setting): the companion's CPU (% of one core of
  this machine), the setpoints received per second (the companion steps on every frame and on
  its 50 Hz timer between frames: compare with the uncapped row), its own ``overruns``
  and ``loop_jitter_ms`` (p99 lateness of the periodic ticks), the states it went through
  (a companion that falls behind goes to HOLD on stale bearings), the kernel's throttling
  counters;
- 2 Hz control, 30 Hz camera (one setpoint per frame): bearing in -> setpoint out, p50 / p99 /
  max, and frames with no setpoint.

A capped process runs at full speed in bursts with gaps of up to ``period - quota`` (see
bench/cpu_cap.py), so the latency includes waiting for the next period: at 20 % (5 ms period)
a frame that arrives just after the quota ran out waits up to 4 ms. A Raspberry Pi 4 core is
3-10x slower than this machine's per call (docs/benchmarks.md); this bench says how the
companion behaves when it gets 1/N of this machine's core, which is the same CPU time per second
as a whole core N times slower, delivered in bursts.

Nothing is asserted (timings are benchmarks, not tests). Saves bench/results/OUT.txt and .json.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import signal
import sys
import tempfile
from pathlib import Path
from typing import Any

import latency  # bench/ is on sys.path when this runs as a script
from cpu_cap import Cap, capped_group, move, read_throttling

RESULTS = Path(__file__).resolve().parent / "results"
CAMERA_HZ = 30.0
START_TIMEOUT_S = 180.0
"""How long a capped companion may take from its start to HOMING (imports included: at 10 % of a
core its ~1.5 s of imports take ~15 s)."""


def run_share(share_pct: float, k: int, seconds: float, warmup_s: float, workdir: Path,
              engine: str) -> dict[str, Any]:
    """bench/latency.py's CPU case and latency case at k landmarks, the companion capped at
    ``share_pct`` % of one core (100: no cap)."""
    out: dict[str, Any] = {"share_pct": share_pct, "k": k}
    for label, control_hz, cpu in (("cpu", latency.PRODUCT_CONTROL_HZ, True),
                                   ("latency", latency.LATENCY_CONTROL_HZ, False)):
        if latency.ABORT.is_set():
            break
        if share_pct >= 100.0:
            case = latency.run_case(k, CAMERA_HZ, control_hz, seconds, warmup_s, cpu, workdir,
                                    engine=engine)
            cap: Cap | None = None
            throttling: dict[str, int] = {}
        else:
            with capped_group(share_pct / 100.0) as (group, cap):
                case = latency.run_case(k, CAMERA_HZ, control_hz, seconds, warmup_s, cpu, workdir,
                                        engine=engine, on_start=lambda pid: move(group, pid))
                throttling = read_throttling(group)
        row: dict[str, Any] = {
            "reached_homing": case.reached_homing, "state": case.state,
            "states_seen": case.states_seen, "statustexts": case.statustexts_in_window,
            "exit_code": case.exit_code, "stderr_tail": case.stderr_tail,
            "cap": None if cap is None else {"quota_us": cap.quota_us, "period_us": cap.period_us},
            "throttling": throttling}
        if cpu:
            rate = case.setpoints / case.window_s if math.isfinite(case.window_s) else math.nan
            row.update(cpu_pct=case.cpu_pct, setpoints_per_s=rate, overruns=case.overruns,
                       loop_jitter_ms=case.loop_jitter_ms, window_s=case.window_s)
        else:
            row.update(p50_ms=case.p50_ms, p99_ms=case.p99_ms, max_ms=case.max_ms,
                       frames=case.frames, no_setpoint=case.no_setpoint)
        out[label] = row
    return out


def fmt(x: Any, digits: int = 2) -> str:
    if isinstance(x, float):
        return "-" if not math.isfinite(x) else f"{x:.{digits}f}"
    return "-" if x is None else str(x)


def table(rows: list[dict[str, Any]]) -> list[str]:
    head = (f"{'share':>6} {'k':>3} {'period':>7} {'CPU %':>6} {'sp/s':>6} {'overrun':>7} "
            f"{'jit99':>6} {'p50':>6} {'p99':>6} {'max':>7} {'nosp':>5} {'thr %':>6}  states")
    lines = [head, "-" * len(head)]
    for r in rows:
        c, lat = r.get("cpu", {}), r.get("latency", {})
        cap = c.get("cap")
        thr = c.get("throttling", {})
        thr_pct = (100.0 * thr["nr_throttled"] / thr["nr_periods"]
                   if thr.get("nr_periods") else math.nan)
        states = ",".join(f"{s}:{n}" for s, n in sorted(c.get("states_seen", {}).items()))
        if not c.get("reached_homing", False):
            states = "never HOMING " + states
        period = "-" if cap is None else f"{cap['period_us'] / 1000:g} ms"
        lines.append(
            f"{r['share_pct']:>5g}% {r['k']:>3} {period:>7} "
            f"{fmt(c.get('cpu_pct'), 1):>6} {fmt(c.get('setpoints_per_s'), 1):>6} "
            f"{fmt(c.get('overruns')):>7} {fmt(c.get('loop_jitter_ms')):>6} "
            f"{fmt(lat.get('p50_ms')):>6} {fmt(lat.get('p99_ms')):>6} {fmt(lat.get('max_ms')):>7} "
            f"{fmt(lat.get('no_setpoint')):>5} {fmt(thr_pct, 0):>6}  {states}")
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--shares", type=float, nargs="+", default=[100.0, 50.0, 20.0, 10.0, 5.0],
                    help="shares of one core, percent (100: no cap)")
    ap.add_argument("--ks", type=int, nargs="+", default=[4, 16])
    ap.add_argument("--seconds", type=float, default=15.0, help="measurement window per case, s")
    ap.add_argument("--warmup", type=float, default=3.0, help="warm-up after HOMING, s")
    ap.add_argument("--engine", choices=("filterpy", "stacked"), default="stacked")
    ap.add_argument("--out", default="cpu_share", help="results name under bench/results/")
    args = ap.parse_args()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: latency.ABORT.set())
    latency.HOMING_TIMEOUT_S = START_TIMEOUT_S
    command = ".venv/bin/python bench/cpu_share.py " + shlex.join(sys.argv[1:])
    info = latency.machine()
    lines: list[str] = []

    def say(text: str = "") -> None:
        print(text, flush=True)
        lines.append(text)

    say("bench/cpu_share.py: homing fly capped at a share of one core (CFS quota), "
        "bench/latency.py's peers uncapped")
    say(f"machine: {info['cpu_count']} CPUs, {info['platform']}, {info['processor']}; "
        f"load average at start {info['loadavg_1_5_15']}")
    say(f"command: {command}")
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="homing-cpu-share-") as tmp:
        for share in args.shares:
            for k in args.ks:
                if latency.ABORT.is_set():
                    print("interrupted: nothing saved", file=sys.stderr)
                    return 130
                rows.append(run_share(share, k, args.seconds, args.warmup, Path(tmp), args.engine))
                say(f"  share {share:g} %, k {k}: done (load {list(os.getloadavg())})")
    say()
    say(f"50 Hz control, {CAMERA_HZ:g} Hz camera: CPU % of one core of this machine, setpoints "
        "received per second, the companion's overruns and p99 tick lateness (jit99, ms); "
        "2 Hz control: bearing -> setpoint p50 / p99 / max (ms), frames with no setpoint (nosp); "
        "thr %: periods in which the kernel stopped the group (CPU case)")
    for line in table(rows):
        say(line)
    for r in rows:
        for label in ("cpu", "latency"):
            texts = r.get(label, {}).get("statustexts", [])
            if texts:
                say(f"  share {r['share_pct']:g} %, k {r['k']}, {label} case, state changes in the "
                    "window: " + "; ".join(texts))
    say(f"load average at the end {list(os.getloadavg())}")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{args.out}.json").write_text(json.dumps(latency.finite(
        {"command": command, "machine": info, "rows": rows}), indent=1, allow_nan=False) + "\n")
    (RESULTS / f"{args.out}.txt").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
