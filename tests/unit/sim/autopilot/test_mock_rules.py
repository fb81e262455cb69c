"""The mock autopilot's rules one at a time: faults, counters, acks, the timeouts and the PX4
offboard gate at their boundaries (survivors of a mutmut 3.10 run of sim.autopilot.mock,
2026-12-16; docs/testing.md).

Expected values come from the autopilots' sources and the world file's meaning, not from the
mock: ArduCopter ``mode_guided.cpp`` (a target times out when ``millis() - update_time_ms >
get_timeout_ms()``, GUID_TIMEOUT 3 s, for velocity as for acceleration), ``mode_land.cpp``
(``ModeLand::gps_run``: disarm once ``land_complete``), ``GCS_Common.cpp``
(``handle_command_long`` and ``handle_set_mode``: COMMAND_ACK addressed to ``msg.sysid``,
``msg.compid``); PX4 ``HealthAndArmingChecks/checks/offboardCheck.cpp`` (the signal is recent
while ``now < timestamp + COM_OF_LOSS_T``); MAVLink STATUSTEXT (``char text[50]``); a world
fault covers ``[at_s, at_s + duration_s)``, as the camera simulator reads the same faults
(``sim/camera/node.py``). Times that must be exact are set on the autopilot's clock directly
(its own clock is a float sum of steps).
"""

from __future__ import annotations

import itertools
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.protocol import mavlink_events as ev
from tests.unit.sim.autopilot.autopilot_harness import DT, Harness, engage_offboard

GCS_SYSTEM, GCS_COMPONENT = 255, 190  # the harness's ground station
OFFBOARD = (mav.MAV_CMD_DO_SET_MODE, 1, 6)  # PX4 main mode 6


def _modes(h: Harness, seconds: float) -> list[tuple[float, str]]:
    """(time, mode) after each step."""
    out = []
    for _ in range(round(seconds / DT)):
        h.run(DT)
        out.append((h.ap.t_s, h.ap.mode))
    return out


def _raw(h: Harness, frames: list[bytes]) -> list[Any]:
    parser = mav.MAVLink(None)
    return [m for f in frames for m in parser.parse_buffer(f) or []]


# --- faults -----------------------------------------------------------------------------


def test_link_cut_covers_its_interval_half_open() -> None:
    h = Harness(faults=[{"kind": "link_cut", "at_s": 0.5, "duration_s": 0.5}])
    ap = h.ap
    cut = {}
    for t in (0.0, 0.4999, 0.5, 0.9999, 1.0, 2.0):
        ap.t_s = t
        cut[t] = ap.link_cut()

    assert cut == {0.0: False, 0.4999: False, 0.5: True, 0.9999: True, 1.0: False, 2.0: False}


def test_frames_during_a_link_cut_are_counted_one_each() -> None:
    h = Harness(faults=[{"kind": "link_cut", "at_s": 0.0, "duration_s": 5.0}])
    for _ in range(3):
        h.send(h.gcs.command_long(1, 1, mav.MAV_CMD_DO_SET_SERVO, (5, 1500)))

    assert h.ap.links[0].dropped_link_cut == 3
    assert h.ap.counters.commands == 0


def test_a_mode_fault_at_0_s_acts_from_the_first_step_and_ends_at_its_end() -> None:
    h = Harness(faults=[{"kind": "mode", "at_s": 0.0, "duration_s": 0.5, "mode": "LOITER"}])
    ap = h.ap

    ap.step(DT)  # at t = 0: inside [0, 0.5)
    first = ap.mode
    ap.t_s = 0.5  # exactly the end: outside
    ap.step(DT)

    assert first == "LOITER"
    assert ap.mode == "GUIDED"


def test_a_mode_fault_after_another_kind_of_fault_still_acts() -> None:
    h = Harness(faults=[{"kind": "link_cut", "at_s": 50.0, "duration_s": 1.0},
                        {"kind": "mode", "at_s": 0.1, "duration_s": 1.0, "mode": "BRAKE"}])

    h.run(0.3)

    assert h.ap.mode == "BRAKE"


def test_a_mode_fault_switches_once_and_back_once() -> None:
    h = Harness(faults=[{"kind": "mode", "at_s": 0.5, "duration_s": 1.0, "mode": "LOITER"}])

    modes = _modes(h, 2.5)

    # A step's mode is the one its faults set at the step's start, t - DT.
    assert {m for t, m in modes if t - DT < 0.49 or t - DT > 1.51} == {"GUIDED"}
    assert {m for t, m in modes if 0.51 < t - DT < 1.49} == {"LOITER"}
    assert sum(a[1] != b[1] for a, b in itertools.pairwise(modes)) == 2


def test_after_a_mode_fault_the_pilot_can_choose_another_mode() -> None:
    h = Harness(faults=[{"kind": "mode", "at_s": 0.1, "duration_s": 0.2, "mode": "BRAKE"}])
    h.run(0.5)
    assert h.ap.mode == "GUIDED"

    assert h.command(mav.MAV_CMD_DO_SET_MODE, 1, 5) == mav.MAV_RESULT_ACCEPTED  # LOITER
    h.run(0.5)

    assert h.ap.mode == "LOITER"


def _px4_streaming(h: Harness, until_s: float) -> None:
    engage_offboard(h)
    while h.ap.t_s < until_s - 1e-9:
        h.send(h.gcs.stop_setpoint(1, 1))
        h.run(0.05)


def test_px4_after_a_mode_fault_offboard_waits_com_of_loss_t_for_the_stream() -> None:
    # The harness gives the companion COM_OF_LOSS_T (1 s) from the switch back to OFFBOARD
    # to resume streaming; with no setpoint by then, PX4's loss action (Return).
    h = Harness(mavlink={"flavour": "px4"},
                faults=[{"kind": "mode", "at_s": 0.5, "duration_s": 0.5, "mode": "POSCTL"}])
    _px4_streaming(h, 0.5)  # the stream stops when the pilot switches away

    modes = dict(_modes(h, 2.5 - h.ap.t_s))

    def at(t: float) -> str:
        return min(modes.items(), key=lambda kv: abs(kv[0] - t))[1]

    assert at(0.8) == "POSCTL"
    assert at(1.2) == at(1.9) == "OFFBOARD"
    assert at(2.1) == at(2.5) == "AUTO_RTL"


def test_px4_a_mode_fault_with_no_stream_ever_falls_back_at_once() -> None:
    # Back to OFFBOARD with no offboard signal at all: the signal is lost (PX4 offboardCheck),
    # so the loss action flies (no crash on the missing stream).
    h = Harness(mavlink={"flavour": "px4"},
                faults=[{"kind": "mode", "at_s": 0.2, "duration_s": 0.3, "mode": "POSCTL"}])

    h.run(0.6)

    assert h.ap.mode == "AUTO_RTL" and h.ap.intended_mode == "OFFBOARD"


# --- counters and acks ------------------------------------------------------------------


def test_commands_are_counted_and_acked_to_the_sender() -> None:
    h = Harness()
    frames = []
    for command, params in ((mav.MAV_CMD_DO_SET_SERVO, (5, 1500)),
                            (mav.MAV_CMD_SET_MESSAGE_INTERVAL, (32, 50000)),
                            (mav.MAV_CMD_DO_SET_MODE, (1, 5))):
        h.send(h.gcs.command_long(1, 1, command, params))
        h.ap.step(DT)
        frames += h.ap.drain()[0]
    h.send(h.gcs.set_mode_message(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4))
    h.ap.step(DT)
    frames += h.ap.drain()[0]

    acks = [m for m in _raw(h, frames) if m.get_type() == "COMMAND_ACK"]

    assert h.ap.counters.commands == 3  # SET_MODE is a message, not a command
    assert [a.command for a in acks] == [mav.MAV_CMD_DO_SET_SERVO, mav.MAV_CMD_SET_MESSAGE_INTERVAL,
                                         mav.MAV_CMD_DO_SET_MODE, mav.MAVLINK_MSG_ID_SET_MODE]
    assert {(a.target_system, a.target_component) for a in acks} == {(GCS_SYSTEM, GCS_COMPONENT)}


def test_px4_setpoints_outside_offboard_are_counted_as_dropped() -> None:
    h = Harness(mavlink={"flavour": "px4"})  # in Hold
    for _ in range(3):
        h.send(h.gcs.stop_setpoint(1, 1))
        h.run(0.05)

    assert (h.ap.counters.setpoints_taken, h.ap.counters.setpoints_dropped_mode) == (0, 3)


def test_setpoints_to_a_landed_vehicle_are_counted_as_dropped() -> None:
    h = Harness(start_airborne=False, autopilot={"boot_mode_reset_s": None})
    assert h.command(mav.MAV_CMD_DO_SET_MODE, 1, 4) == mav.MAV_RESULT_ACCEPTED  # GUIDED
    for _ in range(2):
        h.accel([1.0, 0.0, 0.0])
        h.run(0.05)

    assert (h.ap.counters.setpoints_taken, h.ap.counters.setpoints_dropped_mode) == (0, 2)
    assert h.ap.state.position_m[2] == 0.0


# --- the byte stream --------------------------------------------------------------------


def test_a_frame_split_across_reads_is_decoded() -> None:
    # A stream link (serial, TCP): a frame may arrive in pieces (the default).
    h = Harness()
    frame = h.gcs.command_long(1, 1, mav.MAV_CMD_DO_SET_SERVO, (5, 1500))

    h.ap.receive(0, frame[:20])
    h.ap.receive(0, frame[20:])

    assert h.ap.counters.commands == 1


def test_a_truncated_datagram_does_not_hold_up_the_next() -> None:
    # UDP: with frame_boundary, a frame cut short at a datagram's end is dropped at once;
    # otherwise its declared 255-byte payload would swallow the next datagram's frame.
    h = Harness()
    truncated = bytes([0xFD, 0xFF, 0, 0, 0, GCS_SYSTEM, GCS_COMPONENT, 76, 0, 0]) + bytes(6)
    frame = h.gcs.command_long(1, 1, mav.MAV_CMD_DO_SET_SERVO, (5, 1500))

    h.ap.receive(0, truncated, frame_boundary=True)
    h.ap.receive(0, frame, frame_boundary=True)

    assert h.ap.counters.commands == 1


def test_a_status_text_longer_than_the_field_is_cut_to_50_characters() -> None:
    h = Harness()
    h.ap.status_text(mav.MAV_SEVERITY_INFO, "x" * 49 + "yz" + "w" * 20)

    (text,) = [m for m in _raw(h, h.ap.drain()[0]) if m.get_type() == "STATUSTEXT"]

    assert text.text == "x" * 49 + "y"


# --- ArduCopter GUID_TIMEOUT ------------------------------------------------------------


def test_a_velocity_setpoint_times_out_after_guid_timeout_too() -> None:
    h = Harness()
    h.send(h.gcs.set_position_target(1, 1, 1, 0b110111000111, velocity_m_s=[1.0, 0.0, 0.0]))
    h.run(2.9)
    before = (h.ap.target.kind, float(h.velocity[0]))

    h.run(0.2)

    assert before[0] == "velocity" and before[1] == pytest.approx(1.0, abs=0.05)
    assert h.ap.target.kind == "hold"
    h.run(3.0)
    assert h.speed < 0.05


def test_guid_timeout_is_strictly_more_than_3_s_and_the_hold_is_stamped() -> None:
    h = Harness()
    h.accel([1.0, 0.0, 0.0])  # at t = 0 exactly
    ap = h.ap

    ap.t_s = 3.0  # exactly GUID_TIMEOUT later: ArduCopter still flies it (> not >=)
    ap.step(DT)
    at_3 = ap.target.kind
    ap.step(DT)  # 3.005 s

    assert at_3 == "accel"
    assert ap.target.kind == "hold" and ap.target.received_s == pytest.approx(3.0 + DT)


# --- ArduCopter LAND --------------------------------------------------------------------


def test_land_disarms_once_landed() -> None:
    h = Harness()
    h.ap.state = replace(h.ap.state, position_m=np.array([12.0, 6.0, -0.5]))
    h.ap.request_mode("LAND")

    h.run(3.0)

    assert h.ap.landed and not h.ap.armed
    assert h.ap.target.kind == "idle"
    hb = [e for e in h.run(1.0) if isinstance(e, ev.AutopilotHeartbeat)]
    assert hb and not hb[-1].armed


# --- the boot mode reset (ArduCopter SITL, CONTRACT section 6) ---------------------------


def test_the_boot_reset_counts_from_the_first_contact_not_from_boot() -> None:
    h = Harness(start_airborne=False, autopilot={"ekf_ready_s": 60.0, "boot_mode_reset_s": 2.5})
    h.run(1.0)  # nobody talks yet
    assert h.command(mav.MAV_CMD_DO_SET_MODE, 1, 4) == mav.MAV_RESULT_ACCEPTED  # first contact

    h.run(2.3)  # 2.3 s after the contact
    before = h.ap.mode
    h.run(0.4)

    assert before == "GUIDED"
    assert h.ap.mode == "STABILIZE"


# --- PX4 offboard gate ------------------------------------------------------------------


def _px4_at(t_s: float, offboard_prestream_s: float = 0.0) -> Harness:
    h = Harness(mavlink={"flavour": "px4"})
    h.ap.params = replace(h.ap.params, offboard_prestream_s=offboard_prestream_s)
    h.ap.t_s = t_s
    return h


def test_px4_offboard_signal_is_lost_at_exactly_com_of_loss_t() -> None:
    # offboardCheck.cpp: data_is_recent = now < timestamp + COM_OF_LOSS_T.
    h = _px4_at(2.0)
    h.send(h.gcs.stop_setpoint(1, 1))

    h.ap.t_s = 2.999
    recent = h.ap.offboard_available()
    h.ap.t_s = 3.0

    assert recent and not h.ap.offboard_available()


def test_px4_one_setpoint_makes_offboard_available_at_once() -> None:
    h = _px4_at(2.0)

    h.send(h.gcs.stop_setpoint(1, 1) + h.gcs.command_long(1, 1, mav.MAV_CMD_DO_SET_MODE, (1, 6)))

    assert h.ap.mode == "OFFBOARD"


def test_px4_prestream_counts_from_the_stream_start() -> None:
    # With a pre-stream requirement (older PX4: the stream for some time before the switch),
    # OFFBOARD waits for that much stream, counted from the first setpoint of the stream.
    h = _px4_at(2.0, offboard_prestream_s=0.5)
    results = {}
    while h.ap.t_s < 2.7:
        h.send(h.gcs.stop_setpoint(1, 1))
        h.run(0.1)
        if abs(h.ap.t_s - 2.3) < 0.01 or abs(h.ap.t_s - 2.6) < 0.01:
            results[round(h.ap.t_s, 1)] = h.command(*OFFBOARD)

    assert results == {2.3: mav.MAV_RESULT_TEMPORARILY_REJECTED, 2.6: mav.MAV_RESULT_ACCEPTED}


def test_px4_prestream_is_met_at_exactly_its_length() -> None:
    h = _px4_at(2.0, offboard_prestream_s=0.5)
    h.send(h.gcs.stop_setpoint(1, 1))

    h.ap.t_s = 2.5
    h.send(h.gcs.stop_setpoint(1, 1))

    assert h.ap.offboard_available()


def test_px4_a_gap_of_com_of_loss_t_restarts_the_stream() -> None:
    # The signal was lost at the gap's end (now < timestamp + COM_OF_LOSS_T fails), so the
    # pre-stream counts again from the setpoint that ended the gap.
    h = _px4_at(2.0, offboard_prestream_s=0.5)
    h.send(h.gcs.stop_setpoint(1, 1))
    h.ap.t_s = 3.0
    h.send(h.gcs.stop_setpoint(1, 1))
    h.ap.t_s = 3.2
    h.send(h.gcs.stop_setpoint(1, 1))

    assert not h.ap.offboard_available()
    h.ap.t_s = 3.5
    h.send(h.gcs.stop_setpoint(1, 1))
    assert h.ap.offboard_available()
