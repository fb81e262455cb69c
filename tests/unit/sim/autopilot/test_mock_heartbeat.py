"""The mock's HEARTBEAT as ArduCopter fills it (survivors of a mutmut 3.10 run of
sim.autopilot.mock, 2026-12-16; docs/testing.md), decoded with plain pymavlink.

ArduCopter ``GCS_MAVLink_Copter.cpp``: ``base_mode()`` is STABILIZE_ENABLED and
MANUAL_INPUT_ENABLED always, GUIDED_ENABLED in the modes that fly to targets (AUTO, RTL,
LOITER, GUIDED, CIRCLE, POSHOLD, BRAKE, SMART_RTL, ...), SAFETY_ARMED when armed, plus
CUSTOM_MODE_ENABLED (``GCS_Common.cpp`` ``send_heartbeat``); ``vehicle_system_status()`` is
MAV_STATE_STANDBY once landed (``land_complete``), else ACTIVE; HEARTBEAT at 1 Hz.
"""

from __future__ import annotations

from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from tests.unit.sim.autopilot.autopilot_harness import Harness

CUSTOM = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
STABILIZE = mav.MAV_MODE_FLAG_STABILIZE_ENABLED
MANUAL = mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
GUIDED = mav.MAV_MODE_FLAG_GUIDED_ENABLED
ARMED = mav.MAV_MODE_FLAG_SAFETY_ARMED


def _heartbeats(h: Harness, steps: int, dt_s: float) -> list[Any]:
    parser = mav.MAVLink(None)
    out = []
    for _ in range(steps):
        h.ap.step(dt_s)
        for frame in h.ap.drain()[0]:
            out += [m for m in parser.parse_buffer(frame) or [] if m.get_type() == "HEARTBEAT"]
    return out


@pytest.mark.parametrize(("mode", "guided"), [("GUIDED", True), ("LOITER", True), ("RTL", True),
                                              ("BRAKE", True), ("LAND", False)])
def test_heartbeat_base_mode_of_an_armed_vehicle_in_the_air(mode: str, guided: bool) -> None:
    h = Harness()
    h.ap.request_mode(mode)

    hb = _heartbeats(h, 2, 0.005)[-1]

    assert hb.base_mode == CUSTOM | STABILIZE | MANUAL | ARMED | (GUIDED if guided else 0)
    assert hb.system_status == mav.MAV_STATE_ACTIVE


def test_heartbeat_of_a_disarmed_vehicle_on_the_ground() -> None:
    h = Harness(start_airborne=False)

    hb = _heartbeats(h, 2, 0.005)[-1]

    assert hb.base_mode == CUSTOM | STABILIZE | MANUAL  # STABILIZE mode: no GUIDED flag
    assert hb.custom_mode == 0
    assert hb.system_status == mav.MAV_STATE_STANDBY


def test_heartbeat_stays_1_hz_when_the_step_divides_the_second() -> None:
    # Steps of 0.5 s (exact in binary): a beat at 0.5, 1.5 and 2.5 s, one a second.
    h = Harness()

    assert len(_heartbeats(h, 6, 0.5)) == 3
