"""What a run measured: the metrics of docs/interfaces.md and the SITL measures, from the truth.

Time 0 is when the companion first reports HOMING. The metrics are computed as ``homing demo``
computes them (:class:`sim.lockstep.metrics.EpisodeRecorder`); beside them: the time to rest
within 0.3 m and 0.5 m (the recorder's arrival test with that radius), the declaration and its
error, the hand-over (the first mode the autopilot reached after ARRIVED, and when), the
reported-velocity bias while the vehicle was truly still (LOCAL_POSITION_NED velocity minus the
truth interpolated to its receive time, over the stretches of >= 1 s where the true speed
stayed under 0.1 m/s), the companion's exit status and whether its stderr holds a traceback,
the last seconds of HOMING from its flight log, the pauses of the truth stream (a loaded
machine starves the SITL) and why the companion left HOMING. docs/sitl.md section 4 lists the
keys.
"""

from __future__ import annotations

import contextlib
import json
import signal
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bench.sitl.errors import SetupError
from bench.sitl.truth import interp_rows
from companion.protocol.bearing_codec import StatusMessage
from companion.protocol.mavlink_events import intent_mode
from sim.demo import companion_failure
from sim.lockstep.metrics import EpisodeRecorder

if TYPE_CHECKING:
    from bench.sitl.flight import RunRecord

STILL_TRUE_SPEED_M_S = 0.1
STILL_MIN_S = 1.0


def time_to_rest(t: np.ndarray, pos: np.ndarray, vel: np.ndarray, home: np.ndarray,
                 radius_m: float) -> float | None:
    """When the first stretch of >= 1 s within ``radius_m`` at speed < 0.2 m/s began (the
    arrival test of :class:`~sim.lockstep.metrics.EpisodeRecorder`, with ``radius_m``)."""
    rec = EpisodeRecorder(home, radius_m, keep_trace=False)
    for ti, pi, vi in zip(t, pos, vel, strict=True):
        rec.sample(float(ti), pi, vi, None)
        if rec.arrived:
            break
    return rec.arrival_time_s


def still_mask(t: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Samples inside stretches of >= STILL_MIN_S where the true speed stays under 0.1 m/s."""
    mask = np.zeros(len(t), dtype=bool)
    start = None
    for i, slow in enumerate(np.append(speed < STILL_TRUE_SPEED_M_S, False)):
        if slow and start is None:
            start = i
        elif not slow and start is not None:
            if t[i - 1] - t[start] >= STILL_MIN_S:
                mask[start:i] = True
            start = None
    return mask


def velocity_bias(lpn: np.ndarray, t: np.ndarray, vel: np.ndarray, t_from: float,
                  t_to: float) -> dict[str, Any]:
    """Reported (LOCAL_POSITION_NED) minus true velocity while truly still, in [t_from, t_to]."""
    rows = lpn[(lpn[:, 0] >= max(t_from, t[0])) & (lpn[:, 0] <= min(t_to, t[-1]))]
    if len(rows) < 2:
        return {"still_s": 0.0, "samples": 0}
    true_v = interp_rows(rows[:, 0], t, vel)
    mask = still_mask(rows[:, 0], np.linalg.norm(true_v, axis=1))
    err_all = rows[:, 4:7] - true_v
    out: dict[str, Any] = {
        "all_mean_error_ned_m_s": np.round(err_all.mean(axis=0), 4).tolist(),
        "all_std_error_ned_m_s": np.round(err_all.std(axis=0), 4).tolist(),
        "all_samples": len(rows),
    }
    if mask.sum() < 2:
        return {**out, "still_s": 0.0, "samples": 0}
    err = err_all[mask]
    rep = rows[mask, 4:7]
    dt = np.diff(rows[:, 0])
    still_s = float(np.sum(dt[mask[:-1] & mask[1:]]))
    mean = err.mean(axis=0)
    return {**out, "still_s": round(still_s, 1), "samples": int(mask.sum()),
            "mean_error_ned_m_s": np.round(mean, 4).tolist(),
            "horizontal_bias_m_s": round(float(np.hypot(mean[0], mean[1])), 4),
            "bias_norm_m_s": round(float(np.linalg.norm(mean)), 4),
            "std_error_ned_m_s": np.round(err.std(axis=0), 4).tolist(),
            "mean_reported_ned_m_s": np.round(rep.mean(axis=0), 4).tolist(),
            "mean_true_speed_m_s": round(float(np.linalg.norm(true_v[mask], axis=1).mean()), 4)}


def stream_gaps(t: np.ndarray, t_from: float, t_to: float, gap_s: float = 0.25) -> dict[str, Any]:
    """Gaps longer than ``gap_s`` in a sample stream within [t_from, t_to]: a stalled SITL (the
    truth and LOCAL_POSITION_NED stop together; seen at load averages of 8 on 2 cores)."""
    sel = t[(t >= t_from) & (t <= t_to)]
    if len(sel) < 2:
        return {"count": 0, "max_s": 0.0, "total_s": 0.0}
    g = np.diff(sel)
    big = g[g > gap_s]
    return {"count": len(big), "max_s": round(float(big.max()), 2) if len(big) else 0.0,
            "total_s": round(float(big.sum()), 2)}


def flight_log_events(path: Path) -> list[dict[str, Any]]:
    """The event lines of the companion's flight log."""
    out: list[dict[str, Any]] = []
    with contextlib.suppress(OSError), path.open(encoding="utf-8") as fh:
        for line in fh:
            if '"kind":"event"' in line:
                with contextlib.suppress(ValueError):
                    out.append(json.loads(line))
    return out


def interruptions(events: list[dict[str, Any]], t_from: float, t_to: float) -> dict[str, int]:
    """Why the companion left HOMING (to HOLD or WAIT_LINK) in [t_from, t_to], counted by reason."""
    counts: dict[str, int] = {}
    for e in events:
        if (e.get("event") == "state" and e.get("from") == "HOMING" and e.get("to") in ("HOLD", "WAIT_LINK",
                                                                                       "WAIT_MODE")
                and t_from <= float(e.get("t", 0.0)) <= t_to):
            counts[str(e.get("reason"))] = counts.get(str(e.get("reason")), 0) + 1
    return counts


def flight_log_tail(path: Path, t_end: float, window_s: float) -> dict[str, Any] | None:
    """The last ``window_s`` of HOMING ticks before ``t_end`` (UNIX s) in the companion's log."""
    rows: list[dict[str, Any]] = []
    try:
        with path.open(encoding="utf-8") as fh:
            for line in fh:
                if '"kind":"tick"' not in line or '"state":"HOMING"' not in line:
                    continue
                with contextlib.suppress(ValueError):
                    rows.append(json.loads(line))
    except OSError:
        return None
    rows = [r for r in rows if r.get("t") is not None and r["t"] <= t_end]
    if not rows:
        return None
    last = rows[-1]["t"]
    rows = [r for r in rows if r["t"] >= last - window_s]

    def mean(key: str, fn: Callable[[Any], float] = float) -> float | None:
        vals = [fn(r[key]) for r in rows if r.get(key) is not None]
        return round(float(np.mean(vals)), 5) if vals else None

    def norm(v: Any) -> float:
        return float(np.linalg.norm(np.asarray(v, dtype=np.float64)))

    return {"window_s": round(last - rows[0]["t"], 1), "ticks": len(rows),
            "angle_to_home_deg_mean": mean("angle_to_home_deg"),
            "delta_min_mean": mean("delta_min"), "delta_range_mean": mean("delta_range"),
            "g_t_mean": mean("g_t"), "accel_cmd_mean_mps2": mean("accel_cmd", norm),
            "reported_speed_mean_mps": mean("velocity", norm)}


def measure(run: RunRecord) -> tuple[dict[str, Any], EpisodeRecorder | None]:
    """The summary dict (the docs/interfaces.md metrics plus the SITL measures)."""
    args, world, link, pilot = run.args, run.world, run.link, run.pilot
    statuses = run.statuses.snapshot()
    t0 = next((t for t, s in statuses if s.state == "HOMING"), None)
    out: dict[str, Any] = {"autopilot": args.autopilot, "reached_homing": t0 is not None}
    if link is None or pilot is None:
        return out, None
    modes = run.link_modes()
    ref = t0 if t0 is not None else (run.fly_started_s or 0.0)
    out["modes"] = [{"t_s": round(t - ref, 2), "mode": m, "armed": a} for t, m, a in modes]
    states: list[dict[str, Any]] = []
    for t, s in statuses:
        if not states or states[-1]["state"] != s.state:
            states.append({"t_s": round(t - ref, 2), "state": s.state})
    out["companion_states"] = states
    out["pilot"] = [{"t_s": round(t - ref, 2), "what": w} for t, w in pilot.timeline]
    # The bench ends a companion still flying with SIGINT (bench.sitl.companion): its 130 then
    # is homing fly's answer to that signal, not a failure.
    failure = (companion_failure(run.companion_exit, run.companion.stderr_path,
                                 stopped_by=signal.SIGINT)
               if run.companion is not None else "not started")
    stderr_text = ""
    if run.companion is not None:
        with contextlib.suppress(OSError):
            stderr_text = run.companion.stderr_path.read_text(errors="replace")
    out["companion"] = {"exit_status": run.companion_exit, "failure": failure,
                        "traceback": "Traceback (most recent call last)" in stderr_text,
                        "cpu_percent_homing": (run.companion.cpu_percent(
                            run.statuses.first(lambda s: s.state == "HOMING"))
                            if run.companion is not None else None)}
    try:
        tq, pos, vel = run.truth.arrays()
    except SetupError:
        return out, None
    out["truth_rate_hz"] = round(len(tq) / max(1e-9, tq[-1] - tq[0]), 1) if len(tq) > 1 else None
    lpn = link.lpn_arrays()
    out["local_position_rate_hz"] = (round(len(lpn) / max(1e-9, lpn[-1, 0] - lpn[0, 0]), 1)
                                     if len(lpn) > 1 else None)
    end = run.homing_end_s or time.time()
    if run.hover_from_s is not None:
        out["velocity_bias_hover"] = velocity_bias(lpn, tq, vel, run.hover_from_s,
                                                   run.fly_started_s or end)
    if t0 is None:
        return out, None
    out["velocity_bias_homing"] = velocity_bias(lpn, tq, vel, t0, end)
    rec = EpisodeRecorder(world.home_m, world.file.arrival_radius_m, keep_trace=True)
    sel = (tq >= t0) & (tq <= end)
    ts, ps, vs = tq[sel], pos[sel], vel[sel]
    k = 0
    current: StatusMessage | None = None
    for ti, pi, vi in zip(ts, ps, vs, strict=True):
        while k < len(statuses) and statuses[k][0] <= ti:
            current = statuses[k][1]
            k += 1
        sending = current is not None and current.state in ("HOMING", "HOLD", "ARRIVED")
        accel = np.asarray(current.accel_cmd_ned_m_s2) if sending and current is not None else None
        rec.sample(float(ti - t0), pi, vi, accel)
    declared_t = next((tt for tt, s in statuses if s.extra.get("declared") or s.state == "ARRIVED"),
                      None)
    if declared_t is not None and len(tq) > 1:
        rec.declare(declared_t - t0, interp_rows(np.array([declared_t]), tq, pos)[0])
    last = statuses[-1][1]
    rec.setpoints_sent = int(last.extra.get("setpoints_sent", 0))
    rec.bearing_msgs_rejected = int(last.extra.get("bearing_msgs_rejected", 0))
    if run.camera is not None:
        for fr in run.camera.frame_records():
            if t0 <= fr.t_s <= end:
                rec.frame(fr.t_s - t0, fr.fov_margin_deg, fr.violation)
    metrics = rec.finish()
    out["metrics"] = metrics
    out["homing_duration_s"] = round(end - t0, 1)
    out["end_reason"] = run.end_reason
    out["time_to_rest_0p3m_s"] = _r(time_to_rest(ts - t0, ps, vs, world.home_m, 0.3))
    out["time_to_rest_0p5m_s"] = _r(time_to_rest(ts - t0, ps, vs, world.home_m, 0.5))
    out["declared"] = declared_t is not None
    out["declared_time_s"] = _r(declared_t - t0 if declared_t is not None else None)
    out["error_at_declaration_m"] = metrics["error_at_declaration_m"]
    out["speed_at_declaration_m_s"] = (
        round(float(np.linalg.norm(interp_rows(np.array([declared_t]), tq, vel)[0])), 3)
        if declared_t is not None and len(tq) > 1 else None)
    out["declared_after_start_s"] = _r(declared_t - run.fly_started_s
                                       if declared_t is not None and run.fly_started_s else None)
    out["start_truth_m"] = np.round(ps[0], 3).tolist() if len(ps) else None
    out["final_truth_m"] = np.round(ps[-1], 3).tolist() if len(ps) else None
    tail = max(0.0, (ts[-1] - ts[0]) - 30.0) if len(ts) else 0.0
    last30 = ts - ts[0] >= tail if len(ts) else np.zeros(0, dtype=bool)
    if last30.any():
        d = np.linalg.norm(ps[last30] - world.home_m, axis=1)
        out["last_30s"] = {"window_s": round(float(ts[last30][-1] - ts[last30][0]), 1),
                           "mean_error_m": round(float(d.mean()), 3),
                           "max_error_m": round(float(d.max()), 3),
                           "drift_m": round(float(np.linalg.norm(ps[last30][-1] - ps[last30][0])), 3),
                           "mean_true_speed_mps": round(float(np.linalg.norm(vs[last30], axis=1).mean()), 3)}
    control = pilot.control_mode
    handover: dict[str, Any] = {"expected": None, "mode": None, "t_s": None, "after_arrived_s": None}
    then = args.mission_in_force.arrival.then
    if then in ("hold", "land"):
        handover["expected"] = intent_mode(args.autopilot, then)
    if declared_t is not None:
        after = [(tm, m) for tm, m, _ in modes if tm >= declared_t and m != control]
        if after:
            handover.update(mode=after[0][1], t_s=_r(after[0][0] - t0),
                            after_arrived_s=_r(after[0][0] - declared_t))
            tsel = (tq >= after[0][0]) & (tq <= after[0][0] + args.handover_wait_s)
            if tsel.sum() > 1:
                handover["drift_after_m"] = round(float(np.linalg.norm(pos[tsel][-1] - pos[tsel][0])), 3)
                handover["watched_s"] = round(float(tq[tsel][-1] - tq[tsel][0]), 1)
    out["handover"] = handover
    out["sitl_stalls"] = {"truth": stream_gaps(tq, t0, end),
                          "local_position_ned": stream_gaps(lpn[:, 0], t0, end)}
    events = flight_log_events(Path(run.files["flight_log"]))
    out["homing_interruptions"] = interruptions(events, t0, end)
    out["load_average"] = run.load_average
    out["script_cpu_percent"] = run.cpu_percent
    out["flight_log_tail"] = flight_log_tail(Path(run.files["flight_log"]),
                                             declared_t if declared_t is not None else end, 20.0)
    out["status_extra"] = dict(last.extra)
    if run.camera is not None:
        out["camera"] = {"frames": len(run.camera.frame_records()), "published": run.camera.published,
                         "stale": run.camera.stale, "put_errors": run.camera.errors}
    return out, rec


def _r(x: float | None, digits: int = 2) -> float | None:
    return None if x is None else round(float(x), digits)


def verdict(summary: dict[str, Any], radius_m: float) -> list[str]:
    """Why the run is not a success (empty: declared within the radius, handed over, clean exit)."""
    why = []
    if not summary.get("reached_homing"):
        why.append("the companion never reached HOMING")
    if not summary.get("declared"):
        why.append("no arrival declared")
    elif (summary.get("error_at_declaration_m") or 0.0) > radius_m:
        why.append(f"declared {summary['error_at_declaration_m']} m from home (radius {radius_m} m)")
    ho = summary.get("handover", {})
    if summary.get("declared") and ho.get("expected") and ho.get("mode") != ho.get("expected"):
        why.append(f"hand-over reached {ho.get('mode')}, expected {ho.get('expected')}")
    comp = summary.get("companion", {})
    if comp.get("failure"):
        why.append(f"companion failed: {comp['failure']}")
    return why
