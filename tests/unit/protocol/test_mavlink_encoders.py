"""MAVLink encoders (companion/protocol/mavlink_encoders.py): every field of every message, as
the MAVLink common.xml defines it, and every argument check with its reason.

Frames are decoded by a bare pymavlink parser (not the codec under test), so the expected
values are the message definitions': units (degE7, mm, cm/s, cdeg, us), masks, ranges.
"""

from __future__ import annotations

import math
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.errors import LocalProtocolError
from companion.protocol.mavlink_codec import MavlinkCodec


def decode(frame: bytes) -> Any:
    """The frame as pymavlink's own parser reads it (one frame, CRC checked)."""
    parser = mav.MAVLink(None)
    msgs = parser.parse_buffer(frame)
    assert msgs is not None and len(msgs) == 1
    return msgs[0]


@pytest.fixture
def tx() -> MavlinkCodec:
    return MavlinkCodec(1, 191)


def test_heartbeat_fields_and_a_custom_mode_wrapped_to_uint32(tx: MavlinkCodec) -> None:
    msg = decode(tx.heartbeat(2, 3, 0x81, 2**32 + 5, 4))

    assert (msg.type, msg.autopilot, msg.base_mode, msg.custom_mode, msg.system_status) == \
        (2, 3, 0x81, 5, 4)
    assert (msg.get_srcSystem(), msg.get_srcComponent()) == (1, 191)


@pytest.mark.parametrize("value", [0, 255])
def test_u8_fields_take_0_and_255(tx: MavlinkCodec, value: int) -> None:
    msg = decode(tx.heartbeat(value, value, value, 0, value))

    assert (msg.type, msg.autopilot, msg.base_mode, msg.system_status) == (value,) * 4


@pytest.mark.parametrize(("args", "reason"), [
    ((256, 3, 0, 0, 4), r"^type must be 0\.\.255, got 256$"),
    ((-1, 3, 0, 0, 4), r"^type must be 0\.\.255, got -1$"),
    ((2, 256, 0, 0, 4), r"^autopilot must be 0\.\.255, got 256$"),
    ((2, 3, 256, 0, 4), r"^base_mode must be 0\.\.255, got 256$"),
    ((2, 3, 0, 0, 256), r"^system_status must be 0\.\.255, got 256$"),
])
def test_heartbeat_rejects_a_field_out_of_uint8(tx: MavlinkCodec, args: tuple[int, ...],
                                                reason: str) -> None:
    with pytest.raises(LocalProtocolError, match=reason):
        tx.heartbeat(*args)


def test_companion_heartbeat_is_an_active_onboard_controller(tx: MavlinkCodec) -> None:
    msg = decode(tx.companion_heartbeat())

    assert (msg.type, msg.autopilot, msg.base_mode, msg.custom_mode, msg.system_status) == (
        mav.MAV_TYPE_ONBOARD_CONTROLLER, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE)


def test_command_long_fills_missing_params_with_zero_and_keeps_nan(tx: MavlinkCodec) -> None:
    msg = decode(tx.command_long(5, 6, 176, (1.5, math.nan), confirmation=3))

    assert (msg.target_system, msg.target_component, msg.command, msg.confirmation) == \
        (5, 6, 176, 3)
    assert msg.param1 == 1.5 and math.isnan(msg.param2)
    assert [msg.param3, msg.param4, msg.param5, msg.param6, msg.param7] == [0.0] * 5


def test_command_long_takes_seven_params_and_refuses_eight(tx: MavlinkCodec) -> None:
    msg = decode(tx.command_long(1, 1, 31000, tuple(float(i) for i in range(1, 8))))

    assert [msg.param1, msg.param7] == [1.0, 7.0]
    with pytest.raises(LocalProtocolError, match=r"^COMMAND_LONG has 7 params, got 8$"):
        tx.command_long(1, 1, 31000, (0.0,) * 8)
    with pytest.raises(LocalProtocolError,
                       match=r"^param of command 31000 must be a finite float32, got inf$"):
        tx.command_long(1, 1, 31000, (math.inf,))
    with pytest.raises(LocalProtocolError, match=r"^confirmation must be 0\.\.255, got 256$"):
        tx.command_long(1, 1, 31000, (), confirmation=256)
    with pytest.raises(LocalProtocolError, match=r"^target_component must be 0\.\.255, got 300$"):
        tx.command_long(1, 300, 31000)


def test_float32_limit_is_3e38(tx: MavlinkCodec) -> None:
    msg = decode(tx.local_position_ned(0, [3.0e38, -3.0e38, 0.0], [0.0, 0.0, 0.0]))

    assert msg.x == pytest.approx(3.0e38, rel=1e-7) and msg.y == pytest.approx(-3.0e38, rel=1e-7)
    with pytest.raises(LocalProtocolError, match=r"^position must be a finite float32, got 3\.1e\+38$"):
        tx.local_position_ned(0, [3.1e38, 0.0, 0.0], [0.0, 0.0, 0.0])
    with pytest.raises(LocalProtocolError, match=r"^velocity must be a finite float32, got nan$"):
        tx.local_position_ned(0, [0.0, 0.0, 0.0], [0.0, 0.0, math.nan])
    with pytest.raises(LocalProtocolError, match=r"^velocity needs 3 numbers, got 2$"):
        tx.local_position_ned(0, [0.0, 0.0, 0.0], [0.0, 0.0])


def test_set_message_interval_in_microseconds_and_minus_one_to_stop(tx: MavlinkCodec) -> None:
    every = decode(tx.set_message_interval(1, 1, 32, 0.0333334))
    stop = decode(tx.set_message_interval(1, 1, 32, None))

    assert (every.command, every.param1, every.param2) == (511, 32.0, 33333.0)
    assert (stop.param1, stop.param2) == (32.0, -1.0)
    for bad in (0.0, -0.5, math.nan):
        with pytest.raises(LocalProtocolError, match=r"^message interval must be positive, got"):
            tx.set_message_interval(1, 1, 32, bad)


def test_set_position_target_every_field(tx: MavlinkCodec) -> None:
    msg = decode(tx.set_position_target(
        3, 4, mav.MAV_FRAME_LOCAL_OFFSET_NED, 0xFFFF, position_m=[1.0, 2.0, 3.0],
        velocity_m_s=[4.0, 5.0, 6.0], accel_m_s2=[7.0, 8.0, 9.0], yaw_rad=0.5,
        yaw_rate_rad_s=-0.75, time_boot_ms=2**32 + 9))

    assert (msg.target_system, msg.target_component, msg.coordinate_frame, msg.type_mask,
            msg.time_boot_ms) == (3, 4, mav.MAV_FRAME_LOCAL_OFFSET_NED, 0xFFFF, 9)
    assert [msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, msg.afx, msg.afy, msg.afz] == \
        [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]
    assert (msg.yaw, msg.yaw_rate) == (0.5, -0.75)


def test_set_position_target_defaults_are_zero(tx: MavlinkCodec) -> None:
    msg = decode(tx.set_position_target(1, 1, mav.MAV_FRAME_LOCAL_NED, 0))

    assert [msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, msg.afx, msg.afy, msg.afz, msg.yaw,
            msg.yaw_rate, msg.time_boot_ms, msg.type_mask] == [0.0] * 11 + [0, 0]


@pytest.mark.parametrize("mask", [-1, 0x10000])
def test_set_position_target_mask_is_a_uint16(tx: MavlinkCodec, mask: int) -> None:
    with pytest.raises(LocalProtocolError, match=rf"^type_mask must be a uint16, got {mask}$"):
        tx.set_position_target(1, 1, mav.MAV_FRAME_LOCAL_NED, mask)


def test_set_position_target_checks_yaw_and_frame(tx: MavlinkCodec) -> None:
    with pytest.raises(LocalProtocolError, match=r"^yaw must be a finite float32"):
        tx.set_position_target(1, 1, 1, 0, yaw_rad=math.nan)
    with pytest.raises(LocalProtocolError, match=r"^yaw rate must be a finite float32"):
        tx.set_position_target(1, 1, 1, 0, yaw_rate_rad_s=math.inf)
    with pytest.raises(LocalProtocolError, match=r"^frame must be 0\.\.255, got 256$"):
        tx.set_position_target(1, 1, 256, 0)
    with pytest.raises(LocalProtocolError, match=r"^acceleration needs 3 numbers, got 4$"):
        tx.set_position_target(1, 1, 1, 0, accel_m_s2=[0.0] * 4)


def test_accel_setpoint_masks_and_time(tx: MavlinkCodec) -> None:
    only = decode(tx.accel_setpoint(2, 3, [0.1, 0.2, 0.3], type_mask=3135, time_boot_ms=77))

    assert (only.target_system, only.target_component, only.coordinate_frame,
            only.type_mask, only.time_boot_ms) == (2, 3, mav.MAV_FRAME_LOCAL_NED, 3135, 77)
    assert [only.vx, only.vy, only.vz] == [0.0, 0.0, 0.0]
    with pytest.raises(LocalProtocolError, match=r"^acceleration setpoint mask must be one of "
                                                 r"\(1087, 3135\), got 1479$"):
        tx.accel_setpoint(1, 1, [0.0, 0.0, 0.0], type_mask=1479)


def test_velocity_setpoint_is_mask_1031_with_feed_forward(tx: MavlinkCodec) -> None:
    msg = decode(tx.velocity_setpoint(2, 3, [1.0, -2.0, 0.5], [0.25, 0.0, -0.25],
                                      time_boot_ms=88))

    # 1031 = 0b0100_0000_0111: position (bits 0-2) and yaw (bit 10) ignored.
    assert (msg.type_mask, msg.coordinate_frame, msg.target_system, msg.target_component,
            msg.time_boot_ms) == (1031, mav.MAV_FRAME_LOCAL_NED, 2, 3, 88)
    assert [msg.vx, msg.vy, msg.vz, msg.afx, msg.afy, msg.afz] == [1.0, -2.0, 0.5, 0.25, 0.0, -0.25]
    assert [msg.x, msg.y, msg.z, msg.yaw_rate] == [0.0] * 4


def test_stop_setpoint_is_zero_velocity_mask_1479(tx: MavlinkCodec) -> None:
    msg = decode(tx.stop_setpoint(2, 3, time_boot_ms=99))

    assert (msg.type_mask, msg.coordinate_frame, msg.target_system, msg.target_component,
            msg.time_boot_ms) == (1479, mav.MAV_FRAME_LOCAL_NED, 2, 3, 99)
    assert [msg.vx, msg.vy, msg.vz, msg.yaw_rate] == [0.0] * 4


def test_gimbal_pitch_yaw_params(tx: MavlinkCodec) -> None:
    msg = decode(tx.gimbal_pitch_yaw(2, 3, math.radians(10.0), math.radians(-90.0), flags=12))

    assert (msg.target_system, msg.target_component, msg.command) == (2, 3, 1000)
    assert msg.param1 == pytest.approx(10.0) and msg.param2 == pytest.approx(-90.0)
    assert math.isnan(msg.param3) and math.isnan(msg.param4)
    assert (msg.param5, msg.param6, msg.param7) == (12.0, 0.0, 0.0)
    with pytest.raises(LocalProtocolError, match=r"^pitch must be a finite float32"):
        tx.gimbal_pitch_yaw(1, 1, math.nan, 0.0)
    with pytest.raises(LocalProtocolError, match=r"^yaw must be a finite float32"):
        tx.gimbal_pitch_yaw(1, 1, 0.0, math.inf)


@pytest.mark.parametrize(("flavour", "mode", "params"), [
    # px4_custom_mode.h: AUTO (main 4) with sub mode LAND 6; ArduCopter mode.h: LAND 9.
    ("px4", "AUTO_LAND", (1.0, 4.0, 6.0)),
    ("px4", "POSCTL", (1.0, 3.0, 0.0)),
    ("ardupilot", "LAND", (1.0, 9.0, 0.0)),
])
def test_set_mode_params(tx: MavlinkCodec, flavour: Any, mode: str,
                         params: tuple[float, ...]) -> None:
    msg = decode(tx.set_mode(2, 3, flavour, mode))

    assert (msg.target_system, msg.target_component, msg.command) == (2, 3, 176)
    assert (msg.param1, msg.param2, msg.param3) == params
    assert (msg.param4, msg.param5, msg.param6, msg.param7) == (0.0,) * 4


def test_set_mode_unknown_name_says_which(tx: MavlinkCodec) -> None:
    with pytest.raises(LocalProtocolError, match=r"^unknown px4 mode 'GUIDED'$"):
        tx.set_mode(1, 1, "px4", "GUIDED")


def test_set_mode_message_fields(tx: MavlinkCodec) -> None:
    msg = decode(tx.set_mode_message(4, 0x81, 2**32 + 6))

    assert (msg.target_system, msg.base_mode, msg.custom_mode) == (4, 0x81, 6)
    with pytest.raises(LocalProtocolError, match=r"^base_mode must be 0\.\.255, got 256$"):
        tx.set_mode_message(4, 256, 0)


def test_statustext_holds_exactly_50_bytes(tx: MavlinkCodec) -> None:
    msg = decode(tx.statustext(mav.MAV_SEVERITY_WARNING, "y" * 50))

    assert (msg.severity, msg.text) == (mav.MAV_SEVERITY_WARNING, "y" * 50)
    with pytest.raises(LocalProtocolError, match=r"^STATUSTEXT holds 50 bytes, got 51$"):
        tx.statustext(6, "y" * 49 + "\u00e9")  # 49 + 2 UTF-8 bytes
    with pytest.raises(LocalProtocolError, match=r"^severity must be 0\.\.255, got 256$"):
        tx.statustext(256, "x")


def test_command_ack_fields(tx: MavlinkCodec) -> None:
    msg = decode(tx.command_ack(400, mav.MAV_RESULT_TEMPORARILY_REJECTED, 255, 190))
    to_all = decode(tx.command_ack(22, 0))

    assert (msg.command, msg.result, msg.progress, msg.result_param2, msg.target_system,
            msg.target_component) == (400, mav.MAV_RESULT_TEMPORARILY_REJECTED, 0, 0, 255, 190)
    assert (to_all.target_system, to_all.target_component) == (0, 0)


def test_local_position_ned_fields(tx: MavlinkCodec) -> None:
    msg = decode(tx.local_position_ned(2**32 + 1500, [1.0, 2.0, -3.0], [0.5, -0.25, 0.125]))

    assert msg.time_boot_ms == 1500
    assert [msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz] == [1.0, 2.0, -3.0, 0.5, -0.25, 0.125]


def test_attitude_fields(tx: MavlinkCodec) -> None:
    msg = decode(tx.attitude(2**32 + 40, 0.125, -0.25, 0.5, (0.0625, -0.5, 1.0)))
    level = decode(tx.attitude(0, 0.0, 0.0, 0.0))

    assert (msg.time_boot_ms, msg.roll, msg.pitch, msg.yaw) == (40, 0.125, -0.25, 0.5)
    assert (msg.rollspeed, msg.pitchspeed, msg.yawspeed) == (0.0625, -0.5, 1.0)
    assert (level.rollspeed, level.pitchspeed, level.yawspeed) == (0.0, 0.0, 0.0)
    with pytest.raises(LocalProtocolError, match=r"^roll must be a finite float32"):
        tx.attitude(0, math.nan, 0.0, 0.0)


def test_sys_status_fields(tx: MavlinkCodec) -> None:
    msg = decode(tx.sys_status(12400, 80, load_permille=250, sensors=0x2F, health=0x0F))
    healthy = decode(tx.sys_status(11000, 5, sensors=0x30))

    assert (msg.onboard_control_sensors_present, msg.onboard_control_sensors_enabled,
            msg.onboard_control_sensors_health) == (0x2F, 0x2F, 0x0F)
    assert (msg.load, msg.voltage_battery, msg.current_battery, msg.battery_remaining) == \
        (250, 12400, -1, 80)
    assert (msg.drop_rate_comm, msg.errors_comm) == (0, 0)
    assert healthy.onboard_control_sensors_health == 0x30 and healthy.load == 100


def test_autopilot_version_fields_and_ranges(tx: MavlinkCodec) -> None:
    version = (4 << 24) | (7 << 16) | (2 << 8)
    msg = decode(tx.autopilot_version(2**64 + 0x24, version, 2**64 - 1))

    assert (msg.capabilities, msg.flight_sw_version, msg.uid) == (0x24, version, 2**64 - 1)
    assert (msg.middleware_sw_version, msg.os_sw_version, msg.board_version,
            msg.vendor_id, msg.product_id) == (0, 0, 0, 0, 0)
    assert list(msg.flight_custom_version) == [0] * 8
    assert decode(tx.autopilot_version(0, 2**32 - 1, 0)).flight_sw_version == 2**32 - 1
    for bad in ((2**32, 0), (-1, 0), (0, 2**64), (0, -1)):
        with pytest.raises(LocalProtocolError,
                           match=r"^AUTOPILOT_VERSION: version must be uint32, uid uint64$"):
            tx.autopilot_version(0, *bad)


def test_home_position_units_and_heading_quaternion(tx: MavlinkCodec) -> None:
    msg = decode(tx.home_position(2**64 + 123, 47.3977419, 8.5455938, 488.25, [1.5, -2.0, -0.5],
                                  yaw_rad=math.pi / 2))

    assert (msg.latitude, msg.longitude, msg.altitude) == (473977419, 85455938, 488250)
    assert [msg.x, msg.y, msg.z] == [1.5, -2.0, -0.5]
    half = math.sqrt(0.5)  # a 90 deg yaw about down: (cos 45 deg, 0, 0, sin 45 deg)
    assert list(msg.q) == pytest.approx([half, 0.0, 0.0, half], abs=1e-7)
    assert [msg.approach_x, msg.approach_y, msg.approach_z] == [0.0, 0.0, 0.0]
    assert msg.time_usec == 123
    level = decode(tx.home_position(0, 0.0, 0.0, 0.0, [0.0, 0.0, 0.0]))
    assert list(level.q) == [1.0, 0.0, 0.0, 0.0]


def test_global_position_int_units_clamps_and_heading(tx: MavlinkCodec) -> None:
    msg = decode(tx.global_position_int(2**32 + 500, -33.5, 151.25, 120.5, 20.25,
                                        [1.234, -400.0, 400.0], math.radians(-90.0)))

    assert (msg.time_boot_ms, msg.lat, msg.lon, msg.alt, msg.relative_alt) == \
        (500, -335000000, 1512500000, 120500, 20250)
    # cm/s in an int16: 1.234 m/s -> 123, +-400 m/s clamped to the int16 range.
    assert (msg.vx, msg.vy, msg.vz) == (123, -32768, 32767)
    assert msg.hdg == 27000  # cdeg in 0..35999: -90 deg is 270 deg
    north = decode(tx.global_position_int(0, 0.0, 0.0, 0.0, 0.0, [0.0, 0.0, 0.0], 2 * math.pi))
    assert north.hdg == 0


def test_extended_sys_state_fields(tx: MavlinkCodec) -> None:
    msg = decode(tx.extended_sys_state(mav.MAV_LANDED_STATE_LANDING, vtol_state=3))
    default = decode(tx.extended_sys_state(mav.MAV_LANDED_STATE_IN_AIR))

    assert (msg.landed_state, msg.vtol_state) == (mav.MAV_LANDED_STATE_LANDING, 3)
    assert default.vtol_state == 0
    with pytest.raises(LocalProtocolError, match=r"^landed_state must be 0\.\.255, got 256$"):
        tx.extended_sys_state(256)
    with pytest.raises(LocalProtocolError, match=r"^vtol_state must be 0\.\.255, got 256$"):
        tx.extended_sys_state(1, 256)


def test_gimbal_device_attitude_status_fields(tx: MavlinkCodec) -> None:
    msg = decode(tx.gimbal_device_attitude_status(2**32 + 60, 0.0, math.pi / 2, 44))

    assert (msg.time_boot_ms, msg.flags, msg.target_system, msg.target_component) == (60, 44, 0, 0)
    half = math.sqrt(0.5)
    assert list(msg.q) == pytest.approx([half, 0.0, 0.0, half], abs=1e-7)
    assert all(math.isnan(c) for c in (msg.angular_velocity_x, msg.angular_velocity_y,
                                       msg.angular_velocity_z))
    assert msg.failure_flags == 0
