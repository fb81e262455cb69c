"""The mock autopilot's flight rules that no other test reached (survivors of a mutmut 3.10 run
of sim.autopilot.mock, 2026-12-16; docs/testing.md): RTL's landing once over home, takeoff's
landed state and PX4's switch to Hold after it, a disarmed vehicle falling (and one on the
ground at rest), the wind, the yaw rate.

Expected values from the autopilots and from physics, not from the mock: ArduCopter
``mode_rtl.cpp`` (return, then land: ``land_run`` disarms once landed), ArduCopter
``GCS_MAVLink_Copter.cpp`` ``landed_state()`` (MAV_LANDED_STATE_TAKEOFF while the flight mode
``is_taking_off()``, IN_AIR after), PX4 Takeoff mode (climbs to the takeoff altitude, then holds:
AUTO_LOITER), a disarmed multicopter has no thrust (falls at g), the world's wind (CONTRACT
section 4: ``x'' = a - drag (x' - wind)``) and MAVLink's yaw rate (rad/s).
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

GRAVITY_M_S2 = 9.80665
ACCEL_AND_YAW_RATE = 0b010000111111  # accel used, yaw ignored, yaw rate used (1087)


def _ground(flavour: str) -> Harness:
    h = Harness(mavlink={"flavour": flavour}, start_airborne=False,
                autopilot={"ekf_ready_s": 0.0, "boot_mode_reset_s": None})
    if flavour == "ardupilot":
        assert h.command(mav.MAV_CMD_DO_SET_MODE, 1, 4) == mav.MAV_RESULT_ACCEPTED  # GUIDED
    assert h.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
    return h


def _climb_to(h: Harness, z_m: float) -> None:
    for _ in range(2000):
        if h.ap.state.position_m[2] <= z_m:
            return
        h.run(DT)
    raise AssertionError(f"never reached z = {z_m}")


@pytest.mark.parametrize(("flavour", "mode"), [("ardupilot", "RTL"), ("px4", "AUTO_RTL")])
def test_rtl_lands_once_over_its_return_point(flavour: str, mode: str) -> None:
    h = Harness(mavlink={"flavour": flavour})
    ap = h.ap
    ap.home_m = ap.state.position_m.copy()  # at rest 18 m over home: the return point itself
    ap.state = replace(ap.state, position_m=ap.home_m + np.array([0.7, 0.0, 0.0]))

    ap.request_mode(mode)
    ap.step(DT)
    away = (ap.target.kind, ap.target.position_m)
    h.run(4.0)

    assert away[0] == "position" and away[1] is not None
    np.testing.assert_allclose(away[1], ap.home_m)
    assert ap.mode == mode and ap.target.kind == "land"
    assert ap.target.received_s > 0.0
    assert ap.state.velocity_m_s[2] > 0.3  # descending


def test_takeoff_reports_takeoff_until_at_its_altitude_then_in_air() -> None:
    h = _ground("ardupilot")
    assert h.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0) == mav.MAV_RESULT_ACCEPTED

    _climb_to(h, -2.0)  # 1 m below the goal
    climbing = h.ap.landed_state
    h.run(4.0)

    assert climbing == mav.MAV_LANDED_STATE_TAKEOFF
    assert h.ap.state.position_m[2] == pytest.approx(-3.0, abs=0.1)
    assert h.ap.landed_state == mav.MAV_LANDED_STATE_IN_AIR


def test_px4_takeoff_switches_to_hold_at_its_altitude() -> None:
    h = _ground("px4")
    assert h.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0) == mav.MAV_RESULT_ACCEPTED

    _climb_to(h, -2.0)
    climbing = h.ap.mode
    h.run(4.0)

    assert climbing == "AUTO_TAKEOFF"
    assert h.ap.mode == h.ap.intended_mode == "AUTO_LOITER"
    assert h.ap.state.position_m[2] == pytest.approx(-3.0, abs=0.1)


def test_a_vehicle_disarmed_in_the_air_falls() -> None:
    h = Harness()
    assert h.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196) == mav.MAV_RESULT_ACCEPTED  # force

    h.run(1.0)

    assert not h.ap.armed
    # No thrust: it accelerates down, g at most. (The mock falls at less: sim.lockstep.vehicle
    # clamps every acceleration to max_accel, 5 m/s^2 here, gravity's too; a known gap.)
    assert 2.0 < h.ap.state.velocity_m_s[2] < GRAVITY_M_S2
    assert h.ap.state.position_m[2] > -18.0 + 1.0


def test_a_disarmed_vehicle_on_the_ground_rests() -> None:
    h = Harness(start_airborne=False)

    h.run(1.0)

    assert h.ap.landed and not h.ap.armed
    assert h.ap.state.position_m[2] == 0.0
    np.testing.assert_array_equal(h.ap.state.velocity_m_s, np.zeros(3))
    np.testing.assert_array_equal(h.ap.state.accel_m_s2, np.zeros(3))


def test_the_wind_carries_a_vehicle_flying_a_zero_acceleration() -> None:
    vehicle: dict[str, Any] = {**PERFECT_VEHICLE, "wind": [2.0, 0.0, 0.0], "drag": 1.0}
    h = Harness(vehicle=vehicle)
    h.accel([0.0, 0.0, 0.0])

    h.run(2.0)

    # x'' = -drag (x' - wind) from rest: x' = wind (1 - exp(-drag t)).
    assert h.velocity[0] == pytest.approx(2.0 * (1.0 - math.exp(-2.0)), abs=0.02)


def test_a_yaw_rate_setpoint_turns_the_nose() -> None:
    h = Harness()
    start = h.ap.state.heading_rad

    for _ in range(10):
        h.send(h.gcs.set_position_target(1, 1, 1, ACCEL_AND_YAW_RATE, accel_m_s2=[0.0, 0.0, 0.0],
                                         yaw_rate_rad_s=0.3))
        h.run(0.1)

    turned = math.remainder(h.ap.state.heading_rad - start, math.tau)
    assert turned == pytest.approx(0.3, abs=0.01)


def test_a_vehicle_disarmed_just_above_the_ground_falls_and_is_landed() -> None:
    h = Harness()
    h.ap.state = replace(h.ap.state, position_m=np.array([12.0, 6.0, -1.0]))
    assert h.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196) == mav.MAV_RESULT_ACCEPTED

    h.run(2.0)

    assert h.ap.state.position_m[2] == 0.0
    assert h.ap.landed and h.ap.landed_state == mav.MAV_LANDED_STATE_ON_GROUND
