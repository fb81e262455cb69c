"""The mock autopilot's ``reboot`` and ``reposition`` world faults (sim.autopilot.reboot).

A reboot: silent and deaf for its duration, then back as a fresh boot (sequence numbers and
boot time from 0, message intervals forgotten, STABILIZE, GUIDED refused until the estimator
is ready again) while the simulated vehicle hovers, armed.
"""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.protocol import mavlink_events as ev
from tests.unit.sim.autopilot.autopilot_harness import Harness

GUIDED, LOITER = 4, 5


def rebooting(at_s: float = 2.0, gap_s: float = 3.0, ekf_s: float = 4.0) -> Harness:
    return Harness(faults=[{"kind": "reboot", "at_s": at_s, "duration_s": gap_s}],
                   autopilot={"ekf_ready_s": ekf_s, "boot_mode_reset_s": None})


def test_a_rebooting_autopilot_is_silent_and_drops_what_it_receives() -> None:
    h = rebooting()
    h.run(2.1)
    taken = h.ap.counters.setpoints_taken
    frames = []
    for _ in range(20):
        h.accel([1.0, 0.0, 0.0])
        h.ap.step(0.1)
        frames += h.ap.drain()[0]
    assert frames == []  # no heartbeat, no telemetry for the gap
    assert h.ap.counters.setpoints_taken == taken  # nothing read while booting


def test_after_a_reboot_sequence_boot_time_and_mode_start_over() -> None:
    h = rebooting()
    h.run(1.9)
    assert h.ap.mode == "GUIDED" and h.ap.time_boot_ms > 1800
    frames: list[bytes] = []
    while not frames and h.ap.t_s < 6.0:  # the gap ends at 5 s
        h.ap.step(0.005)
        frames = h.ap.drain()[0]
    assert frames, "the rebooted autopilot talks again"
    assert 5.0 <= h.ap.t_s < 5.01
    assert frames[0][4] < 5  # MAVLink 2 byte 4, the sequence number: counting from 0 again
    assert h.ap.time_boot_ms < 500
    beats = [e for e in h.run(1.5) if isinstance(e, ev.AutopilotHeartbeat)]
    assert beats and beats[-1].mode == "STABILIZE" and h.ap.armed
    assert h.ap.reboots == 1


def test_guided_is_refused_until_the_estimator_is_ready_after_a_reboot() -> None:
    h = rebooting(ekf_s=4.0)
    h.run(5.2)  # rebooted at 5 s
    assert h.command(mav.MAV_CMD_DO_SET_MODE, 1, GUIDED) == mav.MAV_RESULT_FAILED
    assert any(isinstance(e, ev.StatusText) and "mode change failed" in e.text
               for e in h.events)
    assert h.command(mav.MAV_CMD_DO_SET_MODE, 1, LOITER) == mav.MAV_RESULT_ACCEPTED
    h.run(4.0)
    assert h.command(mav.MAV_CMD_DO_SET_MODE, 1, GUIDED) == mav.MAV_RESULT_ACCEPTED
    assert h.ap.mode == "GUIDED"


def test_a_reboot_forgets_the_message_intervals_asked_for() -> None:
    h = rebooting(at_s=3.0)
    msg = mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED
    assert h.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msg, 40_000) == mav.MAV_RESULT_ACCEPTED
    before = [e for e in h.run(1.0) if isinstance(e, ev.LocalVelocity)]
    h.run(5.1)  # silent from 3 s, back at 6 s
    after = [e for e in h.run(1.0) if isinstance(e, ev.LocalVelocity)]
    assert len(before) >= 20  # 25 Hz asked
    assert 2 <= len(after) <= 6  # the default 4 Hz again


def test_the_vehicle_hovers_through_a_reboot() -> None:
    h = rebooting()
    h.run(1.0)
    start = h.ap.state.position_m.copy()
    h.run(6.0)
    assert float(np.linalg.norm(h.ap.state.position_m - start)) < 0.05


def test_reposition_puts_the_vehicle_at_rest_there_with_the_camera_on_the_landmarks() -> None:
    where = [8.0, 4.0, -13.0]
    h = Harness(faults=[{"kind": "reposition", "at_s": 1.0, "duration_s": 1.0,
                         "position": where}])
    h.run(0.9)
    assert float(np.linalg.norm(h.ap.state.position_m - where)) > 1.0
    h.run(0.2)
    assert np.allclose(h.ap.state.position_m, where, atol=0.01)
    assert h.speed < 0.05
    axis = h.ap.gimbal.axis_ned
    to_landmarks = h.world.landmarks_m - np.asarray(where)
    to_landmarks /= np.linalg.norm(to_landmarks, axis=1, keepdims=True)
    assert float(np.min(to_landmarks @ axis)) > np.cos(np.radians(45.0))  # all in the cone
