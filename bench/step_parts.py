"""Benchmark: ``Companion.step`` by part, in thread CPU time (issue 22's per-tick budget).

Run: ``.venv/bin/python bench/step_parts.py [--ks 4 16] [--blocks 20] [--json]
[--gain-schedule] [--moving] [--gap-ms MS] [--ticks N]``. The companion
and its fake I/O are bench/latency_micro.py's (the process benchmark's mission and geometry: k
landmarks, the vehicle 1.5 m beside and 1 m above home, 0.2 deg of noise, the safety filter on,
the gimbal off; 50 Hz ticks, a frame folded in before 3 ticks of 5; ``--gain-schedule``: with
``control.gain_schedule: range``, its step a part of its own; ``--moving``: the link reports
:data:`MOVING_M_S` instead of latency_micro's 0.02 m/s, above the schedule's parallax gate, so
its estimates learn every tick instead of holding; ``--gap-ms``: the thread sleeps that long
before each tick and each frame, as the companion's loop waits between them, so the code runs
after a wake-up with whatever the caches kept, instead of back to back). Each part the step calls
(the tracker's estimate, the law, the safety filter, the arrival monitor, the supervisor, the
send, the gimbal, the stderr watch, the status, the clock watch) is wrapped to add up its
``time.thread_time_ns``; the step's own code is the step's total less its parts (a wrapper costs
about 0.3 us, charged to the part). Blocks of 200 ticks; the block with the least step time is
printed (the figure with the least interference from other processes; median block beside the
step's total). With ``--json`` one JSON object (figures by k) on stdout instead.
Nothing is asserted. ``bench/micro_ab.py`` runs this on two trees alternately.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from latency_micro import NOISE_DEG, _Bus, _Clock, _Link  # bench/ on sys.path
from latency_peers import write_mission

from companion.app import Companion
from companion.config import load_mission
from companion.core.types import BearingFrame, Detection

PARTS = (("tracker", "estimate", "tracker.estimate"), ("law", "step", "law.step"),
         ("safety", "step_tracked", "safety filter"), ("monitor", "update", "arrival monitor"),
         ("supervisor", "step", "supervisor"), ("", "_act", "_act (send)"),
         ("", "_gimbal", "_gimbal"), ("", "_watch", "_watch (stderr, landmark ids)"),
         ("", "_status", "_status"), ("", "_watch_clock", "_watch_clock"),
         ("schedule", "step_tracked", "gain schedule"))


MOVING_M_S = (1.0, 0.5, -0.2)
"""The reported velocity with ``--moving``, NED m/s."""


def parts(k: int, blocks: int, ticks: int = 200, schedule: bool = False,
          moving: bool = False, gap_s: float = 0.0) -> dict[str, Any]:
    """The step's CPU time by part at k landmarks, us per tick (and ingest per frame)."""
    with tempfile.TemporaryDirectory(prefix="homing-parts-") as tmp:
        path = Path(tmp) / f"parts_k{k}.yaml"
        scene = write_mission(path, k, 50.0, 14550, 7447, "stacked")
        if schedule:
            raw = yaml.safe_load(path.read_text())
            raw["control"]["gain_schedule"] = "range"
            path.write_text(yaml.safe_dump(raw, sort_keys=False))
        mission, ids, bearings = load_mission(path), scene["ids"], scene["bearings"]
    clock = _Clock()
    link = _Link()
    if moving:
        link.velocity_ned = np.array(MOVING_M_S)
    app = Companion(mission, link, _Bus(), mono=clock, wall=clock)
    rng = np.random.default_rng(3)
    acc: dict[str, int] = {}
    tt = time.thread_time_ns

    restore: list[tuple[type, str, Any]] = []

    def timer(inner: Callable[..., Any], label: str) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = tt()
            try:
                return inner(*args, **kwargs)
            finally:
                acc[label] = acc.get(label, 0) + tt() - t0

        return timed

    def wrap(owner: object, name: str, label: str) -> None:
        try:
            setattr(owner, name, timer(getattr(owner, name), label))
        except AttributeError:
            # An instance of a class compiled by mypyc (`make install-compiled`) takes no
            # attribute: wrap its class's method instead (the tick's own code is not
            # compiled, so it looks the method up on the class), restored after the run.
            cls = type(owner)
            restore.append((cls, name, cls.__dict__[name]))
            setattr(cls, name, timer(cls.__dict__[name], label))

    def frame(stamp_s: float) -> BearingFrame:
        b = bearings + math.radians(NOISE_DEG) * rng.standard_normal(bearings.shape)
        b /= np.linalg.norm(b, axis=1, keepdims=True)
        return BearingFrame(stamp_s, tuple(Detection(i, row) for i, row in zip(ids, b, strict=True)))

    def run(n: int) -> tuple[int, int]:
        todo = [frame(clock.t + 0.02 * (m + 1)) if m % 5 in (0, 2, 3) else None for m in range(n)]
        in_step = in_ingest = 0
        for f in todo:
            clock.t += 0.02
            if gap_s > 0.0:
                time.sleep(gap_s)
            if f is not None:
                t0 = tt()
                app.ingest(f)
                in_ingest += tt() - t0
            if gap_s > 0.0 and f is not None:
                time.sleep(gap_s)
            t0 = tt()
            app.step(new_frame=f is not None)
            in_step += tt() - t0
        return in_step, in_ingest

    run(300)  # tracks confirmed, HOMING
    if app.supervisor.state.value != "HOMING":
        raise RuntimeError(f"the companion is {app.supervisor.state.value}, not HOMING")
    rows = []
    try:
        for attr, name, label in PARTS:
            owner = getattr(app, attr) if attr else app
            if owner is not None:
                wrap(owner, name, label)
        for _ in range(blocks):
            acc.clear()
            in_step, in_ingest = run(ticks)
            row = {label: ns / ticks / 1e3 for label, ns in acc.items()}
            row["step"] = in_step / ticks / 1e3
            row["ingest per frame"] = in_ingest / (ticks * 3 / 5) / 1e3
            rows.append(row)
    finally:
        for cls, name, method in restore:
            setattr(cls, name, method)
    best = min(rows, key=lambda r: r["step"])
    inner_sum = sum(v for key, v in best.items() if key not in ("step", "ingest per frame"))
    best["step's own code"] = best["step"] - inner_sum
    best["step median block"] = statistics.median(r["step"] for r in rows)
    return {key: round(v, 2) for key, v in best.items()}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ks", type=int, nargs="+", default=[4, 16])
    ap.add_argument("--blocks", type=int, default=20)
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ap.add_argument("--gain-schedule", action="store_true",
                    help="the mission with control.gain_schedule: range")
    ap.add_argument("--moving", action="store_true",
                    help="the link reports MOVING_M_S (the schedule learns every tick)")
    ap.add_argument("--gap-ms", type=float, default=0.0,
                    help="sleep this long before each tick and each frame (after a wake-up)")
    ap.add_argument("--ticks", type=int, default=200, help="ticks per block")
    args = ap.parse_args()
    got = {str(k): parts(k, args.blocks, args.ticks, schedule=args.gain_schedule,
                         moving=args.moving, gap_s=args.gap_ms / 1e3)
           for k in args.ks}
    if args.json:
        print(json.dumps(got))
        return 0
    for k, row in got.items():
        print(f"k = {k}: Companion.step by part, us of thread CPU per tick (the least block of "
              f"{args.blocks} x 200 ticks)")
        for key, v in sorted(row.items(), key=lambda kv: -kv[1]):
            print(f"  {key:>30} {v:7.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
