"""Mock autopilot in process: px4 offboard rules, world faults, report offset, bad input."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.protocol import mavlink_events as ev
from companion.protocol.mavlink_codec import MavlinkCodec
from tests.unit.sim.autopilot.autopilot_harness import DT, Harness, engage_offboard, moving_north

# PX4 SITL, main of 2026-03, SIH quad, no RC (CONTRACT section 6): airborne in Hold; OFFBOARD
# accepted after ONE setpoint; with no stream after it, OFFBOARD left 1.07 s later for AUTO_RTL.
PX4_HOLD = (4 << 16) | (3 << 24)  # px4_custom_mode.h: AUTO 4, sub LOITER 3
PX4_RTL = (4 << 16) | (5 << 24)  # AUTO, sub RTL 5


def test_autopilot_px4_starts_in_hold_and_refuses_offboard_without_any_setpoint() -> None:
    h = Harness(mavlink={"flavour": "px4"})
    hb = next(e for e in h.run(0.05) if isinstance(e, ev.AutopilotHeartbeat))
    assert (hb.flavour, hb.custom_mode) == ("px4", PX4_HOLD)

    refused = h.command(mav.MAV_CMD_DO_SET_MODE, 1, 6)

    assert refused == mav.MAV_RESULT_TEMPORARILY_REJECTED
    assert h.ap.mode == "AUTO_LOITER"


def test_autopilot_px4_offboard_accepted_after_one_setpoint() -> None:
    h = Harness(mavlink={"flavour": "px4"})
    h.send(h.gcs.stop_setpoint(1, 1))
    h.run(0.05)

    result = h.command(mav.MAV_CMD_DO_SET_MODE, 1, 6)

    assert result == mav.MAV_RESULT_ACCEPTED and h.ap.mode == "OFFBOARD"


def test_autopilot_px4_offboard_refused_when_the_only_setpoint_is_stale() -> None:
    h = Harness(mavlink={"flavour": "px4"})
    h.send(h.gcs.stop_setpoint(1, 1))
    h.run(1.1)  # older than COM_OF_LOSS_T

    assert h.command(mav.MAV_CMD_DO_SET_MODE, 1, 6) == mav.MAV_RESULT_TEMPORARILY_REJECTED


def test_autopilot_px4_one_setpoint_then_silence_leaves_offboard_for_rtl() -> None:
    h = Harness(mavlink={"flavour": "px4"})
    h.send(h.gcs.stop_setpoint(1, 1))
    h.run(0.05)
    assert h.command(mav.MAV_CMD_DO_SET_MODE, 1, 6) == mav.MAV_RESULT_ACCEPTED

    h.run(0.9)
    still_offboard = h.ap.mode
    events = h.run(0.3)

    assert still_offboard == "OFFBOARD"
    assert h.ap.mode == "AUTO_RTL"
    hb = [e for e in h.run(1.0) if isinstance(e, ev.AutopilotHeartbeat)]
    assert hb and hb[-1].custom_mode == PX4_RTL
    assert any(isinstance(e, ev.StatusText) and "offboard" in e.text.lower() for e in events)


@pytest.mark.parametrize(("action", "mode"), [("hold", "AUTO_LOITER"), ("land", "AUTO_LAND")])
def test_autopilot_px4_offboard_loss_action_is_a_world_option(action: str, mode: str) -> None:
    h = Harness(mavlink={"flavour": "px4"}, autopilot={"offboard_loss_action": action})
    moving_north(h)

    h.run(1.5)

    assert h.ap.mode == mode


def test_autopilot_px4_has_no_3_s_timeout_while_streaming() -> None:
    h = Harness(mavlink={"flavour": "px4"})
    engage_offboard(h)

    for _ in range(40):
        h.accel([0.5, 0.0, 0.0])
        h.run(0.1)

    assert h.ap.mode == "OFFBOARD" and h.velocity[0] > 1.6


def test_autopilot_link_cut_fault_drops_both_ways() -> None:
    h = Harness(faults=[{"kind": "link_cut", "at_s": 0.5, "duration_s": 1.0}])
    h.run(0.6)

    h.accel([1.0, 0.0, 0.0])
    during = h.run(0.8)
    after = h.run(0.8)

    assert during == []
    assert h.speed < 0.01
    assert any(isinstance(e, ev.AutopilotHeartbeat) for e in after)


def test_autopilot_mode_fault_switches_and_returns_to_guided() -> None:
    h = Harness(faults=[{"kind": "mode", "at_s": 0.5, "duration_s": 1.0, "mode": "LOITER"}])

    h.run(0.7)
    during = h.ap.mode
    h.run(1.0)

    assert during == "LOITER" and h.ap.mode == "GUIDED"


def test_autopilot_position_report_offset_shifts_position_not_velocity() -> None:
    h = Harness(vehicle={"velocity_noise": 0.0, "position_report_offset_m": [1000, -500, 3]})
    gcs = MavlinkCodec(255, 190)
    h.ap.state = replace(h.ap.state, velocity_m_s=np.array([1.0, 0.0, 0.0]))

    h.ap.step(DT)
    raw = b"".join(h.ap.drain()[0])
    gcs.receive_data(raw)
    list(gcs.events())
    lpn = [m for m in mav.MAVLink(None).parse_buffer(raw) or []
           if m.get_type() == "LOCAL_POSITION_NED"]

    truth = h.ap.state.position_m
    assert lpn and lpn[0].x == pytest.approx(truth[0] + 1000, abs=0.01)
    assert lpn[0].y == pytest.approx(truth[1] - 500, abs=0.01)
    assert lpn[0].vx == pytest.approx(h.ap.state.velocity_m_s[0], abs=0.01)


def test_autopilot_garbage_and_other_system_are_counted_not_fatal() -> None:
    h = Harness()
    other = MavlinkCodec(255, 190).command_long(7, 1, mav.MAV_CMD_DO_SET_MODE, (1, 5))

    h.send(b"\xfd\x10garbage" * 5 + other + bytes(range(256)))
    h.run(0.05)

    stats = h.ap.links[0].codec.stats
    assert stats.rejected > 0 and stats.not_for_us == 1
    assert h.ap.mode == "GUIDED"


finite_or_not = st.floats(allow_nan=True, allow_infinity=True, width=32)
vectors = st.tuples(finite_or_not, finite_or_not, finite_or_not)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.one_of(
    st.binary(max_size=120),
    st.tuples(st.sampled_from([400, 22, 176, 511, 1000, 183, 512, 0]),
              st.lists(finite_or_not, min_size=7, max_size=7)),
    st.tuples(st.integers(0, 20), st.integers(0, 0xFFFF), vectors, vectors, vectors,
              finite_or_not, finite_or_not),
), max_size=12))
def test_autopilot_any_input_is_never_fatal(inputs: list[Any]) -> None:
    h = Harness()
    for item in inputs:
        if isinstance(item, bytes):
            frame = item
        elif len(item) == 2:
            frame = h.gcs._pack(h.gcs._mav.command_long_encode(1, 1, item[0], 0, *item[1]))
        else:
            fr, mask, pos, vel, acc, yaw, rate = item
            frame = h.gcs._pack(h.gcs._mav.set_position_target_local_ned_encode(
                0, 1, 1, fr, mask, *pos, *vel, *acc, yaw, rate))

        h.send(frame)
        h.run(0.05)

    assert np.all(np.isfinite(h.ap.state.position_m))
    assert np.all(np.isfinite(h.ap.state.velocity_m_s))
    assert math.isfinite(h.ap.state.heading_rad) and np.all(np.isfinite(h.ap.gimbal.axis_ned))


def test_autopilot_px4_returns_to_offboard_when_the_setpoints_resume() -> None:
    # PX4 failsafe.cpp checkModeFallback: the offboard-loss fallback holds only while the
    # signal is lost; the pilot's intended mode is still OFFBOARD (PX4 SITL: back 0.4 s later).
    h = Harness(mavlink={"flavour": "px4"})
    moving_north(h)
    h.run(1.3)
    lost = h.ap.mode

    h.send(h.gcs.stop_setpoint(1, 1))
    h.run(0.05)

    assert lost == "AUTO_RTL"
    assert h.ap.mode == "OFFBOARD"


def test_autopilot_px4_a_pilot_mode_is_not_undone_by_setpoints() -> None:
    h = Harness(mavlink={"flavour": "px4"})
    moving_north(h)
    assert h.command(mav.MAV_CMD_DO_SET_MODE, 1, 3) == mav.MAV_RESULT_ACCEPTED  # POSCTL

    for _ in range(20):
        h.send(h.gcs.stop_setpoint(1, 1))
        h.run(0.05)

    assert h.ap.mode == "POSCTL"
