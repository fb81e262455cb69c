"""The attitude ``sigma_deg`` a ``--mount servo`` series calls for, from its recorded frames.

``python -m bench.sitl.attitude_sigma OUT/run-1 [OUT/run-2 ...] [--sigma 2 --sigma 0.6]
[--phase all|before|homing|after]`` reads each run's ``samples.json.gz`` (``servo_frames``,
:mod:`bench.sitl.servo_record`) and prints, per run and pooled, over the frames of ``--phase``
(``all``, the default: every frame the detector got, the hover before homing included;
``homing``: the first HOMING status to the declaration, or the last status; ``before`` and
``after`` it):

- ``rotation``: the angle between the true camera and the one ArduCopter's report implies;
- ``bearing``: the bearing-direction errors that attitude causes, one per landmark in the true
  camera's cone and frame (:func:`bench.sitl.servo_record.bearing_errors_deg`), and its
  ``ekf`` share (the EKF's attitude error alone: the report's servo angles taken as true);
- ``sigma_deg``: the smallest per-axis sigma with 80 % of the bearing errors within 2 sigma
  (:func:`bench.sitl.servo_record.sigma_for`), and for each ``--sigma`` the share of them
  within 1 and 2 sigma;
- ``flown``: the bearings the companion flew on (its flight log's ``measured``, on the HOMING
  ticks a new frame triggered) against the truth at the tick (:mod:`bench.sitl.bearing_error`:
  the whole chain, vision and the frame's age times the motion included), over all those ticks
  and the ticks truly still (< 0.1 m/s): the share within 2 of the published sigma
  (``measured_sigma``), and within 2 ``--sigma``.
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from bench.sitl.bearing_error import bearing_errors_deg as flown_errors_deg
from bench.sitl.servo_record import bearing_errors_deg, rotation_of, sigma_for, stats_deg
from companion.core.types import FloatArray


def homing_window(status: list[dict[str, Any]]) -> tuple[float, float] | None:
    """(first HOMING status, the first declared or ARRIVED status or else the last) in UNIX s."""
    t0 = next((float(s["t"]) for s in status if s["state"] == "HOMING"), None)
    if t0 is None:
        return None
    t1 = next((float(s["t"]) for s in status
               if float(s["t"]) >= t0 and (s.get("declared") or s["state"] == "ARRIVED")),
              float(status[-1]["t"]))
    return t0, t1


def frame_errors(rows: list[dict[str, Any]]) -> dict[str, FloatArray]:
    """The rotation errors (one a frame), the bearing errors and their EKF share (one a
    landmark in view), deg."""
    rot, bear, ekf = [], [], []
    for r in rows:
        r_true, r_rep = rotation_of(r["q_cam_true"]), rotation_of(r["q_cam_reported"])
        b = np.asarray(r["bearings_ned"], dtype=np.float64).reshape(-1, 3)
        rot.append(float(r["rotation_err_deg"]))
        bear.extend(bearing_errors_deg(r_true, r_rep, b).tolist())
        if r.get("q_body_true") is not None:
            turn = rotation_of(r["q_body_ekf"]) @ rotation_of(r["q_body_true"]).T
            ekf.extend(bearing_errors_deg(r_true, turn @ r_true, b).tolist())
    return {"rotation": np.asarray(rot), "bearing": np.asarray(bear), "ekf": np.asarray(ekf)}


def figures(err: dict[str, FloatArray], sigmas: list[float]) -> dict[str, Any]:
    """The printed figures of one run or the pool (module docstring)."""
    b = err["bearing"]
    out: dict[str, Any] = {"frames": int(err["rotation"].size),
                           "rotation_deg": stats_deg(err["rotation"]),
                           "bearing_deg": stats_deg(b), "ekf_bearing_deg": stats_deg(err["ekf"]),
                           "sigma_deg_80pct_within_2sigma": round(sigma_for(b), 3) if b.size else None}
    for s in sigmas:
        out[f"within_sigma_{s:g}"] = ({"1": round(float(np.mean(b <= s)), 3),
                                       "2": round(float(np.mean(b <= 2 * s)), 3)} if b.size else None)
    return out


def load_rows(run_dir: Path, phase: str = "all") -> list[dict[str, Any]]:
    """The servo frames of ``phase`` (module docstring) of a run folder ([] when none)."""
    with gzip.open(run_dir / "samples.json.gz", "rt", encoding="utf-8") as fh:
        data = json.load(fh)
    rows: list[dict[str, Any]] = data.get("servo_frames", [])
    if phase == "all":
        return rows
    window = homing_window(data.get("status", []))
    if window is None:
        return []
    t0, t1 = window

    def keep(t: float) -> bool:
        return t < t0 if phase == "before" else t > t1 if phase == "after" else t0 <= t <= t1

    return [r for r in rows if keep(float(r["t"]))]


def flown(run_dir: Path, sigmas: list[float]) -> dict[str, Any]:
    """The ``flown`` figures of the module docstring for one run folder."""
    summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    with gzip.open(run_dir / "samples.json.gz", "rt", encoding="utf-8") as fh:
        truth = np.asarray(json.load(fh)["truth"], dtype=np.float64)
    errs, speeds, sig = [], [], []
    with (run_dir / "flight.jsonl").open(encoding="utf-8") as fh:
        for line in fh:
            rec = json.loads(line)
            if (rec.get("kind") != "tick" or not rec.get("measured") or not rec.get("frame")
                    or rec.get("state") != "HOMING"):  # a frame's bearings once, at its tick
                continue
            for lid, b in rec["measured"].items():
                e, v = flown_errors_deg([(float(rec["t"]), {lid: b})], truth,
                                        summary["scenario"]["landmarks"])
                if e.size:
                    errs.append(float(e[0]))
                    speeds.append(float(v[0]))
                    sig.append(float(np.degrees((rec.get("measured_sigma") or {}).get(lid, np.nan))))
    e_all, v_all, s_all = np.asarray(errs), np.asarray(speeds), np.asarray(sig)
    out: dict[str, Any] = {}
    for name, m in (("all", np.ones(e_all.size, dtype=bool)), ("still", v_all < 0.1)):
        e, s = e_all[m], s_all[m]
        out[name] = {**stats_deg(e), "within_2_published": round(float(np.mean(e <= 2 * s)), 3)
                     if e.size else None, "published_sigma_p50": round(float(np.median(s)), 4)
                     if e.size else None,
                     **{f"within_2x{x:g}": round(float(np.mean(e <= 2 * x)), 3) if e.size else None
                        for x in sigmas}}
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench.sitl.attitude_sigma",
                                description=__doc__.split("\n\n")[0] if __doc__ else None)
    p.add_argument("runs", nargs="+", type=Path, help="run folders (OUT/run-I)")
    p.add_argument("--sigma", type=float, action="append", default=[],
                   help="a sigma_deg whose coverage to print (repeat)")
    p.add_argument("--phase", choices=("all", "before", "homing", "after"), default="all",
                   help="which frames (module docstring)")
    p.add_argument("--flown", action="store_true",
                   help="also the flown bearings against the truth (module docstring)")
    args = p.parse_args(argv)
    pooled: dict[str, list[FloatArray]] = {"rotation": [], "bearing": [], "ekf": []}
    for run in args.runs:
        err = frame_errors(load_rows(run, args.phase))
        for k, v in err.items():
            pooled[k].append(v)
        out = {"run": str(run), **figures(err, args.sigma)}
        if args.flown:
            out["flown"] = flown(run, args.sigma)
        print(json.dumps(out))
    if len(args.runs) > 1:
        pool = {k: np.concatenate(v) if v else np.zeros(0) for k, v in pooled.items()}
        print(json.dumps({"run": "pooled", **figures(pool, args.sigma)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
