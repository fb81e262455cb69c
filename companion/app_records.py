"""The records the companion loop (:class:`companion.app.Companion`) writes to the flight log
(companion.logs): the header, one per control tick, and the safety filter's part of a tick
and of the status. Pure: every value is passed in; nothing here reads a clock or sends."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from companion.config import Mission
from companion.core.homing import HomingStep
from companion.core.safety import SafetyStep
from companion.core.supervisor import Action, Decision
from companion.core.types import BearingFrame, FloatArray, TrackedBearings


def safety_status(ss: SafetyStep | None, ticks_active: int) -> dict[str, object]:
    """The safety filter's last step ``ss`` (None when it is off or has not run: empty) for the
    status and the log: whether it changed the command, by how much (m/s^2), the barrier and
    the worst margin (deg), and the ticks it was active."""
    if ss is None:
        return {}
    return {"safety": {
        "active": ss.active, "infeasible": ss.infeasible,
        "correction_m_s2": round(ss.correction_m_s2, 4),
        "barrier_deg": None if ss.barrier_deg is None else round(ss.barrier_deg, 3),
        "margin_deg": None if ss.margin_deg is None else round(ss.margin_deg, 3),
        "worst": ss.worst, "ticks_active": ticks_active}}


def header_record(mission: Mission, t: float) -> dict[str, object]:
    """The flight log's header: the mission's landmarks and home bearings (NED unit vectors),
    FOV (deg), control rate (Hz), file, autopilot and setpoint kind; ``t`` UNIX seconds."""
    m = mission
    return {"t": t, "landmark_ids": list(m.landmark_ids),
            "home_bearings": m.home_bearings,
            "fov_deg": math.degrees(m.fov_rad), "rate_hz": m.control.rate_hz,
            "mission": str(m.source), "autopilot": m.mavlink.autopilot,
            "setpoint": m.mavlink.setpoint}


def tick_record(unix: float, hs: HomingStep, d: Decision, velocity: FloatArray,
                new_frame: bool, took_ms: float, *, last_accel: FloatArray,
                safety: dict[str, object], frame: BearingFrame | None,
                tracked: TrackedBearings | None, nominal: FloatArray | None,
                axis: FloatArray | None, velocity_setpoint: FloatArray | None,
                gimbal: tuple[float, float] | None, window: Sequence[float],
                arrival_velocity: FloatArray | None, tick_speed: float | None,
                velocity_sigma: float | None) -> dict[str, object]:
    """One control tick's record: ``unix`` (UNIX s), the law's step ``hs`` and the supervisor's
    decision ``d``, the reported ``velocity`` (NED m/s), the last command ``last_accel`` (NED
    m/s^2), the frame folded in this tick (if any), the tracker's bearings and the law's
    nominal acceleration, the gimbal's axis and command (rad), the velocity setpoint (NED
    m/s, velocity mode), the arrival test's held ``window`` (its sample times, UNIX s) and
    what the test read this tick (:func:`arrival_inputs`)."""
    fv = hs.field
    return {
        "t": unix, "state": d.state.value, "action": d.action.value,
        "visible": list(hs.visible_ids), "velocity": velocity,
        "accel_cmd": last_accel if d.action is not Action.SILENT else None,
        "v": fv.v if fv else None, "v_star": fv.v_star if fv else None,
        "delta_min": fv.delta_min if fv else None,
        "delta_range": fv.delta_range if fv else None, "s": fv.s if fv else None,
        "g_t": fv.g_t if fv else None, "f": fv.f if fv else None,
        "angle_to_home_deg": math.degrees(fv.angle_to_home_rad) if fv else None,
        "fov_margin_deg": hs.fov_margin_deg, "frame": new_frame, "loop_ms": took_ms,
        **safety,
        "measured": {x.landmark_id: x.bearing_ned for x in frame.detections} if frame else None,
        "measured_sigma": ({x.landmark_id: x.sigma_rad for x in frame.detections}
                           if frame else None),
        "tracked": {"ids": list(tracked.landmark_ids), "bearings": tracked.bearings_ned,
                    "rate_sigma": tracked.rate_sigma} if tracked is not None else None,
        "axis": axis, "accel_nominal": nominal, "accel_filtered": hs.accel_ned_m_s2,
        "velocity_setpoint": velocity_setpoint,
        **({"gimbal": list(gimbal)} if gimbal is not None else {}),
        "arrival": {"condition": hs.arrival_condition,
                    "max_abs_delta": float(np.abs(fv.deltas).max()) if fv else None,
                    "window_s": unix - window[0] if window else 0.0,
                    **arrival_inputs(arrival_velocity, tick_speed, velocity_sigma)}}


def arrival_inputs(velocity: FloatArray | None, tick_speed: float | None,
                   velocity_sigma: float | None) -> dict[str, object]:
    """What the arrival test read at a tick, for its log record: the ``velocity`` it was given
    (NED m/s; None: the test was not fed, and every value is None or false), its norm
    ``speed``, the every-tick clause's ``tick_speed`` (m/s) and the inertial filter's
    ``velocity_sigma`` (m/s; None where it does not run).

    JSON has no infinity: an infinite ``tick_speed`` (the inertial filter configured but fallen
    back on the report, a tick no window passes) is written null with ``fallback`` true;
    ``fallback`` is false everywhere else, so a null ``tick_speed`` with it false means none
    was given (no inertial filter: the clause tests ``speed`` with ``arrival.every_tick``)."""
    if velocity is None:
        return {"velocity": None, "speed": None, "tick_speed": None, "fallback": False,
                "velocity_sigma": None}
    fallback = tick_speed is not None and math.isinf(tick_speed)
    return {"velocity": velocity, "speed": math.sqrt(float(velocity @ velocity)),
            "tick_speed": None if tick_speed is None or fallback else tick_speed,
            "fallback": fallback, "velocity_sigma": velocity_sigma}
