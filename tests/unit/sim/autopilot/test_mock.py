"""Mock autopilot in process (no sockets): identity, GUIDED gate, mask rules, frames,
GUID_TIMEOUT, commands, ground start, streams, gimbal."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.protocol import mavlink_events as ev
from sim.autopilot.gimbal import Gimbal
from tests.unit.sim.autopilot.autopilot_harness import ACCEL_ONLY_YAW_RATE, Harness, moving_north


def test_autopilot_heartbeat_identity_airborne_guided_armed() -> None:
    h = Harness()

    events = h.run(0.05)

    hb = next(e for e in events if isinstance(e, ev.AutopilotHeartbeat))
    assert (hb.flavour, hb.mode, hb.custom_mode, hb.armed) == ("ardupilot", "GUIDED", 4, True)
    assert (hb.mav_type, hb.component_id) == (mav.MAV_TYPE_QUADROTOR, 1)


def test_autopilot_heartbeat_is_1_hz() -> None:
    h = Harness()

    events = h.run(3.0)

    assert sum(isinstance(e, ev.AutopilotHeartbeat) for e in events) == 3


def test_autopilot_accel_setpoint_north_for_2_s_gives_about_2_m_s() -> None:
    h = Harness()

    for _ in range(20):
        h.accel([1.0, 0.0, 0.0])
        h.run(0.1)

    assert 1.6 < h.velocity[0] < 2.05
    assert abs(h.velocity[1]) < 0.05 and abs(h.velocity[2]) < 0.05


def test_autopilot_setpoint_outside_guided_is_dropped_without_ack() -> None:
    h = Harness()
    assert h.command(mav.MAV_CMD_DO_SET_MODE, 1, 5) == mav.MAV_RESULT_ACCEPTED  # LOITER

    for _ in range(10):
        h.accel([2.0, 0.0, 0.0])
        events = h.run(0.1)
        assert not any(isinstance(e, ev.CommandAck) for e in events)

    assert h.speed < 0.05
    assert h.ap.counters.setpoints_dropped_mode == 10


def test_autopilot_holds_last_accel_for_guid_timeout_then_brakes() -> None:
    h = Harness()
    h.accel([1.0, 0.0, 0.0])

    h.run(2.8)
    v_before_timeout = float(h.velocity[0])
    h.run(0.2)  # t = 3.0 s: still accelerating
    v_at_timeout = float(h.velocity[0])
    h.run(2.5)

    assert v_before_timeout > 2.2
    assert v_at_timeout > v_before_timeout
    assert h.speed < 0.1
    assert h.ap.target.kind == "hold"


@pytest.mark.parametrize("mask", [
    0b111111 | (1 << 6) | (1 << 10),          # one bit of the accel triplet: whole triplet off
    0b000110 | (0b111 << 3) | (0b111 << 6),   # x used but y, z ignored: position triplet off
])
def test_autopilot_any_bit_of_a_triplet_ignores_the_triplet(mask: int) -> None:
    h = Harness()
    start = h.ap.state.position_m.copy()

    for _ in range(10):
        h.send(h.gcs.set_position_target(1, 1, 1, mask, position_m=[50.0, 0.0, -18.0],
                                         accel_m_s2=[2.0, 2.0, 0.0]))
        h.run(0.1)

    assert h.speed < 0.05
    assert float(np.linalg.norm(h.ap.state.position_m - start)) < 0.05


def test_autopilot_force_bit_with_accel_stops_the_vehicle() -> None:
    h = Harness()
    moving_north(h)

    h.accel([1.0, 0.0, 0.0], mask=ACCEL_ONLY_YAW_RATE | (1 << 9))
    h.run(2.0)

    assert h.speed < 0.1


def test_autopilot_unsupported_frame_stops_the_vehicle() -> None:
    h = Harness()
    moving_north(h)

    h.accel([1.0, 0.0, 0.0], frame=mav.MAV_FRAME_GLOBAL_RELATIVE_ALT)
    h.run(2.0)

    assert h.speed < 0.1


def test_autopilot_zero_velocity_setpoint_stops_the_vehicle() -> None:
    h = Harness()
    moving_north(h)

    h.send(h.gcs.stop_setpoint(1, 1))
    h.run(2.0)

    assert h.speed < 0.05
    assert h.ap.target.kind == "velocity"


def test_autopilot_body_frame_is_rotated_by_heading() -> None:
    h = Harness()
    h.ap.state = replace(h.ap.state, heading_rad=math.pi / 2)  # nose east

    for _ in range(10):
        h.accel([1.0, 0.0, 0.0], frame=mav.MAV_FRAME_BODY_NED)
        h.run(0.1)

    assert h.velocity[1] > 0.6 and abs(h.velocity[0]) < 0.05


def test_autopilot_velocity_only_setpoint_is_tracked() -> None:
    h = Harness()
    mask = 0b111 | (0b111 << 6) | (1 << 10)

    for _ in range(30):
        h.send(h.gcs.set_position_target(1, 1, 1, mask, velocity_m_s=[0.0, 1.5, 0.0]))
        h.run(0.1)

    assert h.velocity[1] == pytest.approx(1.5, abs=0.1)


def test_autopilot_position_only_setpoint_is_reached() -> None:
    h = Harness()
    mask = (0b111 << 3) | (0b111 << 6) | (1 << 10)
    goal = h.ap.state.position_m + np.array([3.0, -2.0, 1.0])

    h.send(h.gcs.set_position_target(1, 1, 1, mask, position_m=goal))
    h.run(8.0)

    np.testing.assert_allclose(h.ap.state.position_m, goal, atol=0.1)


def test_autopilot_local_offset_position_adds_current_position() -> None:
    h = Harness()
    mask = (0b111 << 3) | (0b111 << 6) | (1 << 10)
    start = h.ap.state.position_m.copy()

    h.send(h.gcs.set_position_target(1, 1, mavlink_offset_frame(), mask,
                                     position_m=[2.0, 0.0, 0.0]))
    h.run(8.0)

    np.testing.assert_allclose(h.ap.state.position_m, start + np.array([2.0, 0.0, 0.0]), atol=0.1)


def mavlink_offset_frame() -> int:
    return int(mav.MAV_FRAME_LOCAL_OFFSET_NED)


def test_autopilot_command_acks() -> None:
    h = Harness()

    results = {
        "arm": h.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1),
        "takeoff_airborne": h.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5),
        "mode": h.command(mav.MAV_CMD_DO_SET_MODE, 1, 4),
        "bad_mode": h.command(mav.MAV_CMD_DO_SET_MODE, 1, 99),
        "interval": h.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 32, 20000),
        "bad_interval": h.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 20000),
        "gimbal": h.command(mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, -30, 10, math.nan,
                            math.nan, 16),
        "other": h.command(mav.MAV_CMD_DO_SET_SERVO, 5, 1500),
        "disarm_flying": h.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0),
    }

    assert results == {
        "arm": mav.MAV_RESULT_ACCEPTED, "takeoff_airborne": mav.MAV_RESULT_FAILED,
        "mode": mav.MAV_RESULT_ACCEPTED, "bad_mode": mav.MAV_RESULT_FAILED,
        "interval": mav.MAV_RESULT_ACCEPTED, "bad_interval": mav.MAV_RESULT_FAILED,
        "gimbal": mav.MAV_RESULT_ACCEPTED, "other": mav.MAV_RESULT_UNSUPPORTED,
        "disarm_flying": mav.MAV_RESULT_FAILED,
    }


def test_autopilot_set_mode_message_is_taken_and_acked() -> None:
    h = Harness()

    h.send(h.gcs.set_mode_message(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 17))
    events = h.run(0.05)

    assert h.ap.mode == "BRAKE"
    assert h.acks(events)[mav.MAVLINK_MSG_ID_SET_MODE] == mav.MAV_RESULT_ACCEPTED


def test_autopilot_set_message_interval_sets_the_rate() -> None:
    h = Harness()
    h.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 40000)

    events = h.run(2.0)

    n = sum(isinstance(e, ev.LocalVelocity) for e in events)
    assert 48 <= n <= 52


def test_autopilot_ground_start_resets_the_mode_at_boot_and_arms_once_the_ekf_is_ready() -> None:
    # As ArduCopter SITL: a GUIDED request right after connecting is lost to the mode
    # reset ~2.5 s later; arming is refused (PreArm) until the EKF is ready (SITL ~42 s).
    h = Harness(start_airborne=False, autopilot={"ekf_ready_s": 4.0, "boot_mode_reset_s": 2.5})
    assert h.ap.state.position_m[2] == 0.0 and not h.ap.armed
    assert h.command(mav.MAV_CMD_DO_SET_MODE, 1, 4) == mav.MAV_RESULT_ACCEPTED
    guided_at_first = h.ap.mode
    early = h.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    texts = [e.text for e in h.run(0.05) + h.events if isinstance(e, ev.StatusText)]
    h.run(2.5)
    after_reset = h.ap.mode
    too_early = h.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # ~2.6 s, EKF not ready
    h.run(1.5)
    assert h.command(mav.MAV_CMD_DO_SET_MODE, 1, 4) == mav.MAV_RESULT_ACCEPTED
    later = h.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    takeoff = h.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5)
    h.run(6.0)

    assert guided_at_first == "GUIDED" and after_reset == "STABILIZE"
    assert early == too_early == mav.MAV_RESULT_FAILED
    assert any(t.startswith("PreArm") for t in texts)
    assert later == mav.MAV_RESULT_ACCEPTED and takeoff == mav.MAV_RESULT_ACCEPTED
    assert h.ap.state.position_m[2] == pytest.approx(-5.0, abs=0.2)
    assert h.ap.mode == "GUIDED"  # the reset happens once


def test_gimbal_initial_aim_is_the_mean_landmark_bearing_and_slews_limited() -> None:
    h = Harness()
    lms = h.world.landmarks_m
    mean = (lms - h.world.start_m) / np.linalg.norm(lms - h.world.start_m, axis=1)[:, None]
    expected = mean.sum(axis=0) / np.linalg.norm(mean.sum(axis=0))
    gimbal = Gimbal.aimed_at(h.world.start_m, lms)
    pitch0 = gimbal.pitch_rad

    gimbal.command(pitch0 + 1.0, gimbal.yaw_rad, yaw_lock=True)
    gimbal.step(0.1, 0.0)

    np.testing.assert_allclose(h.ap.truth().camera_axis_ned, expected, atol=1e-9)
    assert gimbal.pitch_rad - pitch0 == pytest.approx(gimbal.slew_rate_rad_s * 0.1)
