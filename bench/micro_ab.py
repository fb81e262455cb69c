"""Benchmark: two source trees' ``Companion.step`` by part, alternately (A, B, B, A, ...).

Run: ``.venv/bin/python bench/micro_ab.py BEFORE_TREE AFTER_TREE [--rounds N] [--ks 4 16]
[--gain-schedule] [--moving] [--px4] [--gap-ms MS] [--ticks N] [--out NAME]`` (these flags are passed
to bench/step_parts.py).
A tree is a checkout of this repository (``git archive COMMIT | tar -x -C DIR``). Each round
runs this checkout's ``bench/step_parts.py --json`` once per tree, in a fresh process whose
``PYTHONPATH`` puts the tree's ``companion`` first, the order swapped every round (so neither
tree always runs first while the machine's speed drifts). Figures: thread CPU time per tick
(bench/step_parts.py). Prints each round and the medians over the rounds per tree, with in
how many rounds the second tree was the lower; saves ``bench/results/NAME.json``.
Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

BENCH = Path(__file__).resolve().parent
RESULTS = BENCH / "results"
SHOWN = ("step", "ingest per frame", "inertial velocity",
         "inertial (gain_scale, arrival)", "inertial (gain_scale, arrival, command)",
         "gain schedule", "safety filter", "law.step",
         "tracker.estimate", "arrival monitor", "supervisor", "_watch (stderr, landmark ids)",
         "_status", "_act (send)", "_watch_clock", "step's own code")


def one(tree: Path, ks: list[int], blocks: int, flags: list[str]) -> dict[str, dict[str, float]]:
    env = {**os.environ, "PYTHONPATH": f"{tree}{os.pathsep}{BENCH}"}
    out = subprocess.run([sys.executable, str(BENCH / "step_parts.py"), "--json", "--blocks",
                          str(blocks), "--ks", *map(str, ks), *flags], cwd=tree, env=env,
                         check=True, capture_output=True, text=True).stdout
    got: dict[str, dict[str, float]] = json.loads(out.strip().splitlines()[-1])
    return got


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--blocks", type=int, default=20)
    ap.add_argument("--ks", type=int, nargs="+", default=[4, 16])
    ap.add_argument("--out", default="micro_ab")
    ap.add_argument("--gain-schedule", action="store_true")
    ap.add_argument("--moving", action="store_true")
    ap.add_argument("--px4", action="store_true")
    ap.add_argument("--gap-ms", type=float, default=0.0)
    ap.add_argument("--ticks", type=int, default=200)
    args = ap.parse_args()
    flags = (["--gain-schedule"] * args.gain_schedule + ["--moving"] * args.moving + ["--px4"] * args.px4
             + ["--gap-ms", str(args.gap_ms), "--ticks", str(args.ticks)])
    trees = {"before": args.before.resolve(), "after": args.after.resolve()}
    rows: list[dict[str, Any]] = []
    started = time.time()
    for r in range(args.rounds):
        for name in (("before", "after") if r % 2 == 0 else ("after", "before")):
            load = os.getloadavg()[0]
            got = one(trees[name], args.ks, args.blocks, flags)
            rows.append({"round": r + 1, "name": name, "load1": round(load, 2), "figures": got})
            print(f"round {r + 1} {name:>6} load {load:5.2f}: " + "; ".join(
                f"k {k} step {v['step']:.1f} us (ingest {v['ingest per frame']:.1f})"
                for k, v in got.items()), flush=True)
    print(f"medians over {args.rounds} rounds (thread CPU us per tick; 'lower' = rounds where "
          "after < before):")
    for k in map(str, args.ks):
        for key in SHOWN:
            b = [row["figures"][k].get(key, float("nan")) for row in rows if row["name"] == "before"]
            a = [row["figures"][k].get(key, float("nan")) for row in rows if row["name"] == "after"]
            lower = sum(1 for x, y in zip(b, a, strict=True) if y < x)
            print(f"  k {k:>2} {key:>30}: {statistics.median(b):7.1f} -> {statistics.median(a):7.1f}"
                  f" (lower in {lower} of {len(a)})")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{args.out}.json").write_text(json.dumps(
        {"command": "bench/micro_ab.py " + " ".join(sys.argv[1:]),
         "trees": {n: str(p) for n, p in trees.items()}, "started_unix": started,
         "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
