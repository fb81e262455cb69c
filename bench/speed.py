"""Benchmark: field, tracker and lockstep speed (issue 6, part 3).

Run: ``.venv/bin/python bench/speed.py [--quick]``. Prints, on this machine:

- ``navigation_field`` evaluations per second and microseconds per evaluation
  against k (2 to 64 landmarks, 3-D, random bearings near a home), with the
  mission defaults (robust) and the paper's options;
- ``HomingLaw.step`` (the field plus control and arrival test on tracked
  bearings, what the companion runs per control tick) at the same k;
- the tracker's ``update`` frames per second and landmark updates per second
  (a 30 Hz frame of k noisy detections, each one gated and filtered), for both
  engines (``tracker.engine``: ``filterpy``, one filterpy step per landmark, and
  ``stacked``, all landmarks in one batch);
- lockstep episodes (``sim.lockstep.engine.run_episode``, robust law, tracker, 0.5 deg
  noise, 2 % dropout, 30 s simulated) as a multiple of real time at k = 3, 4, 6
  (shipped worlds) and 8, 16 (random worlds), with each engine and with the
  hold-last ablation (no filter: the floor the rest of the loop sets);
- the batched lockstep engine (``sim.lockstep.batched.run_batch``, the same episodes,
  N of them from N seeded starts and seeds, one batch on one core) as a multiple of
  real time per core: simulated seconds of all N episodes over the wall time, for
  N = 1, 64, 256, 1024 (``--batch N,...``).

Targets (issue 6): field <= 30 us per evaluation at k = 16; lockstep >= 500x
real time at k = 4. Issue 12: the batched engine >= 1,000x real time per core at
k = 4. Timings are the best of a few repeats (``time.perf_counter``); nothing is
asserted. The load average is printed: the machine is shared.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

from companion.core.field import navigation_field
from companion.core.homing import HomingLaw, HomingParams
from companion.core.tracking import make_tracker
from companion.core.types import BearingFrame, Detection, TrackedBearings
from sim.lockstep.batched import run_batch
from sim.lockstep.engine import EpisodeSpec, run_episode
from sim.lockstep.scenarios import random_starts, random_world
from sim.lockstep.world import World, load_world

WORLDS = Path(__file__).resolve().parent.parent / "configs" / "worlds"


def best_time(fn: Callable[[], object], number: int, repeat: int = 9) -> float:
    """Best mean seconds per call of ``fn`` over ``repeat`` runs of ``number`` calls."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def scene(k: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """k landmarks on the ground in a 40 deg cone below a home 12 m up; bearings at home
    and at a point 1.5 m away (the near-home case, where every branch is exercised)."""
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0.0, 2.0 * math.pi, k)
    rad = 12.0 * math.tan(math.radians(40.0)) * np.sqrt(rng.uniform(0.05, 1.0, k))
    lms = np.column_stack([rad * np.cos(ang), rad * np.sin(ang), np.zeros(k)])

    def bearings(x: np.ndarray) -> np.ndarray:
        d = lms - x
        out: np.ndarray = d / np.linalg.norm(d, axis=1, keepdims=True)
        return out

    home = np.array([0.0, 0.0, -12.0])
    return bearings(home + np.array([1.0, -0.8, 0.7])), bearings(home)


def field_speed(ks: list[int], number: int) -> None:
    print("navigation_field (3-D), per evaluation:")
    print(f"{'k':>4} {'robust us':>10} {'paper us':>10} {'evals/s':>10} {'step us':>9}")
    for k in ks:
        u, u_star = scene(k, k)
        rob = best_time(partial(navigation_field, u, u_star, 0.05, "linear", "mean", 0.01), number)
        pap = best_time(partial(navigation_field, u, u_star, 0.05), number)
        ids = tuple(f"L{n}" for n in range(k))
        law = HomingLaw(HomingParams(ids, u_star, math.radians(120.0), 0.05))
        tracked = TrackedBearings(0.0, ids, u)
        vel = np.array([0.3, -0.1, 0.05])
        stp = best_time(partial(law.step, tracked, vel), number)
        print(f"{k:>4} {rob * 1e6:>10.1f} {pap * 1e6:>10.1f} {1.0 / rob:>10.0f} {stp * 1e6:>9.1f}")


def tracker_speed(ks: list[int], frames: int) -> None:
    print("tracker update (30 Hz frames of k detections, 0.5 deg noise), per engine:")
    print(f"{'k':>4} {'engine':>9} {'us/frame':>9} {'frames/s':>9} {'us/landmark':>12} "
          f"{'landmarks/s':>12}")
    for k in ks:
        u, _ = scene(k, k)
        ids = tuple(f"L{n}" for n in range(k))
        rng = np.random.default_rng(k)
        seq = []
        for n in range(frames):
            noisy = u + rng.normal(0.0, math.radians(0.5), u.shape)
            noisy /= np.linalg.norm(noisy, axis=1, keepdims=True)
            seq.append(BearingFrame(n / 30.0, tuple(Detection(i, b) for i, b in zip(ids, noisy,
                                                                                    strict=True))))
        for engine in ("filterpy", "stacked"):
            best = math.inf
            for _ in range(3):
                trk = make_tracker(ids, 0.5, 0.3, engine)
                t0 = time.perf_counter()
                for fr in seq:
                    trk.update(fr)
                best = min(best, (time.perf_counter() - t0) / frames)
            print(f"{k:>4} {engine:>9} {best * 1e6:>9.1f} {1.0 / best:>9.0f} "
                  f"{best / k * 1e6:>12.1f} {k / best:>12.0f}")


def lockstep_speed(sim_s: float) -> None:
    print(f"lockstep run_episode (robust, tracker, 0.5 deg noise, 2 % dropout, {sim_s:g} s "
          "simulated):")
    variants: list[tuple[str, dict[str, str]]] = [
        ("filterpy", {"tracker_engine": "filterpy"}),
        ("stacked", {"tracker_engine": "stacked"}),
        ("hold", {"bearing_filter": "hold"}),
    ]
    print(f"{'world':>16} {'k':>3} " + " ".join(f"{'x ' + n:>11}" for n, _ in variants)
          + "  (x real time; wall s of the stacked run)")
    for world, name in lockstep_cases():
        speeds = []
        wall = 0.0
        for vname, extra in variants:
            spec = EpisodeSpec(world=world, seed=1, noise_deg=0.5, dropout=0.02, law="robust",
                               max_time_s=sim_s, **extra)  # type: ignore[arg-type]
            best = math.inf
            sim = 0.0
            for _ in range(2):
                t0 = time.perf_counter()
                result = run_episode(spec)
                best = min(best, time.perf_counter() - t0)
                sim = result.sim_time_s
            speeds.append(sim / best)
            if vname == "stacked":
                wall = best
        print(f"{name:>16} {len(world.landmark_ids):>3} "
              + " ".join(f"{s:>11.0f}" for s in speeds) + f"  ({wall:.2f} s)")


def lockstep_cases() -> list[tuple[World, str]]:
    cases = [(load_world(WORLDS / f"{name}.yaml"), name) for name in ("default", "four_10m", "six")]
    for k in (8, 16):
        cases.append((random_world(100 + k, k_range=(k, k)), f"random k={k}"))
    return cases


def batched_speed(sim_s: float, sizes: list[int]) -> None:
    print(f"batched lockstep run_batch (robust, stacked tracker, 0.5 deg noise, 2 % dropout, "
          f"{sim_s:g} s max; N seeded starts and seeds, one batch, one core), x real time:")
    print(f"{'world':>16} {'k':>3} " + " ".join(f"{'N=' + str(n):>9}" for n in sizes)
          + "  (wall s of the largest)")
    for world, name in lockstep_cases():
        starts = random_starts(world, 64, seed=1)
        speeds = []
        wall = 0.0
        for n in sizes:
            specs = [EpisodeSpec(world=world, seed=i, start_m=starts[i % 64], noise_deg=0.5,
                                 dropout=0.02, law="robust", max_time_s=sim_s,
                                 tracker_engine="stacked") for i in range(n)]
            best = math.inf
            sim = 0.0
            for _ in range(2 if n < 256 else 1):
                t0 = time.perf_counter()
                results = run_batch(specs)
                best = min(best, time.perf_counter() - t0)
                sim = sum(r.sim_time_s for r in results)
            speeds.append(sim / best)
            wall = best
        print(f"{name:>16} {len(world.landmark_ids):>3} "
              + " ".join(f"{s:>9.0f}" for s in speeds) + f"  ({wall:.1f} s)", flush=True)


def machine_reference() -> None:
    """How fast this machine runs plain Python and small numpy calls, so that figures taken on
    two machines can be compared (the project's machines have differed by 3x)."""

    def loop() -> int:
        s = 0
        for i in range(1_000_000):
            s += i
        return s

    a = np.ones(3)
    py = best_time(loop, 1, repeat=5)
    dot = best_time(lambda: a @ a, 10_000) * 1e6
    print(f"machine reference: a 1e6-iteration Python loop {py * 1e3:.0f} ms, a 3-vector numpy dot "
          f"{dot:.2f} us; load average {', '.join(f'{x:.1f}' for x in os.getloadavg())} on "
          f"{os.cpu_count()} cores")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    parser.add_argument("--only", choices=("field", "tracker", "lockstep", "batched"), default=None,
                        help="run one part only")
    parser.add_argument("--batch", type=lambda t: [int(x) for x in t.split(",")],
                        default=[1, 64, 256, 1024], help="batch sizes N (comma-separated)")
    args = parser.parse_args()
    print(f"# {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()}, numpy {np.__version__}")
    machine_reference()
    number = 100 if args.quick else 500
    if args.only in (None, "field"):
        field_speed([2, 3, 4, 8, 16, 32, 64], number)
        print()
    if args.only in (None, "tracker"):
        tracker_speed([3, 4, 8, 16, 32], 30 if args.quick else 300)
        print()
    if args.only in (None, "lockstep"):
        lockstep_speed(5.0 if args.quick else 30.0)
        print()
    if args.only in (None, "batched"):
        batched_speed(5.0 if args.quick else 30.0, [n for n in args.batch if not args.quick or n <= 64])


if __name__ == "__main__":
    main()
