"""Control laws on the navigation field (paper section IV-D, IV-E) and the gimbal rule.

- Damped double integrator (section IV-D): x'' = -lambda_0 x' + mu with
  mu = f(x) (eq. lawdi). The multicopter's autopilot tracks an acceleration
  setpoint, so the companion commands a = accel_gain f - damping v, the
  norm clamped to ``max_accel``; above ``max_speed`` only the component of a
  that brakes (opposes the velocity) is kept.
- Unicycle (eq. unicycle): speed k_v (sqrt(1 - v.v*) + |delta|), turn rate
  -k_w (theta - psi) + dpsi/dt, psi the heading of f° (eq. uniomega).
- Gimbal: the camera axis aims at the mean bearing v of the landmarks in
  view, which keeps the cone centred on them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.core.types import FloatArray


@dataclass(frozen=True, slots=True)
class DoubleIntegratorGains:
    """Gains and limits of the acceleration law (mission ``control``)."""

    accel_gain: float = 3.0
    damping_per_s: float = 1.2
    max_accel_m_s2: float = 3.0
    max_speed_m_s: float = 5.0


def double_integrator_accel(
    field_f: FloatArray, velocity_m_s: FloatArray, gains: DoubleIntegratorGains
) -> FloatArray:
    """Acceleration setpoint a = accel_gain f - damping v, limited (section IV-D).

    Parameters
    ----------
    field_f
        The navigation field f (unitless, |f| <= about 1.4), shape (d,).
    velocity_m_s
        Vehicle velocity, NED m/s (the only vehicle state the law reads).
    gains
        Gain, damping, acceleration clamp, speed limit.

    Returns
    -------
    FloatArray
        NED m/s^2, norm <= ``max_accel_m_s2``. Above ``max_speed_m_s`` only the
        braking component (along -v) is kept, so the command never speeds up.
    """
    vel = np.asarray(velocity_m_s, dtype=np.float64)
    accel = gains.accel_gain * np.asarray(field_f, dtype=np.float64) - gains.damping_per_s * vel
    speed = math.sqrt(float(vel @ vel))
    if speed > gains.max_speed_m_s:
        along = float(accel @ vel) / speed
        accel = (min(along, 0.0) / speed) * vel
    norm = math.sqrt(float(accel @ accel))
    if norm > gains.max_accel_m_s2:
        accel = accel * (gains.max_accel_m_s2 / norm)
    return accel


class VelocityReference:
    """The velocity reference of the ``velocity`` setpoint mode (mission ``mavlink.setpoint``).

    The companion runs the damped double integrator itself: v_ref' = a with
    a = accel_gain f - damping v_ref (the law evaluated on v_ref, not on the reported
    velocity), and sends v_ref with a as feed-forward; the autopilot's velocity loop makes
    the vehicle follow it. It starts from the reported velocity when homing starts (no jump)
    and is forgotten when homing stops. Pure: time steps are passed in.
    """

    def __init__(self) -> None:
        self.velocity_m_s: FloatArray | None = None

    def start(self, velocity_m_s: FloatArray) -> FloatArray:
        """The reference now: the reported velocity on the first call after :meth:`reset`."""
        if self.velocity_m_s is None:
            self.velocity_m_s = np.array(velocity_m_s, dtype=np.float64)
        return self.velocity_m_s

    def advance(self, accel_m_s2: FloatArray, dt_s: float) -> FloatArray:
        """Integrate ``accel_m_s2`` over ``dt_s`` (0.2 s at most); the new reference."""
        if self.velocity_m_s is None:
            raise ValueError("VelocityReference.advance before start")
        self.velocity_m_s = self.velocity_m_s + np.asarray(accel_m_s2) * min(max(dt_s, 0.0), 0.2)
        return self.velocity_m_s

    def reset(self) -> None:
        self.velocity_m_s = None


def wrap_angle(a: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


@dataclass(frozen=True, slots=True)
class UnicycleCommand:
    speed_m_s: float
    turn_rate_rad_s: float
    psi_rad: float


def unicycle_command(
    f_unit: FloatArray,
    heading_rad: float,
    cos_v_vstar: float,
    delta: float,
    psi_prev_rad: float | None,
    dt_s: float,
    k_v: float = 1.0,
    k_w: float = 2.0,
) -> UnicycleCommand:
    """The paper's unicycle law, eq. (unicycle).

    Parameters
    ----------
    f_unit
        f° at the robot, planar (2,). Where it is zero, psi keeps its last value.
    heading_rad
        theta, the robot's heading.
    cos_v_vstar
        v.v*.
    delta
        delta_ij of the chosen pair (eq. unispeed).
    psi_prev_rad
        psi at the previous step, for dpsi/dt by finite difference (None at start).
    dt_s
        Control period.
    """
    if np.any(f_unit):
        psi = math.atan2(float(f_unit[1]), float(f_unit[0]))
    else:
        psi = heading_rad if psi_prev_rad is None else psi_prev_rad
    dpsi = 0.0 if psi_prev_rad is None or dt_s <= 0 else wrap_angle(psi - psi_prev_rad) / dt_s
    speed = k_v * (math.sqrt(max(0.0, 1.0 - cos_v_vstar)) + abs(delta))
    omega = -k_w * wrap_angle(heading_rad - psi) + dpsi
    return UnicycleCommand(speed_m_s=speed, turn_rate_rad_s=omega, psi_rad=psi)


def gimbal_axis(bearings_in_view: FloatArray) -> FloatArray | None:
    """The camera axis: the mean bearing v of the landmarks in view; None if undefined."""
    b = np.asarray(bearings_in_view, dtype=np.float64)
    if b.shape[0] == 0:
        return None
    s = b.sum(axis=0)
    n = float(np.linalg.norm(s))
    return s / n if n > 1e-9 else None


def axis_to_pitch_yaw(axis_ned: FloatArray) -> tuple[float, float]:
    """Camera axis (unit, NED) -> (pitch, yaw) radians, earth frame.

    Pitch is positive up (MAVLink gimbal convention, GIMBAL_MANAGER_SET_PITCHYAW),
    so a camera looking down has negative pitch; yaw is from north, east positive.
    """
    x, y, z = (float(c) for c in axis_ned)
    return math.atan2(-z, math.hypot(x, y)), math.atan2(y, x)


def pitch_yaw_to_axis(pitch_rad: float, yaw_rad: float) -> FloatArray:
    """Inverse of :func:`axis_to_pitch_yaw`."""
    cp = math.cos(pitch_rad)
    return np.array([cp * math.cos(yaw_rad), cp * math.sin(yaw_rad), -math.sin(pitch_rad)])
