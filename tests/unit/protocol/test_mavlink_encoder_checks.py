"""Every argument check of the MAVLink encoders names the argument it refused, and the defaults
and wide fields that the earlier tests left open (survivors of the mutmut 3.10 run of
2026-12-16, docs/testing.md).

Frames are decoded by a bare pymavlink parser; the units are common.xml's: SET_MESSAGE_INTERVAL
param2 in microseconds, HOME_POSITION time_usec a uint64, AUTOPILOT_VERSION capabilities a
uint64 of MAV_PROTOCOL_CAPABILITY bits (bit 0 MISSION_FLOAT).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.errors import LocalProtocolError
from companion.protocol.mavlink_codec import MavlinkCodec

NAN, INF = math.nan, math.inf
Z3 = (0.0, 0.0, 0.0)


def decode(frame: bytes) -> Any:
    msgs = mav.MAVLink(None).parse_buffer(frame)
    assert msgs is not None and len(msgs) == 1
    return msgs[0]


CHECKS: list[tuple[str, Callable[[MavlinkCodec], bytes], str]] = [
    ("command_ack result", lambda tx: tx.command_ack(76, 256), r"^result must be 0\.\.255, got 256$"),
    ("command_ack target_system", lambda tx: tx.command_ack(76, 0, 256, 0),
     r"^target_system must be 0\.\.255, got 256$"),
    ("command_ack target_component", lambda tx: tx.command_ack(76, 0, 1, 256),
     r"^target_component must be 0\.\.255, got 256$"),
    ("command_long target_system", lambda tx: tx.command_long(300, 1, 31000),
     r"^target_system must be 0\.\.255, got 300$"),
    ("set_mode_message target_system", lambda tx: tx.set_mode_message(256, 0, 0),
     r"^target_system must be 0\.\.255, got 256$"),
    ("set_message_interval interval", lambda tx: tx.set_message_interval(1, 1, 32, INF),
     r"^interval must be a finite float32, got inf$"),
    ("set_position_target position",
     lambda tx: tx.set_position_target(1, 1, 1, 0, position_m=(NAN, 0.0, 0.0)),
     r"^position must be a finite float32, got nan$"),
    ("set_position_target velocity",
     lambda tx: tx.set_position_target(1, 1, 1, 0, velocity_m_s=(0.0, INF, 0.0)),
     r"^velocity must be a finite float32, got inf$"),
    ("set_position_target target_system", lambda tx: tx.set_position_target(256, 1, 1, 0),
     r"^target_system must be 0\.\.255, got 256$"),
    ("set_position_target target_component", lambda tx: tx.set_position_target(1, 256, 1, 0),
     r"^target_component must be 0\.\.255, got 256$"),
    ("global_position_int velocity",
     lambda tx: tx.global_position_int(0, 0.0, 0.0, 0.0, 0.0, (NAN, 0.0, 0.0), 0.0),
     r"^velocity must be a finite float32, got nan$"),
    ("global_position_int heading",
     lambda tx: tx.global_position_int(0, 0.0, 0.0, 0.0, 0.0, Z3, NAN),
     r"^heading must be a finite float32, got nan$"),
    ("global_position_int lat", lambda tx: tx.global_position_int(0, INF, 0.0, 0.0, 0.0, Z3, 0.0),
     r"^lat must be a finite float32, got inf$"),
    ("global_position_int lon", lambda tx: tx.global_position_int(0, 0.0, INF, 0.0, 0.0, Z3, 0.0),
     r"^lon must be a finite float32, got inf$"),
    ("global_position_int alt", lambda tx: tx.global_position_int(0, 0.0, 0.0, INF, 0.0, Z3, 0.0),
     r"^alt must be a finite float32, got inf$"),
    ("global_position_int relative_alt",
     lambda tx: tx.global_position_int(0, 0.0, 0.0, 0.0, NAN, Z3, 0.0),
     r"^relative_alt must be a finite float32, got nan$"),
    ("home_position lat", lambda tx: tx.home_position(0, NAN, 0.0, 0.0, Z3),
     r"^lat must be a finite float32, got nan$"),
    ("home_position lon", lambda tx: tx.home_position(0, 0.0, NAN, 0.0, Z3),
     r"^lon must be a finite float32, got nan$"),
    ("home_position alt", lambda tx: tx.home_position(0, 0.0, 0.0, NAN, Z3),
     r"^alt must be a finite float32, got nan$"),
    ("home_position yaw", lambda tx: tx.home_position(0, 0.0, 0.0, 0.0, Z3, yaw_rad=INF),
     r"^yaw must be a finite float32, got inf$"),
    ("attitude pitch", lambda tx: tx.attitude(0, 0.0, NAN, 0.0),
     r"^pitch must be a finite float32, got nan$"),
    ("attitude yaw", lambda tx: tx.attitude(0, 0.0, 0.0, INF), r"^yaw must be a finite float32, got inf$"),
    ("attitude rates", lambda tx: tx.attitude(0, 0.0, 0.0, 0.0, (0.0, NAN, 0.0)),
     r"^rates must be a finite float32, got nan$"),
    ("gimbal_device_attitude_status pitch",
     lambda tx: tx.gimbal_device_attitude_status(0, NAN, 0.0, 0),
     r"^pitch must be a finite float32, got nan$"),
    ("gimbal_device_attitude_status yaw",
     lambda tx: tx.gimbal_device_attitude_status(0, 0.0, INF, 0),
     r"^yaw must be a finite float32, got inf$"),
    ("home_position position", lambda tx: tx.home_position(0, 0.0, 0.0, 0.0, (0.0, 0.0, NAN)),
     r"^home position must be a finite float32, got nan$"),
]


@pytest.mark.parametrize(("call", "reason"), [(c, r) for _, c, r in CHECKS],
                         ids=[name for name, _, _ in CHECKS])
def test_each_refused_argument_is_named(call: Callable[[MavlinkCodec], bytes], reason: str) -> None:
    with pytest.raises(LocalProtocolError, match=reason):
        call(MavlinkCodec(1, 191))


def test_defaults_time_zero_and_confirmation_zero() -> None:
    tx = MavlinkCodec(1, 191)

    assert decode(tx.accel_setpoint(1, 1, (0.1, 0.2, 0.3))).time_boot_ms == 0
    assert decode(tx.velocity_setpoint(1, 1, Z3, Z3)).time_boot_ms == 0
    assert decode(tx.stop_setpoint(1, 1)).time_boot_ms == 0
    assert decode(tx.command_long(1, 1, 31000)).confirmation == 0


def test_message_interval_of_10_s_is_ten_million_microseconds() -> None:
    msg = decode(MavlinkCodec(1, 191).set_message_interval(1, 1, 32, 10.0))

    assert msg.param2 == 10_000_000.0  # exact in float32


def test_home_position_time_is_a_uint64() -> None:
    t_us = 1_765_540_000_123_456  # a 2025 UNIX time in microseconds

    assert decode(MavlinkCodec(1, 191).home_position(t_us, 0.0, 0.0, 0.0, Z3)).time_usec == t_us


def test_autopilot_version_zero_and_capability_bit_0() -> None:
    tx = MavlinkCodec(1, 191)
    mission_float = mav.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    assert mission_float == 1

    msg = decode(tx.autopilot_version(mission_float | 0x24, 0, 7))

    assert (msg.capabilities, msg.flight_sw_version, msg.uid) == (0x25, 0, 7)


def test_sys_status_defaults_and_error_counters() -> None:
    """No sensors unless given; drop rate and every error counter of common.xml zero."""
    msg = decode(MavlinkCodec(1, 191).sys_status(11000, 5))

    assert (msg.onboard_control_sensors_present, msg.onboard_control_sensors_enabled,
            msg.onboard_control_sensors_health) == (0, 0, 0)
    assert (msg.drop_rate_comm, msg.errors_comm, msg.errors_count1, msg.errors_count2,
            msg.errors_count3, msg.errors_count4) == (0,) * 6
