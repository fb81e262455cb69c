"""The mock's streamed telemetry field by field, decoded with plain pymavlink (survivors of a
mutmut 3.10 run of sim.autopilot.mock, 2026-12-16; docs/testing.md).

Expected values from the MAVLink definitions (common.xml: GLOBAL_POSITION_INT ``relative_alt``
is the altitude above home in mm, ``vx vy vz`` ground speed in cm/s NED, ``hdg`` the heading in
cdeg 0..35999; LOCAL_POSITION_NED in m and m/s; ATTITUDE in rad) and from ArduPilot, whose
relative altitude is the current altitude less home's in the same frame (an offset of the
reported local frame, like an EKF origin away from home, shifts both alike).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from tests.conftest import PERFECT_VEHICLE
from tests.unit.sim.autopilot.autopilot_harness import DT, Harness


def _last(h: Harness, seconds: float, kind: str) -> Any:
    parser = mav.MAVLink(None)
    out = []
    for _ in range(round(seconds / DT)):
        h.ap.step(DT)
        for frame in h.ap.drain()[0]:
            out += [m for m in parser.parse_buffer(frame) or [] if m.get_type() == kind]
    assert out, f"no {kind}"
    return out[-1]


def test_global_position_int_velocity_heading_and_height_above_home() -> None:
    h = Harness()
    ap = h.ap
    home_z = float(ap.home_m[2])
    ap.state = replace(ap.state, position_m=ap.state.position_m + np.array([0.0, 0.0, -2.0]),
                       velocity_m_s=np.array([1.0, -0.5, 0.0]), heading_rad=math.radians(120.0))
    ap.target = replace(ap.target, kind="accel")  # keep flying that velocity

    msg = _last(h, 0.25, "GLOBAL_POSITION_INT")

    assert (msg.vx, msg.vy, msg.vz) == (100, -50, 0)
    assert msg.hdg == 12000
    z = float(ap.state.position_m[2])
    assert msg.relative_alt == pytest.approx((home_z - z) * 1000.0, abs=1)  # about 2 m up
    assert msg.relative_alt == pytest.approx(2000, abs=5)


def test_relative_altitude_is_not_shifted_by_the_report_offset() -> None:
    h = Harness(vehicle={**PERFECT_VEHICLE, "position_report_offset_m": [100.0, -50.0, 3.0]})

    msg = _last(h, 0.3, "GLOBAL_POSITION_INT")
    home = _last_home(h)

    assert msg.relative_alt == 0  # airborne start: it is where home is
    # The offset shifts the reported position and home alike.
    assert (msg.lat, msg.lon, msg.alt) == (home.latitude, home.longitude, home.altitude)
    lpn = _last(h, 0.3, "LOCAL_POSITION_NED")
    assert (home.x, home.y, home.z) == pytest.approx((lpn.x, lpn.y, lpn.z), abs=1e-3)
    assert (home.x, home.y, home.z) == pytest.approx((112.0, -44.0, -15.0))  # start + offset


def _last_home(h: Harness) -> Any:
    h.send(h.gcs.command_long(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, (mav.MAVLINK_MSG_ID_HOME_POSITION,)))
    return _last(h, DT, "HOME_POSITION")


def _pitch_yaw(q: list[float]) -> tuple[float, float]:
    """ZYX Euler pitch and yaw of a quaternion (w, x, y, z) (MAVLink's attitude convention)."""
    w, x, y, z = q
    return (math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x)))),
            math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def test_gimbal_status_reports_the_earth_frame_attitude_and_says_so() -> None:
    # common.xml GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME: the quaternion's yaw is from north
    # (the mock's gimbal holds an earth-frame yaw, YAW_LOCK).
    h = Harness()
    h.ap.state = replace(h.ap.state, heading_rad=1.2)
    g = h.ap.gimbal
    g.pitch_rad, g.yaw_rad, g.target_pitch_rad, g.target_yaw_rad = -0.4, 0.7, -0.4, 0.7

    msg = _last(h, 0.5, "GIMBAL_DEVICE_ATTITUDE_STATUS")

    assert msg.flags & mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
    assert msg.flags & mav.GIMBAL_DEVICE_FLAGS_YAW_LOCK
    assert not msg.flags & mav.GIMBAL_DEVICE_FLAGS_YAW_IN_VEHICLE_FRAME
    pitch, yaw = _pitch_yaw(list(msg.q))
    assert (pitch, yaw) == pytest.approx((-0.4, 0.7), abs=1e-6)


def test_attitude_reports_the_heading_and_the_tilt_of_the_push() -> None:
    # A multicopter tilts toward its horizontal acceleration: nose down to push forward.
    h = Harness()
    h.ap.state = replace(h.ap.state, heading_rad=math.radians(90.0))  # nose east
    for _ in range(10):
        h.accel([0.0, 2.0, 0.0])  # east: forward
        h.run(0.1)

    msg = _last(h, 0.25, "ATTITUDE")

    assert msg.yaw == pytest.approx(math.radians(90.0), abs=1e-6)
    assert msg.pitch == pytest.approx(-math.atan2(2.0, 9.80665), abs=0.01)
    assert msg.roll == pytest.approx(0.0, abs=1e-6)
    assert (h.ap.t_s - 0.25) * 1000.0 <= msg.time_boot_ms <= h.ap.t_s * 1000.0  # 4 Hz stream


def test_home_position_is_stamped_in_microseconds_since_boot() -> None:
    h = Harness()
    h.ap.t_s = 100.0

    home = _last_home(h)

    assert home.time_usec == 100_000_000


def test_sys_status_battery_reads_empty_after_ten_hours_not_below() -> None:
    h = Harness()
    h.ap.t_s = 36000.0

    status = _last(h, 1.1, "SYS_STATUS")

    assert status.battery_remaining == 0


def _sys_status_at(t_s: float) -> Any:
    h = Harness()
    h.ap.t_s = t_s
    return _last(h, 1.1, "SYS_STATUS")


def test_sys_status_battery_starts_full_and_drains() -> None:
    # ArduCopter SITL's simulated battery starts full at SIM_BATT_VOLTAGE, 12.6 V (a 3S pack);
    # it drains as the vehicle flies and its voltage falls with it.
    full, minute, ten_minutes = (_sys_status_at(t) for t in (0.0, 60.0, 600.0))

    assert (full.battery_remaining, full.voltage_battery) == (100, 12600)
    assert 90 <= minute.battery_remaining <= 100
    assert ten_minutes.battery_remaining < minute.battery_remaining
    assert ten_minutes.voltage_battery < minute.voltage_battery <= 12600
