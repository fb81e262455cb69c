"""What a run writes: the printed summary, the summary JSON and the raw streams' file."""

from __future__ import annotations

import gzip
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bench.sitl.launch import FLAVOURS
from bench.sitl.measure import STILL_MIN_S, STILL_TRUE_SPEED_M_S

if TYPE_CHECKING:
    from bench.sitl.flight import RunRecord


def print_summary(s: dict[str, Any], why: list[str]) -> None:
    """The summary lines on stdout: the verdict, then the measures of :func:`measure.measure`."""
    name = FLAVOURS[s["autopilot"]]["name"]
    print(f"\n=== {name}: {'SUCCESS' if not why else 'NOT DONE: ' + '; '.join(why)}")
    m = s.get("metrics")
    if m is None:
        print("  no homing phase; see the log above")
    else:
        print(f"  truth: {'ARRIVED' if m['arrived'] else 'did not arrive'}"
              + (f" at {m['time_to_arrival_s']} s" if m["time_to_arrival_s"] is not None else "")
              + f"; rest within 0.3 m at {s['time_to_rest_0p3m_s']} s, within 0.5 m at "
              f"{s['time_to_rest_0p5m_s']} s; final error {m['final_error_m']} m after "
              f"{s['homing_duration_s']} s ({s['end_reason']})")
        declared = (f"declared at {s['declared_time_s']} s, {s['error_at_declaration_m']} m from home"
                    if s["declared"] else "no arrival declared")
        ho = s["handover"]
        hand = (f"hand-over to {ho['mode']} {ho['after_arrived_s']} s after ARRIVED"
                if ho.get("mode") else "no hand-over seen")
        print(f"  companion: {declared}; {hand} (expected {ho.get('expected')})")
        print(f"  path {m['path_length_m']} m for {m['straight_line_m']} m straight; max speed "
              f"{m['max_speed_mps']} m/s; max |accel cmd| {m['max_accel_cmd_mps2']} m/s2; setpoints "
              f"{m['setpoints_sent']}; FOV violations {m['fov_violations']}, min margin "
              f"{m['min_fov_margin_deg']} deg; bearings rejected {m['bearing_msgs_rejected']}")
        if "last_30s" in s:
            l30 = s["last_30s"]
            print(f"  last {l30['window_s']} s: mean error {l30['mean_error_m']} m (max "
                  f"{l30['max_error_m']}), drift {l30['drift_m']} m, mean true speed "
                  f"{l30['mean_true_speed_mps']} m/s")
        tail = s.get("flight_log_tail")
        if tail:
            print(f"  last {tail['window_s']} s of HOMING (flight log): angle to home "
                  f"{tail['angle_to_home_deg_mean']} deg, delta_min {tail['delta_min_mean']}, "
                  f"|accel cmd| {tail['accel_cmd_mean_mps2']} m/s2, reported speed "
                  f"{tail['reported_speed_mean_mps']} m/s")
    for key, label in (("velocity_bias_hover", "hover before homing"), ("velocity_bias_homing", "homing")):
        vb = s.get(key)
        if not vb:
            continue
        if vb.get("samples"):
            print(f"  reported-velocity bias while truly still ({label}, {vb['still_s']} s): "
                  f"{vb['mean_error_ned_m_s']} m/s NED, horizontal {vb['horizontal_bias_m_s']} m/s "
                  f"(std {vb['std_error_ned_m_s']}; mean reported {vb['mean_reported_ned_m_s']})")
        else:
            print(f"  reported-velocity bias ({label}): never truly still (true speed < "
                  f"{STILL_TRUE_SPEED_M_S} m/s for {STILL_MIN_S} s); reported minus true over all "
                  f"{vb.get('all_samples', 0)} samples: mean {vb.get('all_mean_error_ned_m_s')} std "
                  f"{vb.get('all_std_error_ned_m_s')} m/s")
    stalls = s.get("sitl_stalls", {}).get("truth")
    if stalls and stalls["count"]:
        print(f"  WARNING: the truth stream paused {stalls['count']} times during homing (gaps > 0.25 s, "
              f"longest {stalls['max_s']} s, {stalls['total_s']} s in all: a starved SITL or script; load "
              f"average "
              f"{s.get('load_average')}); the companion left HOMING for: {s.get('homing_interruptions')}")
    elif s.get("homing_interruptions"):
        print(f"  the companion left HOMING for: {s['homing_interruptions']}")
    comp = s["companion"]
    print(f"  companion exit status {comp['exit_status']}, traceback on stderr: "
          f"{'yes' if comp['traceback'] else 'no'}, CPU while homing "
          f"{comp.get('cpu_percent_homing')} % of a core; truth {s.get('truth_rate_hz')} Hz, "
          f"LOCAL_POSITION_NED {s.get('local_position_rate_hz')} Hz; this script "
          f"{s.get('script_cpu_percent')} % of a core")
    print("  modes: " + ", ".join(f"{x['mode']}{'' if x['armed'] else ' (disarmed)'}@{x['t_s']}"
                                  for x in s["modes"]))
    print("  companion states: " + ", ".join(f"{x['state']}@{x['t_s']}" for x in s["companion_states"]))


def write_json(path: Path, summary: dict[str, Any]) -> None:
    """The summary as indented JSON (numpy values as plain numbers and lists)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(summary, indent=2, default=_plain) + "\n", encoding="utf-8")


def _plain(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def save_samples(run: RunRecord, path: Path) -> None:
    """The raw streams (truth NED, LOCAL_POSITION_NED, statuses, modes) for later analysis."""
    if run.truth.projection is None or run.link is None:
        return
    t, pos, vel = run.truth.arrays()
    data: dict[str, Any] = {"columns": {"truth": "t_unix, x, y, z, vx, vy, vz (NED about the origin)",
                        "local_position_ned": "t_unix received, x, y, z, vx, vy, vz"},
            "truth": np.column_stack([t, pos, vel]).round(4).tolist(),
            "local_position_ned": run.link.lpn_arrays().round(4).tolist(),
            "status": [{"t": tt, "state": s.state, "angle_to_home_deg": s.angle_to_home_deg,
                        "delta_min": s.delta_min, "accel_cmd": list(s.accel_cmd_ned_m_s2),
                        "declared": bool(s.extra.get("declared"))}
                       for tt, s in run.statuses.snapshot()],
            "modes": [list(x) for x in run.link_modes()],
            "origin": run.truth.projection.describe() if run.truth.projection else None}
    if run.servo is not None:  # --mount servo: every frame's true and reported camera
        data["columns"]["servo_frames"] = ("bench.sitl.servo_record: t_unix, R_ned_cam true and "
                                           "reported, truth and EKF attitude, servo angles")
        data["servo_frames"] = run.servo.frames.snapshot()
    with gzip.open(path, "wt", encoding="utf-8") as fh:
        json.dump(data, fh, separators=(",", ":"))
