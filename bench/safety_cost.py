"""Benchmark: the FOV safety filter's time per control step (issue 13, section 3).

Run: ``.venv/bin/python bench/safety_cost.py [--steps N] [--out bench/results/safety_cost.txt]``.
Nothing is asserted: timings are measured, not tested.

What is timed: :meth:`companion.core.safety.SafetyFilter.step_tracked`, the call the
companion's loop (``homing fly``) and the scalar lockstep engine make once per control
tick: the tracker-lag observers, the inverse-range filters, the lag compensation, the
constraints and their derivatives, the soft minimum and the closed-form QP, for one
vehicle. For comparison the homing law's own step
(:meth:`companion.core.homing.HomingLaw.step`) on the same inputs. Geometry: a random world
(``sim.lockstep.scenarios.random_world_raw``, seeded) with k landmarks, the vehicle 3 m
beside and 2 m above home moving at 1.5 m/s, exact bearings and rates; both constraint forms
(``cone``: k constraints; ``pairwise``: k (k - 1) / 2). Each case: ``--steps`` calls after
50 warm-up calls, ``time.perf_counter`` around each; median and p99 in microseconds.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np

from companion.config import homing_params
from companion.core.homing import HomingLaw
from companion.core.measurement import bearings_from
from companion.core.safety import SafetyFilter, SafetyParams
from companion.core.types import TrackedBearings
from sim.lockstep.scenarios import random_world_raw
from sim.lockstep.world import World, build_world


def _world(k: int, seed: int) -> tuple[World, np.ndarray, np.ndarray]:
    raw = random_world_raw(seed, k_range=(k, k), fov_deg=100.0 if k <= 8 else 120.0,
                           margin_deg=10.0 if k <= 8 else 15.0)
    world = build_world(raw, f"<random world {seed}, k = {k}>", Path.cwd())
    return world, world.home_m + np.array([3.0, 0.0, -2.0]), world.landmarks_m


def _case(k: int, constraint: str, steps: int) -> tuple[float, float, float, float]:
    world, x, lms = _world(k, 1000 + k)
    w = np.array([0.0, 1.5, 0.3])
    ids = world.landmark_ids
    mission = world.mission
    params = homing_params(mission)
    sf = SafetyFilter(SafetyParams(constraint="cone" if constraint == "cone" else "pairwise"),
                      ids, 3, params.fov_rad,
                      params.gains.max_accel_m_s2)
    law = HomingLaw(params)
    times_sf: list[float] = []
    times_law: list[float] = []
    dt = 1.0 / mission.control.rate_hz
    for n in range(50 + steps):
        pos = x + w * n * dt
        u = bearings_from(pos, lms)
        r = np.linalg.norm(lms - pos, axis=1)
        rates = -(w - u * (u @ w)[:, None]) / r[:, None]
        tracked = TrackedBearings(stamp_s=n * dt, landmark_ids=ids, bearings_ned=u,
                                  rates_ned=rates, rate_sigma=np.full(k, 0.005),
                                  rate_lag_s=np.full(k, 0.15))
        t0 = time.perf_counter()
        hs = law.step(tracked, w)
        t1 = time.perf_counter()
        sf.step_tracked(tracked, w, hs.accel_ned_m_s2)
        t2 = time.perf_counter()
        if n >= 50:
            times_law.append(t1 - t0)
            times_sf.append(t2 - t1)
    us = 1e6
    return (float(np.median(times_sf)) * us, float(np.percentile(times_sf, 99)) * us,
            float(np.median(times_law)) * us, float(np.percentile(times_law, 99)) * us)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--out", default="bench/results/safety_cost.txt")
    args = ap.parse_args()
    lines = [f"# bench/safety_cost.py --steps {args.steps}; {platform.processor() or platform.machine()}, "
             f"{os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}; "
             f"load average {', '.join(f'{x:.2f}' for x in os.getloadavg())}",
             f"{'k':>3} {'constraint':>10} {'constraints':>11} {'filter p50 us':>14} "
             f"{'filter p99 us':>14} {'law p50 us':>11} {'law p99 us':>11} {'share of 20 ms':>15}"]
    for k in (4, 8, 16):
        for constraint in ("cone", "pairwise"):
            p50, p99, law50, law99 = _case(k, constraint, args.steps)
            n = k if constraint == "cone" else k * (k - 1) // 2
            lines.append(f"{k:>3} {constraint:>10} {n:>11} {p50:>14.0f} {p99:>14.0f} "
                         f"{law50:>11.0f} {law99:>11.0f} {p50 / 20000:>15.1%}")
    text = "\n".join(lines)
    print(text)
    Path(args.out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

