"""Benchmark: two source trees' import cost, alternately (A, B, B, A, ...): the start-up a build
adds before the companion's first tick (e.g. the pure tree against one with mypyc's extensions).

Run: ``.venv/bin/python bench/import_ab.py BEFORE_TREE AFTER_TREE [--rounds N]
[--module companion.app] [--out NAME]``. A tree is a checkout of this repository (``git
archive COMMIT | tar -x -C DIR``, with or without compiled extensions beside the sources). Each
round starts, per tree, a fresh ``python -c "import MODULE"`` with the tree as its working
directory and first on ``PYTHONPATH`` (as bench/micro_ab.py runs them; byte code as cached in
the tree), the order swapped every round; figures: the child's CPU time (user + system,
``resource.getrusage(RUSAGE_CHILDREN)``) and wall time. One warm-up run per tree first (the
page cache, the byte-code cache). Prints each round and the medians, with in how many rounds
the second tree was the lower; saves ``bench/results/NAME.json``. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def one(tree: Path, module: str) -> tuple[float, float]:
    """(CPU s, wall s) of one ``python -c "import MODULE"`` in ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", f"import {module}"], cwd=tree, env=env, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--module", default="companion.app")
    ap.add_argument("--out", default="import_ab")
    args = ap.parse_args()
    trees = {"before": args.before.resolve(), "after": args.after.resolve()}
    for tree in trees.values():
        one(tree, args.module)
    rows: list[dict[str, object]] = []
    got: dict[str, list[tuple[float, float]]] = {"before": [], "after": []}
    for r in range(args.rounds):
        for name in ("before", "after") if r % 2 == 0 else ("after", "before"):
            load = os.getloadavg()[0]
            cpu, wall = one(trees[name], args.module)
            got[name].append((cpu, wall))
            rows.append({"round": r + 1, "name": name, "load1": round(load, 2), "cpu_s": cpu,
                         "wall_s": wall})
            print(f"round {r + 1} {name:>6} load {load:5.2f}: CPU {cpu * 1e3:6.0f} ms, "
                  f"wall {wall * 1e3:6.0f} ms", flush=True)
    for i, what in enumerate(("CPU", "wall")):
        b = [x[i] for x in got["before"]]
        a = [x[i] for x in got["after"]]
        lower = sum(y < x for x, y in zip(b, a, strict=True))
        print(f"median {what}: {statistics.median(b) * 1e3:.0f} -> {statistics.median(a) * 1e3:.0f} ms "
              f"(lower in {lower} of {args.rounds})")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{args.out}.json").write_text(json.dumps(
        {"command": "bench/import_ab.py " + " ".join(sys.argv[1:]),
         "trees": {n: str(p) for n, p in trees.items()}, "module": args.module, "rows": rows},
        indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
