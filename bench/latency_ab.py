"""Benchmark: two source trees' companions against each other, alternately (A, B, A, B, ...).

Run: ``.venv/bin/python bench/latency_ab.py BEFORE_TREE AFTER_TREE [--pairs N] [--seconds S]
[--ks 4 16] [--cpu-only] [--out NAME]``. A tree is a checkout of this repository (e.g. ``git archive
COMMIT | tar -x -C DIR``); its ``homing fly`` runs with the tree as the working directory, so
``python -m companion.cli`` imports that tree's ``companion`` (this venv's packages). Each pair
runs, per k, the two 30 Hz camera cases of ``bench/latency.py`` (``run_case``): latency at
``control.rate_hz`` 2 (one setpoint per frame) and CPU at 50 Hz, first on one tree and then on
the other, the order swapped every pair so neither tree always runs first (``--cpu-only``:
the CPU case alone). The load average is
printed before every case. Prints one line per case and the medians per tree; saves
``bench/results/NAME.json``. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import latency  # bench/ is on sys.path when this runs as a script

RESULTS = Path(__file__).resolve().parent / "results"


def one(tree: Path, k: int, cpu: bool, seconds: float, workdir: Path) -> dict[str, Any]:
    """One case of ``bench/latency.py`` with ``tree``'s companion."""
    latency.REPO = tree
    load = os.getloadavg()[0]
    control_hz = latency.PRODUCT_CONTROL_HZ if cpu else latency.LATENCY_CONTROL_HZ
    case = latency.run_case(k, 30.0, control_hz, seconds, 2.0, cpu, workdir)
    return {"tree": str(tree), "k": k, "cpu_case": cpu, "load1": round(load, 2),
            "cpu_pct": case.cpu_pct, "p50_ms": case.p50_ms, "p99_ms": case.p99_ms,
            "max_ms": case.max_ms, "no_setpoint": case.no_setpoint, "frames": case.frames,
            "setpoints": case.setpoints, "reached_homing": case.reached_homing,
            "threads": case.cpu_by_thread_pct, "switches_per_s": case.switches_per_s,
            "wakes_by_thread_per_s": case.wakes_by_thread_per_s}


def median(values: list[float]) -> float:
    """The median of the finite values (a case that never reached HOMING is NaN)."""
    finite = [v for v in values if math.isfinite(v)]
    return statistics.median(finite) if finite else math.nan


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before", type=Path, help="tree A (e.g. the parent commit's files)")
    ap.add_argument("after", type=Path, help="tree B (e.g. this checkout)")
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--ks", type=int, nargs="+", default=[4, 16])
    ap.add_argument("--out", default="latency_ab")
    ap.add_argument("--cpu-only", action="store_true", help="only the CPU case (50 Hz)")
    ap.add_argument("--homing-timeout", type=float, default=latency.HOMING_TIMEOUT_S,
                    help="how long a case waits for the companion's HOMING (start-up on a "
                         "loaded machine), s")
    args = ap.parse_args()
    latency.HOMING_TIMEOUT_S = args.homing_timeout
    trees = {"before": args.before.resolve(), "after": args.after.resolve()}
    rows: list[dict[str, Any]] = []
    started = time.time()
    with tempfile.TemporaryDirectory(prefix="homing-latency-ab-") as tmp:
        for pair in range(args.pairs):
            order = ["before", "after"] if pair % 2 == 0 else ["after", "before"]
            for k in args.ks:
                for cpu in (True,) if args.cpu_only else (False, True):
                    for name in order:
                        row = {"pair": pair + 1, "name": name,
                               **one(trees[name], k, cpu, args.seconds, Path(tmp))}
                        rows.append(row)
                        vol, invol = row["switches_per_s"]
                        what = (f"CPU {row['cpu_pct']:.2f} %, context switches {vol:.0f} + "
                                f"{invol:.0f} /s" if cpu else
                                f"p50 {row['p50_ms']:.2f} p99 {row['p99_ms']:.2f} ms "
                                f"(no setpoint {row['no_setpoint']})")
                        print(f"pair {pair + 1} k {k:>2} {name:>6} load {row['load1']:5.2f}: {what}",
                              flush=True)
    print("medians over the pairs:")
    for k in args.ks:
        for name in ("before", "after"):
            mine = [r for r in rows if r["k"] == k and r["name"] == name]
            cpu = [r["cpu_pct"] for r in mine if r["cpu_case"]]
            p50 = [r["p50_ms"] for r in mine if not r["cpu_case"]]
            p99 = [r["p99_ms"] for r in mine if not r["cpu_case"]]
            vol = [r["switches_per_s"][0] for r in mine if r["cpu_case"]]
            print(f"  k {k:>2} {name:>6}: CPU {median(cpu):.2f} % "
                  f"({', '.join(f'{x:.2f}' for x in cpu)}); p50 {median(p50):.2f} ms; "
                  f"p99 {median(p99):.2f} ms ({', '.join(f'{x:.2f}' for x in p99)}); "
                  f"voluntary context switches {median(vol):.0f} /s")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{args.out}.json").write_text(json.dumps(latency.finite(
        {"command": "bench/latency_ab.py " + " ".join(sys.argv[1:]), "trees": {
            n: str(p) for n, p in trees.items()}, "started_unix": started,
         "seconds": args.seconds, "rows": rows}), indent=1, allow_nan=False) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
