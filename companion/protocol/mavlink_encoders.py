"""Encoders of :class:`~companion.protocol.mavlink_codec.MavlinkCodec`: values -> frame bytes.

Each method validates its arguments (finite numbers, known modes, text
length), builds the message with the dialect object and returns the packed,
sequence-numbered (and, with signing, signed) frame. A bad argument raises
:class:`~companion.errors.LocalProtocolError`: we never put a malformed frame
on the wire.

Setpoint masks (SET_POSITION_TARGET_LOCAL_NED ``type_mask``, POSITION_TARGET_TYPEMASK):
bits 0-2 ignore x y z, 3-5 vx vy vz, 6-8 afx afy afz, 9 FORCE, 10 yaw, 11 yaw rate.

- 1087 = 0b0100_0011_1111: acceleration and yaw rate (0: hold the heading).
- 3135 = 0b1100_0011_1111: acceleration only, yaw and yaw rate ignored
  (ArduCopter then yaws along the track per WP_YAW_BEHAVIOR).
- 1479 = 0b0101_1100_0111: velocity and yaw rate; sent with zeros it is a stop.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.core.types import FloatArray
from companion.errors import LocalProtocolError
from companion.protocol import mavlink_events as ev
from companion.protocol.mavlink_fastpack import FramePacker

MASK_ACCEL_YAW_RATE = 1087
MASK_ACCEL_ONLY = 3135
MASK_STOP_VELOCITY = 1479
MASK_VELOCITY_ACCEL = 1031
"""Velocity with acceleration feed-forward and yaw rate (0); position and yaw ignored.
ArduCopter takes it as set_velaccel (GCS_MAVLink_Copter.cpp), PX4 as a trajectory setpoint
with velocity and acceleration (mavlink_receiver.cpp)."""
ACCEL_MASKS = (MASK_ACCEL_YAW_RATE, MASK_ACCEL_ONLY)
STATUSTEXT_MAX_BYTES = 50
_F32_MAX = 3.0e38


def _num(value: float, what: str, allow_nan: bool = False) -> float:
    v = float(value)
    if math.isnan(v) and allow_nan:
        return v
    if not math.isfinite(v) or abs(v) > _F32_MAX:
        raise LocalProtocolError(f"{what} must be a finite float32, got {value!r}")
    return v


def _vec(values: Sequence[float] | FloatArray, what: str) -> tuple[float, float, float]:
    items = (values.tolist() if isinstance(values, np.ndarray) and values.ndim == 1
             else [float(v) for v in values])
    if len(items) != 3:
        raise LocalProtocolError(f"{what} needs 3 numbers, got {len(items)}")
    a, b, c = items
    if -_F32_MAX <= a <= _F32_MAX and -_F32_MAX <= b <= _F32_MAX and -_F32_MAX <= c <= _F32_MAX:
        return (a, b, c)  # finite float32s (NaN fails every comparison)
    return (_num(a, what), _num(b, what), _num(c, what))  # raises with the reason


def _u8(value: int, what: str) -> int:
    if not 0 <= int(value) <= 255:
        raise LocalProtocolError(f"{what} must be 0..255, got {value}")
    return int(value)


def set_mode_params(flavour: ev.Flavour, mode: str) -> tuple[float, float, float]:
    """param1..param3 of MAV_CMD_DO_SET_MODE (176) selecting ``mode`` of ``flavour``.

    param1 is MAV_MODE_FLAG_CUSTOM_MODE_ENABLED. ArduPilot: param2 is the Copter mode
    number. PX4: param2 main mode, param3 sub mode (``px4_custom_mode.h``).

    Raises
    ------
    LocalProtocolError
        ``mode`` is not a mode of ``flavour``.
    """
    custom = ev.custom_mode_for(flavour, mode)
    if custom is None:
        raise LocalProtocolError(f"unknown {flavour} mode {mode!r}")
    if flavour == "px4":
        return (1.0, float((custom >> 16) & 0xFF), float((custom >> 24) & 0xFF))
    return (1.0, float(custom), 0.0)


class MavlinkEncoders:
    """Encoder half of the codec (mixed into MavlinkCodec, which provides ``_mav``/``_pack``)."""

    _mav: mav.MAVLink
    _setpoint_packer: FramePacker  # SET_POSITION_TARGET_LOCAL_NED on ``_mav``

    def _pack(self, msg: mav.MAVLink_message) -> bytes:
        raise NotImplementedError

    def heartbeat(self, mav_type: int, autopilot: int, base_mode: int, custom_mode: int,
                  system_status: int) -> bytes:
        """HEARTBEAT with the given identity and state."""
        return self._pack(self._mav.heartbeat_encode(
            _u8(mav_type, "type"), _u8(autopilot, "autopilot"), _u8(base_mode, "base_mode"),
            int(custom_mode) & 0xFFFFFFFF, _u8(system_status, "system_status")))

    def companion_heartbeat(self) -> bytes:
        """The companion's HEARTBEAT: MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, active."""
        return self.heartbeat(mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID, 0, 0,
                              mav.MAV_STATE_ACTIVE)

    def command_long(self, target_system: int, target_component: int, command: int,
                     params: Sequence[float] = (), confirmation: int = 0) -> bytes:
        """COMMAND_LONG; missing params are 0, NaN is allowed (MAVLink's "unused")."""
        p = [_num(x, f"param of command {command}", allow_nan=True) for x in params]
        if len(p) > 7:
            raise LocalProtocolError(f"COMMAND_LONG has 7 params, got {len(p)}")
        p += [0.0] * (7 - len(p))
        return self._pack(self._mav.command_long_encode(
            _u8(target_system, "target_system"), _u8(target_component, "target_component"),
            int(command), _u8(confirmation, "confirmation"), *p))

    def set_message_interval(self, target_system: int, target_component: int,
                             message_id: int, interval_s: float | None) -> bytes:
        """MAV_CMD_SET_MESSAGE_INTERVAL (511): ``message_id`` every ``interval_s`` (None: stop)."""
        if interval_s is None:
            interval_us = -1.0
        else:
            if not interval_s > 0.0:
                raise LocalProtocolError(f"message interval must be positive, got {interval_s}")
            interval_us = round(_num(interval_s, "interval") * 1e6)
        return self.command_long(target_system, target_component,
                                 mav.MAV_CMD_SET_MESSAGE_INTERVAL, (message_id, interval_us))

    def set_position_target(
        self, target_system: int, target_component: int, frame: int, type_mask: int, *,
        position_m: Sequence[float] | FloatArray = (0.0, 0.0, 0.0),
        velocity_m_s: Sequence[float] | FloatArray = (0.0, 0.0, 0.0),
        accel_m_s2: Sequence[float] | FloatArray = (0.0, 0.0, 0.0),
        yaw_rad: float = 0.0, yaw_rate_rad_s: float = 0.0, time_boot_ms: int = 0,
    ) -> bytes:
        """SET_POSITION_TARGET_LOCAL_NED with any frame and mask (the general form)."""
        if not 0 <= type_mask <= 0xFFFF:
            raise LocalProtocolError(f"type_mask must be a uint16, got {type_mask}")
        pos, vel, acc = (_vec(position_m, "position"), _vec(velocity_m_s, "velocity"),
                         _vec(accel_m_s2, "acceleration"))
        # The frame pymavlink's set_position_target_local_ned_encode + send would give, packed
        # directly (companion.protocol.mavlink_fastpack): the payload in wire order.
        try:
            return self._setpoint_packer.pack(
                int(time_boot_ms) & 0xFFFFFFFF, *pos, *vel, *acc, _num(yaw_rad, "yaw"),
                _num(yaw_rate_rad_s, "yaw rate"), int(type_mask),
                _u8(target_system, "target_system"), _u8(target_component, "target_component"),
                _u8(frame, "frame"))
        except (struct.error, OverflowError) as exc:
            raise LocalProtocolError(f"cannot encode SET_POSITION_TARGET_LOCAL_NED: {exc}") from exc

    def accel_setpoint(self, target_system: int, target_component: int,
                       accel_ned_m_s2: Sequence[float] | FloatArray,
                       type_mask: int = MASK_ACCEL_YAW_RATE, time_boot_ms: int = 0) -> bytes:
        """Acceleration setpoint, MAV_FRAME_LOCAL_NED, afx afy afz in m/s^2 (mask 1087 or 3135)."""
        if type_mask not in ACCEL_MASKS:
            raise LocalProtocolError(f"acceleration setpoint mask must be one of {ACCEL_MASKS}, "
                                     f"got {type_mask}")
        return self.set_position_target(target_system, target_component,
                                        mav.MAV_FRAME_LOCAL_NED, type_mask,
                                        accel_m_s2=accel_ned_m_s2, time_boot_ms=time_boot_ms)

    def velocity_setpoint(self, target_system: int, target_component: int,
                          velocity_ned_m_s: Sequence[float] | FloatArray,
                          accel_ned_m_s2: Sequence[float] | FloatArray,
                          time_boot_ms: int = 0) -> bytes:
        """Velocity (m/s) with acceleration feed-forward (m/s^2), NED, yaw rate 0 (mask 1031)."""
        return self.set_position_target(target_system, target_component,
                                        mav.MAV_FRAME_LOCAL_NED, MASK_VELOCITY_ACCEL,
                                        velocity_m_s=velocity_ned_m_s, accel_m_s2=accel_ned_m_s2,
                                        time_boot_ms=time_boot_ms)

    def stop_setpoint(self, target_system: int, target_component: int,
                      time_boot_ms: int = 0) -> bytes:
        """Zero-velocity, zero-yaw-rate setpoint (mask 1479): both autopilots hold it as a stop."""
        return self.set_position_target(target_system, target_component,
                                        mav.MAV_FRAME_LOCAL_NED, MASK_STOP_VELOCITY,
                                        time_boot_ms=time_boot_ms)

    def gimbal_pitch_yaw(self, target_system: int, target_component: int, pitch_rad: float,
                         yaw_rad: float, flags: int = mav.GIMBAL_MANAGER_FLAGS_YAW_LOCK) -> bytes:
        """MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW (1000): pitch (up +), yaw; earth-frame yaw lock.

        Params: 1 pitch deg, 2 yaw deg, 3-4 rates NaN (unused), 5 flags, 7 gimbal id 0 (all).
        """
        nan = float("nan")
        return self.command_long(
            target_system, target_component, mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
            (math.degrees(_num(pitch_rad, "pitch")), math.degrees(_num(yaw_rad, "yaw")),
             nan, nan, float(flags), 0.0, 0.0))

    def set_mode(self, target_system: int, target_component: int, flavour: ev.Flavour,
                 mode: str) -> bytes:
        """MAV_CMD_DO_SET_MODE (176) with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.

        ArduPilot: param2 is the Copter mode number. PX4: param2 main mode, param3 sub mode.
        """
        return self.command_long(target_system, target_component, mav.MAV_CMD_DO_SET_MODE,
                                 set_mode_params(flavour, mode))

    def set_mode_message(self, target_system: int, base_mode: int, custom_mode: int) -> bytes:
        """The SET_MODE message (older ground stations use it instead of the command)."""
        return self._pack(self._mav.set_mode_encode(_u8(target_system, "target_system"),
                                                    _u8(base_mode, "base_mode"),
                                                    int(custom_mode) & 0xFFFFFFFF))

    def statustext(self, severity: int, text: str) -> bytes:
        """STATUSTEXT of at most 50 bytes (UTF-8)."""
        raw = text.encode("utf-8")
        if len(raw) > STATUSTEXT_MAX_BYTES:
            raise LocalProtocolError(f"STATUSTEXT holds {STATUSTEXT_MAX_BYTES} bytes, "
                                     f"got {len(raw)}")
        return self._pack(self._mav.statustext_encode(_u8(severity, "severity"), raw))

    def command_ack(self, command: int, result: int, target_system: int = 0,
                    target_component: int = 0) -> bytes:
        """COMMAND_ACK for ``command`` with MAV_RESULT ``result``, addressed to the sender."""
        return self._pack(self._mav.command_ack_encode(
            int(command), _u8(result, "result"), 0, 0, _u8(target_system, "target_system"),
            _u8(target_component, "target_component")))

    def local_position_ned(self, time_boot_ms: int, position_m: Sequence[float] | FloatArray,
                           velocity_m_s: Sequence[float] | FloatArray) -> bytes:
        """LOCAL_POSITION_NED (autopilot side): position m and velocity m/s, NED."""
        return self._pack(self._mav.local_position_ned_encode(
            int(time_boot_ms) & 0xFFFFFFFF, *_vec(position_m, "position"),
            *_vec(velocity_m_s, "velocity")))

    def attitude(self, time_boot_ms: int, roll_rad: float, pitch_rad: float, yaw_rad: float,
                 rates_rad_s: Sequence[float] = (0.0, 0.0, 0.0)) -> bytes:
        """ATTITUDE (autopilot side): roll, pitch, yaw rad and body rates rad/s."""
        return self._pack(self._mav.attitude_encode(
            int(time_boot_ms) & 0xFFFFFFFF, _num(roll_rad, "roll"), _num(pitch_rad, "pitch"),
            _num(yaw_rad, "yaw"), *_vec(rates_rad_s, "rates")))

    def sys_status(self, voltage_mv: int, battery_remaining_pct: int, load_permille: int = 100,
                   sensors: int = 0, health: int | None = None) -> bytes:
        """SYS_STATUS (autopilot side): ``sensors`` present and enabled, ``health`` healthy
        (default: ``sensors``; MAV_SYS_STATUS_SENSOR bits, MAV_SYS_STATUS_PREARM_CHECK
        among them), battery and load."""
        healthy = sensors if health is None else health
        return self._pack(self._mav.sys_status_encode(
            sensors, sensors, healthy, int(load_permille), int(voltage_mv), -1,
            int(battery_remaining_pct), 0, 0, 0, 0, 0, 0))

    def autopilot_version(self, capabilities: int, flight_sw_version: int, uid: int) -> bytes:
        """AUTOPILOT_VERSION (autopilot side): MAV_PROTOCOL_CAPABILITY bits, the version as
        both autopilots pack it (major << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE)
        and a 64-bit hardware id; custom versions, vendor and product zero."""
        if not 0 <= int(flight_sw_version) < 2**32 or not 0 <= int(uid) < 2**64:
            raise LocalProtocolError("AUTOPILOT_VERSION: version must be uint32, uid uint64")
        zeros = [0] * 8
        return self._pack(self._mav.autopilot_version_encode(
            int(capabilities) & (2**64 - 1), int(flight_sw_version), 0, 0, 0, zeros, zeros,
            zeros, 0, 0, int(uid)))

    def home_position(self, time_usec: int, lat_deg: float, lon_deg: float, alt_amsl_m: float,
                      position_m: Sequence[float] | FloatArray, yaw_rad: float = 0.0) -> bytes:
        """HOME_POSITION (autopilot side): geodetic (degE7, mm) and local NED position (m) of
        home, the heading there as a quaternion; approach vector zero (PX4 ``HOME_POSITION.hpp``)."""
        half = 0.5 * _num(yaw_rad, "yaw")
        q = (math.cos(half), 0.0, 0.0, math.sin(half))
        return self._pack(self._mav.home_position_encode(
            round(_num(lat_deg, "lat") * 1e7), round(_num(lon_deg, "lon") * 1e7),
            round(_num(alt_amsl_m, "alt") * 1000.0), *_vec(position_m, "home position"), q,
            0.0, 0.0, 0.0, int(time_usec) & (2**64 - 1)))

    def global_position_int(self, time_boot_ms: int, lat_deg: float, lon_deg: float,
                            alt_amsl_m: float, relative_alt_m: float,
                            velocity_m_s: Sequence[float] | FloatArray, heading_rad: float) -> bytes:
        """GLOBAL_POSITION_INT (autopilot side): degE7, mm, cm/s NED, heading in cdeg 0..35999."""
        vx, vy, vz = (round(100.0 * c) for c in _vec(velocity_m_s, "velocity"))
        hdg = round(math.degrees(_num(heading_rad, "heading")) * 100.0) % 36000
        return self._pack(self._mav.global_position_int_encode(
            int(time_boot_ms) & 0xFFFFFFFF, round(_num(lat_deg, "lat") * 1e7),
            round(_num(lon_deg, "lon") * 1e7), round(_num(alt_amsl_m, "alt") * 1000.0),
            round(_num(relative_alt_m, "relative_alt") * 1000.0),
            *(max(-32768, min(32767, c)) for c in (vx, vy, vz)), hdg))

    def extended_sys_state(self, landed_state: int, vtol_state: int = 0) -> bytes:
        """EXTENDED_SYS_STATE (autopilot side): MAV_LANDED_STATE (MAVSDK's ``in_air`` reads it)."""
        return self._pack(self._mav.extended_sys_state_encode(_u8(vtol_state, "vtol_state"),
                                                              _u8(landed_state, "landed_state")))

    def gimbal_device_attitude_status(self, time_boot_ms: int, pitch_rad: float, yaw_rad: float,
                                      flags: int) -> bytes:
        """GIMBAL_DEVICE_ATTITUDE_STATUS (autopilot side): earth-frame pitch, yaw as quaternion."""
        q = ev.pitch_yaw_to_quaternion(_num(pitch_rad, "pitch"), _num(yaw_rad, "yaw"))
        nan = float("nan")
        return self._pack(self._mav.gimbal_device_attitude_status_encode(
            0, 0, int(time_boot_ms) & 0xFFFFFFFF, int(flags), q, nan, nan, nan, 0))
