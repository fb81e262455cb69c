"""A two-axis gimbal: earth-frame pitch and yaw, slew-rate limited.

The camera axis is :func:`companion.core.control.pitch_yaw_to_axis` of the
gimbal attitude (pitch positive up, yaw from north, NED). The gimbal holds
an earth-frame yaw (GIMBAL_MANAGER_FLAGS_YAW_LOCK) or, without the lock, a
yaw relative to the vehicle heading (MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
semantics). Each axis moves toward its target at most ``slew_rate_rad_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.core.control import axis_to_pitch_yaw, gimbal_axis, pitch_yaw_to_axis, wrap_angle
from companion.core.measurement import bearings_from
from companion.core.types import FloatArray

PITCH_MIN_RAD = math.radians(-90.0)
PITCH_MAX_RAD = math.radians(30.0)


@dataclass(slots=True)
class Gimbal:
    """Gimbal state: current and target earth-frame pitch/yaw (rad), slew limit (rad/s)."""

    pitch_rad: float
    yaw_rad: float
    target_pitch_rad: float
    target_yaw_rad: float
    slew_rate_rad_s: float = math.radians(90.0)
    yaw_lock: bool = True
    target_yaw_relative_rad: float = 0.0

    @staticmethod
    def aimed_at(start_m: FloatArray, landmarks_m: FloatArray) -> Gimbal:
        """A gimbal pointing along the mean true bearing of the landmarks from ``start_m``."""
        axis = gimbal_axis(bearings_from(start_m, landmarks_m))
        pitch, yaw = axis_to_pitch_yaw(axis) if axis is not None else (-math.pi / 2, 0.0)
        pitch = min(PITCH_MAX_RAD, max(PITCH_MIN_RAD, pitch))
        return Gimbal(pitch_rad=pitch, yaw_rad=yaw, target_pitch_rad=pitch, target_yaw_rad=yaw)

    def command(self, pitch_rad: float, yaw_rad: float, yaw_lock: bool) -> bool:
        """Take a pitch-yaw command (NaN leaves that axis alone); False if not finite otherwise."""
        if math.isinf(pitch_rad) or math.isinf(yaw_rad):
            return False
        if not math.isnan(pitch_rad):
            self.target_pitch_rad = min(PITCH_MAX_RAD, max(PITCH_MIN_RAD, pitch_rad))
        if not math.isnan(yaw_rad):
            self.yaw_lock = yaw_lock
            if yaw_lock:
                self.target_yaw_rad = wrap_angle(yaw_rad)
            else:
                self.target_yaw_relative_rad = wrap_angle(yaw_rad)
        return True

    def step(self, dt_s: float, vehicle_heading_rad: float) -> None:
        """Slew both axes toward their targets for ``dt_s`` seconds."""
        limit = self.slew_rate_rad_s * dt_s
        if not self.yaw_lock:
            self.target_yaw_rad = wrap_angle(vehicle_heading_rad + self.target_yaw_relative_rad)
        dp = self.target_pitch_rad - self.pitch_rad
        self.pitch_rad += max(-limit, min(limit, dp))
        dy = wrap_angle(self.target_yaw_rad - self.yaw_rad)
        self.yaw_rad = wrap_angle(self.yaw_rad + max(-limit, min(limit, dy)))

    @property
    def axis_ned(self) -> FloatArray:
        """The camera's optical axis, unit, NED."""
        return np.asarray(pitch_yaw_to_axis(self.pitch_rad, self.yaw_rad), dtype=np.float64)
