"""The mock autopilot's guidance: setpoint rules and the controllers that turn targets into
an acceleration command for :func:`sim.lockstep.vehicle.step`. Pure: time is passed in.

Setpoint rules follow ArduCopter ``GCS_MAVLink_Copter.cpp``
``handle_message_set_position_target_local_ned``:

- frames MAV_FRAME_LOCAL_NED 1, LOCAL_OFFSET_NED 7, BODY_NED 8, BODY_OFFSET_NED 9;
  any other frame stops the vehicle (``mode_guided.init(true)``);
- ``pos_ignore = type_mask & 0b111`` and the like: any bit of a triplet ignores
  the whole triplet; a FORCE bit (512) with the acceleration used stops;
- body frames are rotated by the heading only (``rotate_body_frame_to_NE``);
  offset and body frames add the current position to a position target;
- pos+vel, vel (+accel feed-forward), accel-only and pos-only are taken; every
  other combination stops.

Controllers (NED, m, m/s, m/s^2): acceleration targets pass through; velocity
targets use a P loop (``VEL_P`` 1/s, like PSC_VELXY_P); position targets a
speed-limited P loop (``POS_P`` 1/s, like PSC_POSXY_P) on top of it. A stop
("hold") brakes to zero velocity, then holds the point where it stopped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from companion.core.control import wrap_angle
from companion.core.types import FloatArray
from companion.protocol.mavlink_events import SetPositionTarget
from sim.lockstep.vehicle import VELOCITY_LOOP_GAIN_PER_S, VehicleState, velocity_loop_accel

FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED = 1, 7, 8, 9
SUPPORTED_FRAMES = (FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED,
                    FRAME_BODY_OFFSET_NED)
POS_IGNORE, VEL_IGNORE, ACC_IGNORE = 0b111, 0b111 << 3, 0b111 << 6
FORCE_SET, YAW_IGNORE, YAW_RATE_IGNORE = 1 << 9, 1 << 10, 1 << 11

VEL_P = VELOCITY_LOOP_GAIN_PER_S
POS_P = 1.0
MAX_SPEED_M_S = 5.0
MAX_CLIMB_M_S = 2.5
YAW_RATE_MAX_RAD_S = math.radians(60.0)
HOLD_CAPTURE_SPEED_M_S = 0.1
TRACK_MIN_SPEED_M_S = 1.0
GRAVITY_M_S2 = 9.80665

TargetKind = Literal["hold", "accel", "velocity", "position", "land", "idle", "fall"]
YawMode = Literal["hold", "angle", "rate", "track"]


@dataclass(frozen=True, slots=True)
class Target:
    """What the vehicle is asked to do, NED.

    ``received_s`` is when a velocity or acceleration target arrived (for
    GUID_TIMEOUT / COM_OF_LOSS_T); ``position_m`` is a position target, or for
    ``hold`` the captured hold point (None while still braking).
    """

    kind: TargetKind
    accel_m_s2: FloatArray
    velocity_m_s: FloatArray
    position_m: FloatArray | None = None
    yaw_mode: YawMode = "hold"
    yaw_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0
    received_s: float = 0.0

    @staticmethod
    def hold(now_s: float = 0.0) -> Target:
        """Brake to zero velocity, then hold the point where the vehicle stopped."""
        return Target("hold", np.zeros(3), np.zeros(3), received_s=now_s)

    @staticmethod
    def simple(kind: TargetKind, now_s: float = 0.0) -> Target:
        return Target(kind, np.zeros(3), np.zeros(3), received_s=now_s)


def _rotate_heading(vec: FloatArray, heading_rad: float) -> FloatArray:
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    return np.array([c * vec[0] - s * vec[1], s * vec[0] + c * vec[1], vec[2]])


def interpret_setpoint(sp: SetPositionTarget, state: VehicleState, now_s: float) -> Target:
    """SET_POSITION_TARGET_LOCAL_NED -> Target, by ArduCopter's rules (module docstring)."""
    mask = sp.type_mask
    if sp.frame not in SUPPORTED_FRAMES:
        return Target.hold(now_s)
    pos_ignore, vel_ignore = bool(mask & POS_IGNORE), bool(mask & VEL_IGNORE)
    acc_ignore = bool(mask & ACC_IGNORE)
    if mask & FORCE_SET and not acc_ignore:
        return Target.hold(now_s)
    body = sp.frame in (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED)
    heading = state.heading_rad

    def frame_vec(v: FloatArray) -> FloatArray | None:
        if not np.all(np.isfinite(v)):
            return None
        return _rotate_heading(v, heading) if body else np.asarray(v, dtype=np.float64)

    pos = vel = acc = None
    if not pos_ignore:
        pos = frame_vec(sp.position_m)
        if pos is not None and sp.frame != FRAME_LOCAL_NED:
            pos = pos + state.position_m
    if not vel_ignore:
        vel = frame_vec(sp.velocity_m_s)
    if not acc_ignore:
        acc = frame_vec(sp.accel_m_s2)
    if (not pos_ignore and pos is None) or (not vel_ignore and vel is None) or (
            not acc_ignore and acc is None):
        return Target.hold(now_s)  # ArduCopter: sane_vel_or_acc_vector fails -> stop
    yaw_mode: YawMode = "track"
    yaw, yaw_rate = 0.0, 0.0
    if not mask & YAW_IGNORE and math.isfinite(sp.yaw_rad):
        yaw_mode, yaw = "angle", sp.yaw_rad + (heading if body else 0.0)
    elif not mask & YAW_RATE_IGNORE and math.isfinite(sp.yaw_rate_rad_s):
        yaw_mode, yaw_rate = "rate", sp.yaw_rate_rad_s
    zero = np.zeros(3)
    if pos is not None and vel is not None:
        kind: TargetKind = "position"
    elif pos is None and vel is not None:
        kind = "velocity"
    elif pos is None and vel is None and acc is not None:
        kind = "accel"
    elif pos is not None and vel is None and acc is None:
        kind = "position"
    else:
        return Target.hold(now_s)
    return Target(kind=kind, accel_m_s2=acc if acc is not None else zero,
                  velocity_m_s=vel if vel is not None else zero, position_m=pos,
                  yaw_mode=yaw_mode, yaw_rad=yaw, yaw_rate_rad_s=yaw_rate, received_s=now_s)


def _clamp(vec: FloatArray, limit: float) -> FloatArray:
    n = float(np.linalg.norm(vec))
    return vec * (limit / n) if n > limit > 0.0 else vec


def _position_accel(target_m: FloatArray, state: VehicleState,
                    velocity_ff_m_s: FloatArray, velocity_m_s: FloatArray) -> FloatArray:
    desired = POS_P * (target_m - state.position_m)
    desired[:2] = _clamp(desired[:2], MAX_SPEED_M_S)
    desired[2] = max(-MAX_CLIMB_M_S, min(MAX_CLIMB_M_S, desired[2]))
    return VEL_P * (desired + velocity_ff_m_s - velocity_m_s)


def control(target: Target, state: VehicleState, land_speed_m_s: float,
            velocity_est_m_s: FloatArray | None = None) -> tuple[Target, FloatArray]:
    """Acceleration command for ``target``; returns the target (a hold may capture its point).

    ``velocity_est_m_s`` is the autopilot's velocity estimate (default: the truth): the
    velocity loops fly on it, as a real autopilot's do on its EKF; positions are the truth
    (an EKF's position is GPS-corrected), and whether the vehicle is still enough to capture
    a hold point is judged on the truth too.
    """
    vel = state.velocity_m_s if velocity_est_m_s is None else velocity_est_m_s
    if target.kind == "accel":
        return target, target.accel_m_s2.copy()
    if target.kind == "velocity":
        return target, velocity_loop_accel(target.velocity_m_s, target.accel_m_s2, vel)
    if target.kind == "position" and target.position_m is not None:
        return target, _position_accel(target.position_m, state, target.velocity_m_s, vel)
    if target.kind == "land":
        point = target.position_m if target.position_m is not None else state.position_m.copy()
        target = replace(target, position_m=point)
        accel = _position_accel(point, state, np.zeros(3), vel)
        accel[2] = VEL_P * (land_speed_m_s - vel[2])
        return target, accel
    if target.kind == "idle":
        return target, np.zeros(3)
    if target.kind == "fall":
        return target, np.array([0.0, 0.0, GRAVITY_M_S2])
    # hold: brake first, then capture and hold the stopping point
    if target.position_m is None:
        if float(np.linalg.norm(state.velocity_m_s)) < HOLD_CAPTURE_SPEED_M_S:
            target = replace(target, position_m=state.position_m.copy())
        else:
            return target, -VEL_P * vel
    assert target.position_m is not None
    return target, _position_accel(target.position_m, state, np.zeros(3), vel)


def update_heading(target: Target, state: VehicleState, dt_s: float) -> float:
    """New heading (rad) after ``dt_s`` under the target's yaw mode, rate limited.

    ``track`` (yaw and yaw rate ignored) turns the nose along the horizontal
    velocity above 1 m/s, as ArduCopter does with WP_YAW_BEHAVIOR's default.
    """
    heading = state.heading_rad
    step = YAW_RATE_MAX_RAD_S * dt_s
    if target.yaw_mode == "rate":
        rate = max(-YAW_RATE_MAX_RAD_S, min(YAW_RATE_MAX_RAD_S, target.yaw_rate_rad_s))
        return wrap_angle(heading + rate * dt_s)
    if target.yaw_mode == "angle":
        goal = target.yaw_rad
    elif target.yaw_mode == "track" and float(np.linalg.norm(state.velocity_m_s[:2])) > \
            TRACK_MIN_SPEED_M_S:
        goal = math.atan2(float(state.velocity_m_s[1]), float(state.velocity_m_s[0]))
    else:
        return heading
    return wrap_angle(heading + max(-step, min(step, wrap_angle(goal - heading))))


def tilt_from_accel(accel_m_s2: FloatArray, heading_rad: float) -> tuple[float, float]:
    """(roll, pitch) rad a multicopter needs to produce ``accel_m_s2`` (NED) at ``heading_rad``.

    Thrust is along -body z and equals the specific force a - g, g = (0, 0, 9.81) NED:
    forward acceleration pitches the nose down (negative pitch), rightward rolls right.
    """
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    forward = c * float(accel_m_s2[0]) + s * float(accel_m_s2[1])
    right = -s * float(accel_m_s2[0]) + c * float(accel_m_s2[1])
    up = GRAVITY_M_S2 - float(accel_m_s2[2])
    pitch = math.atan2(-forward, up)
    roll = math.atan2(right, math.hypot(forward, up))
    return roll, pitch
