"""Typed MAVLink events (what :class:`~companion.protocol.mavlink_codec.MavlinkCodec` yields)
and the autopilot mode tables.

Every event is a frozen, slotted dataclass; arrays are NED float64, SI units,
radians. Only the messages this project reads are mapped; anything else is
counted and skipped by the codec. ``LocalVelocity`` carries LOCAL_POSITION_NED
vx, vy, vz only: the position fields are dropped at decode time, so nothing on
the companion side can read a position (docs/interfaces.md).

Mode tables:

- ArduCopter custom modes (``ArduCopter/mode.h`` ``Mode::Number``): STABILIZE 0,
  ACRO 1, ALT_HOLD 2, AUTO 3, GUIDED 4, LOITER 5, RTL 6, CIRCLE 7, LAND 9,
  DRIFT 11, SPORT 13, FLIP 14, AUTOTUNE 15, POSHOLD 16, BRAKE 17, THROW 18,
  GUIDED_NOGPS 20, SMART_RTL 21.
- PX4 custom mode (``src/modules/commander/px4_custom_mode.h``): a uint32 whose
  byte 2 is the main mode and byte 3 the sub mode: MANUAL 1, ALTCTL 2,
  POSCTL 3, AUTO 4 (sub: READY 1, TAKEOFF 2, LOITER 3, MISSION 4, RTL 5,
  LAND 6), ACRO 5, OFFBOARD 6, STABILIZED 7.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from companion.core.types import FloatArray

Flavour = Literal["ardupilot", "px4", "other"]

COPTER_MODES: dict[str, int] = {
    "STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5,
    "RTL": 6, "CIRCLE": 7, "LAND": 9, "DRIFT": 11, "SPORT": 13, "FLIP": 14,
    "AUTOTUNE": 15, "POSHOLD": 16, "BRAKE": 17, "THROW": 18, "GUIDED_NOGPS": 20,
    "SMART_RTL": 21,
}
COPTER_MODE_NAMES: dict[int, str] = {v: k for k, v in COPTER_MODES.items()}

PX4_MAIN_MODES: dict[str, int] = {
    "MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "ACRO": 5, "OFFBOARD": 6, "STABILIZED": 7,
}
PX4_AUTO_SUB_MODES: dict[str, int] = {
    "AUTO_READY": 1, "AUTO_TAKEOFF": 2, "AUTO_LOITER": 3, "AUTO_MISSION": 4,
    "AUTO_RTL": 5, "AUTO_LAND": 6,
}
PX4_MAIN_AUTO = 4


def px4_custom_mode(name: str) -> int | None:
    """PX4 mode name -> custom_mode uint32 (main mode << 16 | sub mode << 24); None if unknown."""
    if name in PX4_MAIN_MODES:
        return PX4_MAIN_MODES[name] << 16
    if name in PX4_AUTO_SUB_MODES:
        return (PX4_MAIN_AUTO << 16) | (PX4_AUTO_SUB_MODES[name] << 24)
    return None


def px4_mode_name(custom_mode: int) -> str:
    """PX4 custom_mode -> name (``UNKNOWN_<n>`` if not in the table)."""
    main = (custom_mode >> 16) & 0xFF
    sub = (custom_mode >> 24) & 0xFF
    if main == PX4_MAIN_AUTO:
        for name, value in PX4_AUTO_SUB_MODES.items():
            if value == sub:
                return name
    for name, value in PX4_MAIN_MODES.items():
        if value == main:
            return name
    return f"UNKNOWN_{custom_mode}"


Intent = Literal["control", "hold", "land"]
"""What the companion wants of the autopilot, whatever it is: ``control`` (the mode the companion
commands in), ``hold`` (hover in place, the hand-over after arrival) and ``land``."""

INTENT_MODES: dict[str, dict[Intent, str]] = {
    # ArduCopter: GUIDED takes SET_POSITION_TARGET_LOCAL_NED (mode_guided.cpp), LOITER holds
    # position, LAND descends at LAND_SPEED.
    "ardupilot": {"control": "GUIDED", "hold": "LOITER", "land": "LAND"},
    # PX4: OFFBOARD takes setpoints; Hold is AUTO_LOITER (main 4, sub 3) and Land AUTO_LAND
    # (main 4, sub 6) in px4_custom_mode.h, which QGroundControl shows as "Hold" and "Land".
    "px4": {"control": "OFFBOARD", "hold": "AUTO_LOITER", "land": "AUTO_LAND"},
}
"""The one table of mode names per intent and flavour; every other module asks it."""


def intent_mode(flavour: Flavour, intent: Intent) -> str:
    """The mode name of ``intent`` for ``flavour`` (a name :func:`custom_mode_for` knows).

    Raises
    ------
    KeyError
        ``flavour`` is not ``ardupilot`` or ``px4``.
    """
    return INTENT_MODES[flavour][intent]


def custom_mode_for(flavour: Flavour, name: str) -> int | None:
    """Custom mode number for a mode name of this flavour; None if there is none."""
    if flavour == "ardupilot":
        return COPTER_MODES.get(name)
    if flavour == "px4":
        return px4_custom_mode(name)
    return None


def mode_name_for(flavour: Flavour, custom_mode: int) -> str:
    """Mode name of a custom mode number for this flavour."""
    if flavour == "ardupilot":
        return COPTER_MODE_NAMES.get(custom_mode, f"UNKNOWN_{custom_mode}")
    if flavour == "px4":
        return px4_mode_name(custom_mode)
    return f"UNKNOWN_{custom_mode}"


@dataclass(frozen=True, slots=True)
class AutopilotHeartbeat:
    """HEARTBEAT from a flight controller (``autopilot`` field not MAV_AUTOPILOT_INVALID).

    ``mode`` is the flavour's mode name of ``custom_mode``; ``armed`` is
    MAV_MODE_FLAG_SAFETY_ARMED of ``base_mode``.
    """

    system_id: int
    component_id: int
    flavour: Flavour
    mode: str
    custom_mode: int
    base_mode: int
    armed: bool
    mav_type: int
    system_status: int


@dataclass(frozen=True, slots=True)
class PeerHeartbeat:
    """HEARTBEAT from something that is not a flight controller (GCS, companion, gimbal)."""

    system_id: int
    component_id: int
    mav_type: int


@dataclass(frozen=True, slots=True)
class LocalVelocity:
    """LOCAL_POSITION_NED velocity only: autopilot boot time (s) and vx, vy, vz (NED m/s)."""

    system_id: int
    stamp_s: float
    velocity_ned_m_s: FloatArray


@dataclass(frozen=True, slots=True)
class CommandAck:
    """COMMAND_ACK: the command id and its MAV_RESULT."""

    system_id: int
    component_id: int
    command: int
    result: int


@dataclass(frozen=True, slots=True)
class GimbalAttitude:
    """GIMBAL_DEVICE_ATTITUDE_STATUS: earth-frame pitch (positive up), yaw (from north), rad."""

    system_id: int
    stamp_s: float
    pitch_rad: float
    yaw_rad: float
    flags: int


@dataclass(frozen=True, slots=True)
class VehicleAttitude:
    """ATTITUDE: the vehicle's roll, pitch and yaw (heading, from north), rad, and its boot
    time (s). The companion uses the yaw only, to choose a pan-tilt mount's pan
    (companion.core.pan_aim): an attitude, never a position."""

    system_id: int
    component_id: int
    stamp_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float


@dataclass(frozen=True, slots=True)
class StatusText:
    """STATUSTEXT: MAV_SEVERITY and the text (at most 50 characters)."""

    system_id: int
    component_id: int
    severity: int
    text: str


@dataclass(frozen=True, slots=True)
class SetPositionTarget:
    """SET_POSITION_TARGET_LOCAL_NED as received (the autopilot side of the link).

    Vectors are the message's x y z, vx vy vz, afx afy afz in ``frame``
    (MAV_FRAME), not yet masked: ``type_mask`` says which are ignored.
    """

    system_id: int
    component_id: int
    target_system: int
    target_component: int
    time_boot_ms: int
    frame: int
    type_mask: int
    position_m: FloatArray
    velocity_m_s: FloatArray
    accel_m_s2: FloatArray
    yaw_rad: float
    yaw_rate_rad_s: float


@dataclass(frozen=True, slots=True)
class CommandLong:
    """COMMAND_LONG: command id, confirmation and param1..param7."""

    system_id: int
    component_id: int
    target_system: int
    target_component: int
    command: int
    confirmation: int
    params: tuple[float, float, float, float, float, float, float]


@dataclass(frozen=True, slots=True)
class SetMode:
    """SET_MODE (the deprecated message; MAV_CMD_DO_SET_MODE is the command form)."""

    system_id: int
    component_id: int
    target_system: int
    base_mode: int
    custom_mode: int


Event = (
    AutopilotHeartbeat
    | PeerHeartbeat
    | LocalVelocity
    | CommandAck
    | GimbalAttitude
    | VehicleAttitude
    | StatusText
    | SetPositionTarget
    | CommandLong
    | SetMode
)


def vec3(x: float, y: float, z: float) -> FloatArray:
    """Three floats as a float64 array."""
    return np.array([x, y, z], dtype=np.float64)


def pitch_yaw_to_quaternion(pitch_rad: float, yaw_rad: float) -> tuple[float, float, float, float]:
    """Earth-frame (roll 0, pitch, yaw) ZYX Euler angles -> quaternion (w, x, y, z)."""
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return (cp * cy, -sp * sy, sp * cy, cp * sy)


def quaternion_to_pitch_yaw(q: Sequence[float] | FloatArray) -> tuple[float, float]:
    """Quaternion (w, x, y, z) -> (pitch, yaw) of its ZYX Euler angles, rad (pitch positive up).

    Raises ValueError for a quaternion far from unit norm.
    """
    w, x, y, z = (float(c) for c in q)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not 0.5 < norm < 1.5:
        raise ValueError(f"quaternion norm {norm:.3f} is not about 1")
    w, x, y, z = w / norm, x / norm, y / norm, z / norm
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return pitch, yaw
