"""Benchmark: ``Companion.step`` by part, in thread CPU time (issue 22's per-tick budget).

Run: ``.venv/bin/python bench/step_parts.py [--ks 4 16] [--blocks 20] [--json]
[--gain-schedule] [--moving] [--px4] [--gap-ms MS] [--ticks N]``. The companion
and its fake I/O are bench/latency_micro.py's (the process benchmark's mission and geometry: k
landmarks, the vehicle 1.5 m beside and 1 m above home, 0.2 deg of noise, the safety filter on,
the gimbal off; 50 Hz ticks, a frame folded in before 3 ticks of 5; ``--gain-schedule``: with
``control.gain_schedule: range``, its step a part of its own; ``--moving``: the link reports
:data:`MOVING_M_S` instead of latency_micro's 0.02 m/s, above the schedule's parallax gate, so
its estimates learn every tick instead of holding; ``--px4``: the mission with
``mavlink.autopilot: px4`` and PX4's defaults (acceleration setpoints, the gain schedule, the
inertial velocity filter, ``control.velocity_source: bearings_inertial``), the link in
OFFBOARD, and the vehicle moving on :func:`px4_path` (a loop near home at about 0.8 m/s, the
frames its true bearings, the link its true velocity), so the ranges are learnt from true
parallax and the filter runs and measures (the share of the blocks' ticks it ran and
measured is printed as ``inertial on %`` and ``inertial measured %``); ``--gap-ms``: the
thread sleeps that long before each tick and each frame, as the companion's loop waits between
them, so the code runs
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
from latency_peers import geometry, write_mission

from companion.app import Companion
from companion.config import load_mission
from companion.core.types import BearingFrame, Detection
from companion.protocol.mavlink_events import intent_mode

PARTS = (("tracker", "estimate", "tracker.estimate"), ("law", "step", "law.step"),
         ("safety", "step_tracked", "safety filter"), ("monitor", "update", "arrival monitor"),
         ("supervisor", "step", "supervisor"), ("", "_act", "_act (send)"),
         ("", "_gimbal", "_gimbal"), ("", "_watch", "_watch (stderr, landmark ids)"),
         ("", "_status", "_status"), ("", "_watch_clock", "_watch_clock"),
         ("schedule", "step_tracked", "gain schedule"),
         ("inertial", "step", "inertial velocity"),
         ("inertial", "gain_scale", "inertial (gain_scale, arrival)"),
         ("inertial", "arrival_velocity", "inertial (gain_scale, arrival)"))
# (the filter's ``command`` runs inside ``_act``: in that part's figure)
SHARES = ("inertial on %", "inertial measured %")
"""Keys of a row that are shares of ticks, not us."""


MOVING_M_S = (1.0, 0.5, -0.2)
"""The reported velocity with ``--moving``, NED m/s."""


PX4_CENTRE_M = np.array([0.4, 0.0, -0.3])
"""The centre of the ``--px4`` loop from home, NED m."""


def px4_path(t_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The ``--px4`` vehicle's offset from home and velocity at ``t_s`` (NED m, m/s): a loop of
    0.6 m radius about :data:`PX4_CENTRE_M` at 1.4 rad/s (0.84 m/s; the bearings stay within
    the filter's 6 deg of home at the benchmark's 17-20 m ranges), tilted so every axis moves."""
    w = 1.4
    c, s = math.cos(w * t_s), math.sin(w * t_s)
    pos = PX4_CENTRE_M + 0.6 * np.array([c, s * 0.8, s * 0.6])
    vel = 0.6 * w * np.array([-s, c * 0.8, c * 0.6])
    return pos, vel


def parts(k: int, blocks: int, ticks: int = 200, schedule: bool = False,
          moving: bool = False, gap_s: float = 0.0, px4: bool = False,
          on_block: Callable[[], None] | None = None) -> dict[str, Any]:
    """The step's CPU time by part at k landmarks, us per tick (and ingest per frame);
    ``on_block`` is called once after the warm-up (bench/inertial_cost.py records from there)."""
    with tempfile.TemporaryDirectory(prefix="homing-parts-") as tmp:
        path = Path(tmp) / f"parts_k{k}.yaml"
        scene = write_mission(path, k, 50.0, 14550, 7447, "stacked")
        if schedule or px4:
            raw = yaml.safe_load(path.read_text())
            if schedule:
                raw["control"]["gain_schedule"] = "range"
            if px4:
                raw["mavlink"]["autopilot"] = "px4"
            path.write_text(yaml.safe_dump(raw, sort_keys=False))
        mission, ids, bearings = load_mission(path), scene["ids"], scene["bearings"]
    if px4 and mission.control.velocity_source != "bearings_inertial":
        raise RuntimeError("the PX4 mission does not run the inertial velocity")
    _, landmarks, home, _ = geometry(k)
    clock = _Clock()
    link = _Link()
    if moving:
        link.velocity_ned = np.array(MOVING_M_S)
    if px4:
        link.status.mode = intent_mode("px4", "control")
        link.velocity_ned = px4_path(clock.t)[1]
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
        if px4:
            at = landmarks - (home + px4_path(stamp_s)[0])
            view = at / np.linalg.norm(at, axis=1, keepdims=True)
        else:
            view = bearings
        b = view + math.radians(NOISE_DEG) * rng.standard_normal(view.shape)
        b /= np.linalg.norm(b, axis=1, keepdims=True)
        return BearingFrame(stamp_s, tuple(Detection(i, row) for i, row in zip(ids, b, strict=True)))

    on = [0, 0]  # ticks the inertial filter ran, measured

    def run(n: int) -> tuple[int, int]:
        todo = [frame(clock.t + 0.02 * (m + 1)) if m % 5 in (0, 2, 3) else None for m in range(n)]
        vels = [px4_path(clock.t + 0.02 * (m + 1))[1] for m in range(n)] if px4 else []
        in_step = in_ingest = 0
        for m, f in enumerate(todo):
            clock.t += 0.02
            if px4:
                link.velocity_ned = vels[m]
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
            if app.inertial is not None:
                on[0] += bool(app.inertial.filter.on)
                on[1] += bool(app.inertial.filter.measured)
        return in_step, in_ingest

    run(600 if px4 else 300)  # tracks confirmed, HOMING (PX4: the ranges learnt)
    if app.supervisor.state.value != "HOMING":
        raise RuntimeError(f"the companion is {app.supervisor.state.value}, not HOMING")
    rows = []
    if on_block is not None:
        on_block()
    try:
        for attr, name, label in PARTS:
            owner = getattr(app, attr) if attr else app
            if owner is not None:
                wrap(owner, name, label)
        for _ in range(blocks):
            acc.clear()
            on[:] = [0, 0]
            in_step, in_ingest = run(ticks)
            row = {label: ns / ticks / 1e3 for label, ns in acc.items()}
            if app.inertial is not None:
                row["inertial on %"] = 100.0 * on[0] / ticks
                row["inertial measured %"] = 100.0 * on[1] / ticks
            row["step"] = in_step / ticks / 1e3
            row["ingest per frame"] = in_ingest / (ticks * 3 / 5) / 1e3
            rows.append(row)
    finally:
        for cls, name, method in restore:
            setattr(cls, name, method)
    best = min(rows, key=lambda r: r["step"])
    inner_sum = sum(v for key, v in best.items() if key not in ("step", "ingest per frame", *SHARES))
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
    ap.add_argument("--px4", action="store_true",
                    help="PX4's defaults (the inertial velocity filter), the vehicle moving")
    ap.add_argument("--gap-ms", type=float, default=0.0,
                    help="sleep this long before each tick and each frame (after a wake-up)")
    ap.add_argument("--ticks", type=int, default=200, help="ticks per block")
    args = ap.parse_args()
    got = {str(k): parts(k, args.blocks, args.ticks, schedule=args.gain_schedule,
                         moving=args.moving, gap_s=args.gap_ms / 1e3, px4=args.px4)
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
