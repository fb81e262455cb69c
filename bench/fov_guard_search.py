"""Search for lockstep episodes where the FOV guard is what keeps the landmarks in view.

On the shipped worlds' admissible starts (5 deg inside the cone, at rest) the guard never
binds (issue 11). This script looks for harder starts, and keeps the episodes where the
robust field (the mission default) flies with no FOV violation while the same field without
its guard (``robust-noguard``: the repel branch deleted) breaks the cone:

- positions whose worst landmark is within ``--edge-deg`` of the cone's edge (the gimbal's
  cone around the mean bearing), drawn by ``sim.lockstep.scenarios.random_starts`` with a
  small margin and filtered, at ``--min-dist``-``--max-dist`` m from home (close to the
  landmarks included);
- an initial velocity of ``--speeds`` m/s along the direction that widens the landmarks'
  cone fastest (the gradient of the worst landmark's angle from the mean bearing), i.e.
  toward the obstacle set;
- noise off (camera, dropouts, reported velocity), so an episode is a property of the
  field, not of a noise draw.

Prints one line per episode found, ready to paste into tests/closed_loop/test_fov_guard.py:

    .venv/bin/python bench/fov_guard_search.py --starts 40 --out bench/results/fov_guard_search.txt
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from sim.bench.batch import run_many
from sim.lockstep.engine import EpisodeSpec
from sim.lockstep.scenarios import random_starts, widening_direction
from sim.lockstep.world import World, cone_offset, load_world

WORLDS = Path(__file__).resolve().parents[1] / "configs" / "worlds"


def spec(world: World, start: np.ndarray, v0: np.ndarray, law: str, max_time_s: float
         ) -> EpisodeSpec:
    return EpisodeSpec(world=world, seed=0, start_m=start, start_velocity_m_s=v0,
                       noise_deg=0.0, dropout=0.0, velocity_noise_m_s=0.0, law=law,
                       max_time_s=max_time_s)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--worlds", nargs="*", default=["default", "four_10m", "six",
                                                    "near_coincident", "paper_fig3_3d"])
    ap.add_argument("--starts", type=int, default=30, help="candidate positions per world")
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--min-dist", type=float, default=2.0)
    ap.add_argument("--max-dist", type=float, default=15.0)
    ap.add_argument("--edge-deg", type=float, default=4.0,
                    help="keep positions whose worst landmark is within this of the edge")
    ap.add_argument("--speeds", type=float, nargs="*", default=[0.0, 1.5, 3.0])
    ap.add_argument("--max-time", type=float, default=60.0)
    ap.add_argument("--processes", type=int, default=1)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    lines = [f"# {' '.join(sys.argv)}"]
    t0 = time.perf_counter()
    for name in args.worlds:
        world = load_world(WORLDS / f"{name}.yaml")
        half = math.radians(0.5 * world.camera.fov_deg)
        pool = random_starts(world, 40 * args.starts, seed=args.seed, min_dist_m=args.min_dist,
                             max_dist_m=args.max_dist, margin_deg=0.5)
        near = [s for s in pool
                if cone_offset(s, world.landmarks_m, world.landmark_ids)[0]
                >= half - math.radians(args.edge_deg)][: args.starts]
        cases = [(n, s, speed) for n, s in enumerate(near) for speed in args.speeds]
        specs = []
        for _, s, speed in cases:
            v0 = speed * widening_direction(world, s)
            specs += [spec(world, s, v0, "robust", args.max_time),
                      spec(world, s, v0, "robust-noguard", args.max_time)]
        ms = run_many(specs, processes=args.processes)
        found = 0
        for k, (n, s, speed) in enumerate(cases):
            guarded, bare = ms[2 * k], ms[2 * k + 1]
            if guarded["fov_violations"] == 0 and bare["fov_violations"] > 0:
                found += 1
                edge = math.degrees(half - cone_offset(s, world.landmarks_m,
                                                       world.landmark_ids)[0])
                v0 = [round(float(c), 3) for c in speed * widening_direction(world, s)]
                lines.append(
                    f"{name} start {n}: {[round(float(c), 3) for c in s]} v0 {v0} speed {speed} "
                    f"({edge:.2f} deg inside the edge, {np.linalg.norm(s - world.home_m):.1f} m "
                    f"from home): guarded arrived {guarded['arrived']} margin "
                    f"{guarded['min_fov_margin_deg']} t {guarded['time_to_arrival_s']}; noguard violations "
                    f"{bare['fov_violations']} margin {bare['min_fov_margin_deg']} arrived "
                    f"{bare['arrived']}")
        both = sum(ms[2 * k]["fov_violations"] > 0 for k in range(len(cases)))
        lines.append(f"# {name}: {len(near)} positions near the edge, {len(cases)} episodes "
                     f"each law; guard needed in {found}; guarded field violating in {both}")
        print("\n".join(lines[-found - 1:]), flush=True)
    lines.append(f"# wall {time.perf_counter() - t0:.0f} s")
    print(lines[-1])
    if args.out:
        args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
