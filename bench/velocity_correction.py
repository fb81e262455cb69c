"""Arrival declarations and the truth speed near home with and without the velocity
correction (mission ``control.velocity_correction``, companion.core.velocity_correction).

Two measurements per world, each for every variant (``none``, or ``bearings:TAU`` with the
low-pass time constant TAU s, optionally ``bearings:TAU:arrival`` with the arrival test's
speed clause on the corrected velocity):

1. Declarations: random starts (:func:`sim.lockstep.scenarios.random_starts`, the standard
   bench's 5-15 m, 5 deg inside the cone) flown by :func:`sim.bench.batch.run_many` (the
   batched engine, the world's mission and autopilot errors) at each camera noise and each
   start seed: declared, the truth speed at declaration (how many at or above 0.2 m/s), the
   farthest declaration and the median time to declare (bench/arrival_declarations.py's
   summary).
2. Still near home (``--still N``): N starts flown with the arrival test off (its speed
   threshold 1e-9 m/s, so it never declares) for 40 s in the scalar engine with a trace; the
   RMS truth speed (from the traced positions) and the mean distance to home over 20-40 s,
   and the fraction of that time at or above 0.2 m/s.

Run: ``.venv/bin/python bench/velocity_correction.py --world px4_sih --starts 40 --seeds 7 8``
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import msgspec
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from arrival_declarations import summary  # noqa: E402 (also adds declared_time_s)

from sim.bench.batch import run_many  # noqa: E402
from sim.lockstep.engine import EpisodeSpec, run_episode  # noqa: E402
from sim.lockstep.scenarios import random_starts  # noqa: E402
from sim.lockstep.world import World, load_world  # noqa: E402


def with_variant(world: World, variant: str, still: bool = False) -> World:
    """``world`` with its mission's correction set by ``variant`` (module docstring); with
    ``still`` the arrival test never declares."""
    name, _, rest = variant.partition(":")
    tau, _, arrival = rest.partition(":")
    m = world.mission
    control = msgspec.structs.replace(m.file.control, velocity_correction=name)
    if tau:
        control = msgspec.structs.replace(control, correction_time_s=float(tau))
    a = m.file.arrival
    if arrival:
        a = msgspec.structs.replace(a, corrected_speed=True)
    if still:
        a = msgspec.structs.replace(a, max_speed=1e-9)
    file = msgspec.structs.replace(m.file, control=control, arrival=a)
    return replace(world, mission=replace(m, file=file))


def _still_one(args: tuple[World, int, Any, float]) -> tuple[float, float, float]:
    world, seed, start, noise = args
    r = run_episode(EpisodeSpec(world=world, seed=seed, start_m=start, noise_deg=noise,
                                keep_trace=True, max_time_s=40.0))
    t = np.array(r.trace.t_s)
    p = np.array(r.trace.position_m)
    dist = np.array(r.trace.distance_m)
    v = np.diff(p, axis=0) / np.diff(t)[:, None]
    sel = t[1:] >= 20.0
    sp = np.linalg.norm(v[sel], axis=1)
    return (float(np.sqrt(np.mean(sp ** 2))), float(np.mean(dist[1:][sel])),
            float(np.mean(sp >= 0.2)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", nargs="+", default=["px4_sih"])
    ap.add_argument("--starts", type=int, default=40, help="0: the still run only")
    ap.add_argument("--seeds", type=int, nargs="+", default=[7, 8])
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.5])
    ap.add_argument("--variants", nargs="+", default=["none", "bearings"])
    ap.add_argument("--still", type=int, default=0, help="starts of the still-near-home run")
    ap.add_argument("--processes", type=int, default=2)
    args = ap.parse_args()
    for name in args.world:
        world = load_world(ROOT / "configs" / "worlds" / f"{name}.yaml")
        for noise in args.noise:
            for k, seed in enumerate(args.seeds if args.starts > 0 else []):
                starts = random_starts(world, args.starts, seed=seed)
                for variant in args.variants:
                    w = with_variant(world, variant)
                    # Episode seeds differ between start seeds: starts with the same noise
                    # draws converge to the same flight near home.
                    specs = [EpisodeSpec(world=w, seed=1000 * k + n, start_m=s, noise_deg=noise)
                             for n, s in enumerate(starts)]
                    out = run_many(specs, processes=args.processes)
                    print(f"{name} noise {noise} deg, {args.starts} starts (seed {seed}, "
                          f"episodes {1000 * k}+), {variant:22s}: {summary(out)}", flush=True)
            if args.still:
                starts = random_starts(world, args.still, seed=args.seeds[0])
                with Pool(args.processes) as pool:
                    for variant in args.variants:
                        w = with_variant(world, variant, still=True)
                        res = np.array(pool.map(_still_one, [(w, n, s, noise)
                                                             for n, s in enumerate(starts)]))
                        print(f"{name} noise {noise} deg, {args.still} starts, arrival off, "
                              f"{variant:22s}: truth speed RMS 20-40 s "
                              f"{np.sqrt(np.mean(res[:, 0] ** 2)):.3f} m/s (per start "
                              f"{' '.join(f'{x:.3f}' for x in res[:, 0])}), mean distance "
                              f"{res[:, 1].mean():.3f} m, time >= 0.2 m/s "
                              f"{100 * res[:, 2].mean():.1f} %", flush=True)


if __name__ == "__main__":
    main()
