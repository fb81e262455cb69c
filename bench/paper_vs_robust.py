"""Reproduce the paper-vs-robust figures of docs/results.md with the project's lockstep sim.

    .venv/bin/python bench/paper_vs_robust.py            # both tables (a few minutes on 2 cores)

Table 1: 16 random worlds (3-8 landmarks, home 8-20 m up, 100 deg FOV), 5
admissible random starts each (5-15 m from home), 0.3 deg camera noise and
the worlds' 2 % dropouts: arrival within 120 s (truth at rest within 0.3 m of
home for 1 s), median time, worst pairwise angle (100 deg minus the smallest
FOV margin), for the paper's field and the robust default, same starts, same
seeds, the same tracker, gains (accel_gain 3, damping 1.2) and limits.

Table 2: every shipped world, 50 admissible starts, noise off: both fields.
Prints; asserts nothing.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from sim.bench.batch import run_many
from sim.lockstep.engine import EpisodeSpec
from sim.lockstep.scenarios import random_starts, random_world
from sim.lockstep.world import load_world

WORLDS = Path(__file__).resolve().parent.parent / "configs" / "worlds"


def row(name: str, law: str, ms: list[dict[str, object]]) -> str:
    t = [float(m["time_to_arrival_s"]) for m in ms if m["arrived"]]  # type: ignore[arg-type]
    margin = min(float(m["min_fov_margin_deg"]) for m in ms)  # type: ignore[arg-type]
    med = f"{np.median(t):6.1f}" if t else "     -"
    viol = sum(int(m["fov_violations"]) > 0 for m in ms)  # type: ignore[call-overload]
    return (f"| {name:<22} | {law:<6} | {len(t):>3}/{len(ms):<3} | {med} | "
            f"{100.0 - margin if 'random' in name else margin:6.1f} | {viol:>3} |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--worlds", type=int, default=16)
    p.add_argument("--starts", type=int, default=5)
    p.add_argument("--shipped-starts", type=int, default=50)
    args = p.parse_args()
    t0 = time.time()
    print("| worlds                 | field  | arrived | median s | worst pair deg | FOV-violating |")
    print("|---|---|---|---|---|---|")
    for law in ("paper", "robust"):
        specs = []
        for k in range(args.worlds):
            w = random_world(100 + k, noise_deg=0.3)
            specs += [EpisodeSpec(world=w, seed=n, start_m=s, law=law)
                      for n, s in enumerate(random_starts(w, args.starts, seed=k))]
        print(row(f"{args.worlds} random x {args.starts}", law, run_many(specs)), flush=True)
    print()
    print("| shipped world          | field  | arrived | median s | min FOV margin deg | FOV-violating |")
    print("|---|---|---|---|---|---|")
    for path in sorted(WORLDS.glob("*.yaml")):
        w = load_world(path)
        starts = random_starts(w, args.shipped_starts, seed=2024)
        for law in ("paper", "robust"):
            specs = [EpisodeSpec(world=w, seed=n, start_m=s, noise_deg=0.0, dropout=0.0,
                                 velocity_noise_m_s=0.0, law=law) for n, s in enumerate(starts)]
            print(row(path.stem, law, run_many(specs)), flush=True)
    print(f"\n({time.time() - t0:.0f} s wall)")


if __name__ == "__main__":
    main()
