"""Why a finished ``bench/sitl_flight.py`` run took the time it took to declare arrival.

``python -m bench.sitl.declare_wait OUT/run-1 [OUT/run-2 ...] [--json FILE]``: replays the
companion's arrival test (:class:`companion.core.arrival.ArrivalMonitor`, with the run's own
mission in force) on the flight log's HOMING ticks (``flight.jsonl``: the tracked bearings, the
reported velocity, the UNIX time of each tick) and says, for every tick, which of its clauses
failed, beside the simulator's truth at that time (``samples.json.gz``: distance from home and
speed, interpolated). Printed per run:

- the declaration time (s after the first HOMING tick) the replay finds and the one the flight
  log records (they agree when the replay is faithful: the log's bearings are rounded to 1e-6);
  and two what-ifs: the window kept over the ticks outside HOMING (a HOLD "under 2 landmarks"
  when the tracks age out resets it), and the test without its reported-speed clause (the
  autopilot's velocity estimate: its error holds the declaration back while the bearings
  say still);
- per second of the flight, the clause that failed most (``conv_angle``: the window's mean v
  more than ``max_angle`` from v*; ``conv_delta``: a mean delta_ij above ``max_delta``;
  ``speed``: the window's mean reported speed at or above ``max_speed``; ``still_angle`` /
  ``still_delta``: the two half-windows disagree; ``short``: the window spans less than
  ``hold_s``; ``ok``: the test passed), with the truth's distance and speed;
- the passes of the vehicle through the arrival radius (truth), each with how long it stayed,
  its slowest true speed, and the mean reported speed over it: a pass that meets every bearing
  clause but not ``speed`` is a wait on the autopilot's velocity estimate.

With ``control.velocity_source: bearings_inertial`` the flight's test read the inertial
velocity, which the tick log does not hold: the replay's speed clause then reads the report
(``arrival_velocity`` says which), and only the replay without that clause is the flight's.

Only the arrival test is replayed (the law's field from the logged tracked bearings); the law's
command, the integral and the supervisor are not needed for it. A measurement aid, not a test.
"""

from __future__ import annotations

import argparse
import dataclasses
import gzip
import json
import math
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from bench.sitl.truth import interp_rows
from companion.config import homing_params, load_mission
from companion.core.arrival import (
    STILL_DELTA_FACTOR,
    STILL_FACTOR,
    ArrivalMonitor,
    fixed_mean,
)
from companion.core.homing import HomingLaw
from companion.core.measurement import angle_between
from companion.core.types import TrackedBearings

CLAUSES = ("short", "conv_angle", "conv_delta", "speed", "still_angle", "still_delta", "ok")


def failed_clause(mon: ArrivalMonitor) -> str:
    """The first clause of the window test that fails on ``mon``'s current window (``ok`` when
    none does), in the order of :data:`CLAUSES`; reads the monitor's running totals."""
    th = mon.thresholds
    n = len(mon._t)  # a measurement aid: reads the monitor's window
    if n == 0 or mon._t[-1] - mon._t[0] < th.hold_s:
        return "short"
    assert mon._v_star is not None
    if angle_between(fixed_mean(mon._sum_v, n), mon._v_star) >= th.max_angle_rad:
        return "conv_angle"
    if float(np.abs(fixed_mean(mon._sum_d, n)).max()) >= th.max_delta:
        return "conv_delta"
    mean_vel = fixed_mean(mon._sum_vel, n)
    if math.sqrt(float(mean_vel @ mean_vel)) >= th.max_speed_m_s:
        return "speed"
    half = n // 2
    if half < 1:
        return "ok"
    mon._move_half(half)
    first_v = fixed_mean(mon._first_v, half)
    second_v = fixed_mean(mon._sum_v - mon._first_v, n - half)
    if angle_between(first_v, second_v) >= STILL_FACTOR * th.max_angle_rad:
        return "still_angle"
    pairs = mon._sum_d.shape[0]
    first_d = mon._first_d
    second_d = int(mon._sum_d.sum()) - first_d
    moved = abs(float(fixed_mean(np.asarray(first_d), half)) / pairs
                - float(fixed_mean(np.asarray(second_d), n - half)) / pairs)
    return "still_delta" if moved >= STILL_DELTA_FACTOR * th.max_delta else "ok"


def replay(run_dir: Path, radius_m: float = 0.3) -> dict[str, Any]:
    """The figures of one run folder (module docstring); ``radius_m`` (m) bounds the passes."""
    mission = load_mission(run_dir / "mission.yaml")
    law = HomingLaw(homing_params(mission))
    mon = ArrivalMonitor(law.params.arrival, mission.arrival.smoothing)
    # The same test with the window kept across ticks outside HOMING (a HOLD of a tick or two
    # when the tracks age out): when it declares sooner, the HOLDs' resets cost that time.
    mon_keep = ArrivalMonitor(law.params.arrival, mission.arrival.smoothing)
    keep_declared: float | None = None
    # And the test without its reported-speed clause: when it declares sooner, the autopilot's
    # velocity estimate (its error, not the motion the bearings see) cost that time.
    mon_nospeed = ArrivalMonitor(dataclasses.replace(law.params.arrival, max_speed_m_s=math.inf),
                                 mission.arrival.smoothing)
    nospeed_declared: float | None = None
    nospeed_window_speed: float | None = None  # its window's mean reported speed then, m/s
    holds = 0
    state_before = "HOMING"
    summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    home = np.asarray(summary["scenario"]["home"], dtype=np.float64)
    with gzip.open(run_dir / "samples.json.gz", "rt", encoding="utf-8") as fh:
        truth = np.asarray(json.load(fh)["truth"], dtype=np.float64)
    rows: list[tuple[float, str, float, float, float]] = []  # t, clause, dist, true speed, rep speed
    t0: float | None = None
    logged_declared: float | None = None
    replay_declared: float | None = None
    with (run_dir / "flight.jsonl").open(encoding="utf-8") as fh:
        for line in fh:
            rec = json.loads(line)
            if (rec.get("kind") == "event" and rec.get("event") == "state" and rec.get("to") == "ARRIVED"
                    and logged_declared is None and t0 is not None):
                logged_declared = float(rec["t"]) - t0
            if rec.get("kind") != "tick":
                continue
            # The tick that declares is logged with the state it led to (ARRIVED).
            declaring = rec.get("state") == "ARRIVED" and state_before == "HOMING"
            if rec.get("state") != "HOMING" and not declaring:
                # An interruption (HOLD, a pilot's WAIT_MODE), not the end of the flight.
                if (t0 is not None and state_before == "HOMING" and logged_declared is None
                        and rec.get("state") not in ("STOPPING", "DONE", "ARRIVED")):
                    holds += 1
                state_before = str(rec.get("state"))
                mon.reset()  # as companion.tick does outside HOMING
                mon_nospeed.reset()
                continue
            state_before = str(rec["state"])
            t = float(rec["t"])
            t0 = t if t0 is None else t0
            tr = rec["tracked"]
            u = np.asarray(tr["bearings"], dtype=np.float64).reshape(-1, 3)
            tracked = TrackedBearings(stamp_s=t, landmark_ids=tuple(tr["ids"]), bearings_ned=u)
            vel = np.asarray(rec["velocity"], dtype=np.float64)
            step = law.step(tracked, vel, aim=False)
            done = mon.update(t, step, vel)
            if mon_keep.update(t, step, vel) and keep_declared is None:
                keep_declared = t - t0
            if mon_nospeed.update(t, step, vel) and nospeed_declared is None:
                nospeed_declared = t - t0
                mean_vel = fixed_mean(mon_nospeed._sum_vel, len(mon_nospeed._t))
                nospeed_window_speed = round(float(np.linalg.norm(mean_vel)), 3)
            clause = failed_clause(mon) if step.field is not None and step.all_visible else "short"
            if done and replay_declared is None:
                replay_declared = t - t0
            tt = truth[:, 0]
            if tt[0] <= t <= tt[-1]:
                row = interp_rows(np.array([t]), tt, truth[:, 1:7])[0]
                dist, speed = float(np.linalg.norm(row[:3] - home)), float(np.linalg.norm(row[3:6]))
            else:
                dist = speed = math.nan
            rows.append((t - t0, clause, dist, speed, float(np.linalg.norm(vel))))
    return {"run": str(run_dir), "arrival_velocity": arrival_velocity(mission),
            "logged_declared_s": logged_declared,
            "replay_declared_s": replay_declared, "declared_without_hold_resets_s": keep_declared,
            "declared_without_speed_clause_s": nospeed_declared,
            "window_reported_speed_then_m_s": nospeed_window_speed,
            "truth_at": {k: truth_at(rows, v) for k, v in (("replay", replay_declared),
                                                           ("window_kept", keep_declared),
                                                           ("without_speed_clause", nospeed_declared))},
            "exits_from_homing_before_declaring": holds, "per_second": per_second(rows),
            "passes": passes(rows, radius_m), "clause_share": clause_share(rows)}


def arrival_velocity(mission: Any) -> str:
    """Which velocity the flight's arrival test read: ``reported`` (the tick log's ``velocity``,
    which the replay reads) or ``inertial`` (``control.velocity_source: bearings_inertial``: the
    filter's, not in the tick log, so the replay's speed clause is not the flight's)."""
    return "inertial" if mission.control.velocity_source == "bearings_inertial" else "reported"


def truth_at(rows: list[tuple[float, str, float, float, float]], t: float | None) -> dict[str, float] | None:
    """The truth's distance from home (m) and speed (m/s) at the tick of time ``t`` (None: none)."""
    for r in rows:
        if t is not None and r[0] == t:
            return {"dist_m": round(r[2], 3), "speed_m_s": round(r[3], 3)}
    return None


def per_second(rows: list[tuple[float, str, float, float, float]]) -> list[dict[str, Any]]:
    """One entry per whole second: the commonest failing clause, mean truth distance and speed,
    mean reported speed."""
    out: list[dict[str, Any]] = []
    if not rows:
        return out
    last = int(rows[-1][0])
    for s in range(last + 1):
        sel = [r for r in rows if s <= r[0] < s + 1]
        if not sel:
            continue
        common = Counter(r[1] for r in sel).most_common(1)[0][0]
        out.append({"s": s, "clause": common,
                    "dist_m": round(float(np.nanmean([r[2] for r in sel])), 3),
                    "true_speed": round(float(np.nanmean([r[3] for r in sel])), 3),
                    "rep_speed": round(float(np.mean([r[4] for r in sel])), 3)})
    return out


def passes(rows: list[tuple[float, str, float, float, float]], radius_m: float) -> list[dict[str, Any]]:
    """Spans of ticks within ``radius_m`` of home (truth): start, length, slowest true speed,
    mean reported speed, and the clause counts over the span."""
    out: list[dict[str, Any]] = []
    span: list[tuple[float, str, float, float, float]] = []
    for r in [*rows, (math.inf, "short", math.inf, 0.0, 0.0)]:
        if r[2] <= radius_m:
            span.append(r)
            continue
        if span:
            out.append({"from_s": round(span[0][0], 1), "len_s": round(span[-1][0] - span[0][0], 2),
                        "min_true_speed": round(min(x[3] for x in span), 3),
                        "mean_true_speed": round(float(np.mean([x[3] for x in span])), 3),
                        "mean_rep_speed": round(float(np.mean([x[4] for x in span])), 3),
                        "clauses": dict(Counter(x[1] for x in span))})
            span = []
    return out


def clause_share(rows: list[tuple[float, str, float, float, float]]) -> dict[str, int]:
    """How many HOMING ticks each clause failed on (``ok``: passed)."""
    c = Counter(r[1] for r in rows)
    return {k: c[k] for k in CLAUSES if c[k]}


def _s(x: float | None) -> str:
    return "never" if x is None else f"{x:.1f} s"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.sitl.declare_wait", description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path, help="run folders (OUT/run-I)")
    p.add_argument("--json", type=Path, default=None, help="write every run's figures here")
    p.add_argument("--radius-m", type=float, default=0.3, help="a pass: truth within this of home")
    p.add_argument("--brief", action="store_true", help="no per-second lines")
    args = p.parse_args(argv)
    results = []
    for run in args.runs:
        r = replay(run, args.radius_m)
        results.append(r)
        print(f"== {run}: declared at {_s(r['logged_declared_s'])} (log), {_s(r['replay_declared_s'])} "
              f"(replay), {_s(r['declared_without_hold_resets_s'])} (replay with the window kept over the "
              f"{r['exits_from_homing_before_declaring']} exits from HOMING before it), "
              f"{_s(r['declared_without_speed_clause_s'])} (replay without the reported-speed clause); "
              f"ticks by clause "
              f"{r['clause_share']}")
        if r["arrival_velocity"] == "inertial":
            print("  the flight's arrival test read the inertial velocity (not in the tick log); the "
                  "replay's speed clause reads the reported one, so only the replay without it is "
                  "the flight's test")
        print(f"  truth at those declarations: {r['truth_at']}")
        if not args.brief:
            for s in r["per_second"]:
                print(f"  {s['s']:3d} s  {s['clause']:<11}  dist {s['dist_m']:.3f} m  true "
                      f"{s['true_speed']:.3f} m/s  reported {s['rep_speed']:.3f} m/s")
        for ps in r["passes"]:
            print(f"  inside radius from {ps['from_s']} s for {ps['len_s']} s: true speed min "
                  f"{ps['min_true_speed']} mean {ps['mean_true_speed']}, reported mean "
                  f"{ps['mean_rep_speed']}, {ps['clauses']}")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
