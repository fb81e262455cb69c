"""Benchmark: the inertial velocity filter's per-tick cost for one vehicle (issue 22's budget),
its one-vehicle path against the batched code on the same calls, alternately in one process.

Run: ``.venv/bin/python bench/inertial_cost.py [--ks 4 16] [--rounds 10] [--ticks 300]``.
The calls are recorded from bench/step_parts.py's ``--px4`` run (PX4's defaults, the vehicle
moving near home, the filter running and measuring: the tick's ``step``, ``gain_scale``,
``arrival_velocity`` and ``command`` with their arguments, after a warm-up), then replayed on
two fresh filters (:class:`companion.core.inertial_velocity.TrackedInertial`'s filter with its
range estimates as recorded): ``one`` (the default: companion.core.inertial_velocity_one) and
``batched`` (``one_vehicle_path = False``: the batched engine's code on one vehicle). Each round
times one block of each, the order swapped every round (``time.thread_time_ns``); printed:
us per tick, median and least over the rounds, and in how many rounds ``one`` was the
cheaper. The two filters' outputs are compared to the bit on the way. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import numpy as np
import step_parts  # bench/ on sys.path

from companion.core.inertial_velocity import InertialVelocity


def record(k: int, ticks: int) -> tuple[InertialVelocity, list[tuple[str, tuple[Any, ...]]]]:
    """A filter's state after the warm-up and the calls of ``ticks`` ticks after it."""
    calls: list[tuple[str, tuple[Any, ...]]] = []
    start: list[InertialVelocity] = []
    orig = {name: getattr(InertialVelocity, name)
            for name in ("step", "gain_scale", "arrival_velocity", "command")}

    def spy(name: str) -> Any:
        def call(self: InertialVelocity, *args: Any) -> Any:
            if recording[0]:
                if not start:
                    start.append(clone(self))
                calls.append((name, tuple(np.copy(a) if isinstance(a, np.ndarray) else a
                                          for a in args)))
            return orig[name](self, *args)
        return call

    recording = [False]
    for name in orig:
        setattr(InertialVelocity, name, spy(name))
    try:
        step_parts.parts(k, 1, ticks=ticks, px4=True,
                         on_block=lambda: recording.__setitem__(0, True))
    finally:
        for name, fn in orig.items():
            setattr(InertialVelocity, name, fn)
    return start[0], calls


def clone(f: InertialVelocity) -> InertialVelocity:
    g = InertialVelocity(f.params, f.home, sigma_rad=f.sigma_rad)
    for name in ("x", "p", "on", "measured", "blind_s", "cmd", "cmd_known", "accel", "last_t_s"):
        setattr(g, name, np.copy(getattr(f, name)))
    return g


def replay(f: InertialVelocity, calls: list[tuple[str, tuple[Any, ...]]]) -> tuple[int, list[Any]]:
    outs = []
    tt = time.thread_time_ns
    t0 = tt()
    for name, args in calls:
        outs.append(getattr(f, name)(*args))
    return tt() - t0, outs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ks", type=int, nargs="+", default=[4, 16])
    ap.add_argument("--rounds", type=int, default=10)
    ap.add_argument("--ticks", type=int, default=300)
    args = ap.parse_args()
    for k in args.ks:
        start, calls = record(k, args.ticks)
        ticks = sum(1 for name, _ in calls if name == "step")
        got: dict[str, list[float]] = {"one": [], "batched": []}
        lower = 0
        for r in range(args.rounds):
            order = ("one", "batched") if r % 2 == 0 else ("batched", "one")
            outs = {}
            for which in order:
                f = clone(start)
                f.one_vehicle_path = which == "one"
                ns, outs[which] = replay(f, calls)
                got[which].append(ns / ticks / 1e3)
            lower += got["one"][-1] < got["batched"][-1]
            same = all(np.asarray(a).tobytes() == np.asarray(b).tobytes()
                       for a, b in zip(outs["one"], outs["batched"], strict=True))
            if not same:
                print(f"k = {k}: the outputs DIFFER in round {r + 1}")
        print(f"k = {k} ({ticks} ticks, {len(calls)} calls, the filter "
              f"{'on' if bool(start.on) else 'off'} at the start): us per tick, median (least) "
              f"over {args.rounds} rounds: one-vehicle path {statistics.median(got['one']):.1f} "
              f"({min(got['one']):.1f}), batched code {statistics.median(got['batched']):.1f} "
              f"({min(got['batched']):.1f}); one cheaper in {lower} of {args.rounds}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
