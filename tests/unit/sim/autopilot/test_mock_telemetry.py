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
    assert msg.alt == home.altitude


def _last_home(h: Harness) -> Any:
    h.send(h.gcs.command_long(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, (mav.MAVLINK_MSG_ID_HOME_POSITION,)))
    return _last(h, DT, "HOME_POSITION")
