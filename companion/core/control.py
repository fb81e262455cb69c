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

from companion.core.batchops import any_last, dot_last, norm_last, sum_rows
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
    f = np.asarray(field_f, dtype=np.float64)
    vel = np.asarray(velocity_m_s, dtype=np.float64)
    if f.ndim != 1 or vel.shape != f.shape:
        return double_integrator_accel_batch(f, vel, gains.accel_gain, gains.damping_per_s,
                                             gains.max_accel_m_s2, gains.max_speed_m_s)
    # One vehicle: the batched function's operations on floats, in its order (the same
    # rounding), without numpy's per-call overhead (tests/unit/core/test_control_one.py).
    gain, damping = gains.accel_gain, gains.damping_per_s
    v = vel.tolist()
    a = [gain * x - damping * w for x, w in zip(f.tolist(), v, strict=True)]
    speed = math.sqrt(_dot(v, v))
    if speed > gains.max_speed_m_s:
        scale = min(_dot(a, v) / speed, 0.0) / speed
        a = [scale * w for w in v]
    norm = math.sqrt(_dot(a, a))
    if norm > gains.max_accel_m_s2:
        scale = gains.max_accel_m_s2 / norm
        a = [x * scale for x in a]
    return np.array(a)


def _dot(a: list[float], b: list[float]) -> float:
    """a . b coordinate after coordinate (as numpy sums an axis shorter than 8)."""
    out = a[0] * b[0]
    for x, y in zip(a[1:], b[1:], strict=True):
        out = out + x * y
    return out


def double_integrator_accel_batch(
    field_f: FloatArray,
    velocity_m_s: FloatArray,
    accel_gain: float | FloatArray,
    damping_per_s: float | FloatArray,
    max_accel_m_s2: float | FloatArray,
    max_speed_m_s: float | FloatArray,
) -> FloatArray:
    """:func:`double_integrator_accel` over leading batch axes: the one implementation.

    ``field_f`` and ``velocity_m_s`` are (..., d); the gains scalars or arrays of the
    leading shape (one per episode).
    """
    vel = np.asarray(velocity_m_s, dtype=np.float64)
    f = np.asarray(field_f, dtype=np.float64)
    gain = np.asarray(accel_gain, dtype=np.float64)[..., None]
    damping = np.asarray(damping_per_s, dtype=np.float64)[..., None]
    max_accel = np.asarray(max_accel_m_s2, dtype=np.float64)
    accel = gain * f - damping * vel
    speed = norm_last(vel)
    fast = speed > max_speed_m_s
    if np.any(fast):
        safe = np.where(fast, speed, 1.0)
        along = dot_last(accel, vel) / safe
        accel = np.where(fast[..., None], (np.minimum(along, 0.0) / safe)[..., None] * vel, accel)
    norm = norm_last(accel)
    over = norm > max_accel
    if np.any(over):
        accel = np.where(over[..., None], accel * (max_accel / np.where(over, norm, 1.0))[..., None],
                         accel)
    out: FloatArray = accel
    return out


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
    speed, omega, psi = unicycle_command_batch(
        np.asarray(f_unit, dtype=np.float64), np.float64(heading_rad), np.float64(cos_v_vstar),
        np.float64(delta), np.float64(math.nan if psi_prev_rad is None else psi_prev_rad),
        dt_s, k_v, k_w)
    return UnicycleCommand(speed_m_s=float(speed), turn_rate_rad_s=float(omega),
                           psi_rad=float(psi))


def _wrap(a: FloatArray) -> FloatArray:
    out: FloatArray = np.arctan2(np.sin(a), np.cos(a))
    return out


def unicycle_command_batch(
    f_unit: FloatArray,
    heading_rad: FloatArray | float,
    cos_v_vstar: FloatArray | float,
    delta: FloatArray | float,
    psi_prev_rad: FloatArray | float,
    dt_s: float,
    k_v: float | FloatArray = 1.0,
    k_w: float | FloatArray = 2.0,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`unicycle_command` over leading batch axes: (speed, turn rate, psi).

    ``f_unit`` (..., 2), the rest (...); ``psi_prev_rad`` NaN where there is no previous
    psi (the start).
    """
    has_f = any_last(f_unit != 0.0)
    first = np.isnan(psi_prev_rad)
    psi = np.where(has_f, np.arctan2(f_unit[..., 1], f_unit[..., 0]),
                   np.where(first, heading_rad, psi_prev_rad))
    if dt_s > 0:
        dpsi = np.where(first, 0.0, _wrap(psi - np.where(first, 0.0, psi_prev_rad)) / dt_s)
    else:
        dpsi = np.zeros(np.shape(psi))
    speed = k_v * (np.sqrt(np.maximum(0.0, 1.0 - cos_v_vstar)) + np.abs(delta))
    omega = -k_w * _wrap(heading_rad - psi) + dpsi
    return speed, omega, psi


def unicycle_from_field(
    f: FloatArray, v: FloatArray, v_star: FloatArray, delta_min: FloatArray | float,
    heading_rad: FloatArray | float, psi_prev_rad: FloatArray | float, dt_s: float,
    k_v: float | FloatArray, k_w: float | FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Eq. (unicycle) from the field's terms, batched: f° = f / |f| (0 below 1e-12), v.v*
    and delta_min of the field (:func:`unicycle_command_batch`); shapes (..., 2) and (...)."""
    n = norm_last(f)[..., None]
    f_unit = np.where(n > 1e-12, f / np.where(n > 1e-12, n, 1.0), 0.0)
    return unicycle_command_batch(f_unit, heading_rad, dot_last(v, v_star), delta_min,
                                  psi_prev_rad, dt_s, k_v, k_w)


def gimbal_axis(bearings_in_view: FloatArray) -> FloatArray | None:
    """The camera axis: the mean bearing v of the landmarks in view; None if undefined."""
    b = np.asarray(bearings_in_view, dtype=np.float64)
    if b.shape[0] == 0:
        return None
    axis, ok = gimbal_axis_batch(b)
    return axis if bool(ok) else None


def gimbal_axis_batch(bearings: FloatArray, mask: np.ndarray | None = None
                      ) -> tuple[FloatArray, np.ndarray]:
    """:func:`gimbal_axis` over leading batch axes: (axis (..., d), defined (...)).

    ``bearings`` (..., k, d), ``mask`` (..., k) the rows in view (None: all). The sum runs
    in row order (a row out of the mask adds an exact 0). Where undefined (no row, or a
    sum below 1e-9) the axis is 0 and ``defined`` False.
    """
    b = np.asarray(bearings, dtype=np.float64)
    if mask is not None:
        b = np.where(mask[..., None], b, 0.0)
    s = sum_rows(b)
    n = norm_last(s)[..., None]
    ok = n > 1e-9
    out: FloatArray = np.where(ok, s / np.where(ok, n, 1.0), 0.0)
    return out, ok[..., 0]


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
