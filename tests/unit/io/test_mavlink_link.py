"""The companion's MAVLink link against the in-process mock autopilot, on simulated time.

The transport is a hand-written fake that hands bytes straight to the autopilot and back, so
these tests need no socket and no sleep (the link's clock is the ``now_s`` we pass).
"""

from __future__ import annotations

import logging
import threading
import time
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.config import MavlinkConfig
from companion.io.mavlink_link import MavlinkLink
from companion.protocol import mavlink_events as ev
from companion.protocol.mavlink_codec import MavlinkCodec
from sim.autopilot.mock import AutopilotParams, MockAutopilot
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS

DT = 0.01


class AutopilotWire:
    """Transport fake: what the link sends goes into the autopilot; what it drains comes back.

    Also decodes every frame the link sent (``sent``) so tests can look at it.
    """

    url = "fake:autopilot"
    datagram = True

    def __init__(self, ap: MockAutopilot, answer_gimbal: int | None = None) -> None:
        self.ap = ap
        self.errors = 0
        self.answer_gimbal = answer_gimbal
        self._spy = MavlinkCodec(ap.params.system_id, 1)
        self.sent: list[tuple[float, ev.Event]] = []
        self.back: list[bytes] = []

    def recv(self, now_s: float) -> list[bytes]:
        out = self.back + self.ap.drain()[0]
        self.back = []
        return out

    def send(self, data: bytes, now_s: float) -> None:
        self._spy.receive_data(data)
        events = list(self._spy.events())
        self.sent.extend((now_s, e) for e in events)
        gimbal = [e for e in events if isinstance(e, ev.CommandLong) and e.command == 1000]
        if gimbal and self.answer_gimbal is not None:
            codec = self.ap.links[0].codec
            self.back.append(codec.command_ack(1000, self.answer_gimbal, 1, 191))
            return
        if gimbal and self.answer_gimbal is None and self.ap.params.system_id == 99:
            return
        self.ap.receive(0, data)

    def close(self) -> None:
        self.closed = True


class Rig:
    def __init__(self, flavour: str = "ardupilot", system_id: int = 1,
                 answer_gimbal: int | None = None, **cfg: Any) -> None:
        world = load_world(CONFIGS / "worlds" / "default.yaml",
                           overrides={"mavlink": {"flavour": flavour}})
        params = AutopilotParams(flavour=world.file.mavlink.flavour, system_id=system_id)
        self.ap = MockAutopilot(world, links=1, start_unix_s=1.765e9, params=params)
        self.wire = AutopilotWire(self.ap, answer_gimbal)
        self.link = MavlinkLink(MavlinkConfig(autopilot=flavour, **cfg), transport=self.wire)  # type: ignore[arg-type]
        self.now = 100.0

    def run(self, seconds: float, each: Any = None) -> None:
        for _ in range(round(seconds / DT)):
            self.ap.step(DT)
            self.now += DT
            self.link.poll(self.now)
            if each is not None:
                each()

    def sent(self, kind: type, **fields: Any) -> list[Any]:
        return [e for _, e in self.wire.sent
                if isinstance(e, kind) and all(getattr(e, k) == v for k, v in fields.items())]


def test_link_heartbeat_at_1_hz_as_onboard_controller_191() -> None:
    rig = Rig()

    rig.run(3.0)

    beats = rig.sent(ev.PeerHeartbeat)
    assert len(beats) == 3
    assert all(b.component_id == 191 and b.mav_type == 18 for b in beats)


def test_link_stops_heartbeat_when_the_loop_stops_polling() -> None:
    """The heartbeat is the loop's: no thread or timer of the link's sends it, so a stuck loop
    goes silent and the autopilot sees the companion lost. A link that beat from a thread of its
    own (on the wall clock: it has no other) would send within the 1.3 s of wall time below."""
    threads_before = set(threading.enumerate())
    rig = Rig()
    rig.run(1.5)
    started = set(threading.enumerate()) - threads_before
    before = len(rig.sent(ev.PeerHeartbeat))

    stuck_until = time.monotonic() + 1.3
    while time.monotonic() < stuck_until:
        rig.ap.step(DT)  # the autopilot goes on, the companion's loop is stuck
        time.sleep(DT)

    assert before == 2  # at 0 s and 1 s of the link's clock
    assert not started
    assert len(rig.sent(ev.PeerHeartbeat)) == before


def test_link_tracks_autopilot_and_asks_local_position_at_25_hz() -> None:
    rig = Rig()

    rig.run(1.0)

    status = rig.link.status
    assert status is not None
    assert (status.flavour, status.mode, status.armed) == ("ardupilot", "GUIDED", True)
    assert rig.ap.links[0].streams.intervals_s[mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED] == \
        pytest.approx(0.04)
    assert rig.link.in_control(rig.now)


def test_link_velocity_with_age_and_no_position_anywhere() -> None:
    rig = Rig()
    rig.ap.state = type(rig.ap.state)(rig.ap.state.position_m, np.array([1.0, 2.0, 0.0]),
                                      np.zeros(3))

    rig.run(0.5)
    report = rig.link.velocity()

    assert report is not None
    np.testing.assert_allclose(report.velocity_ned_m_s, rig.ap.state.velocity_m_s, atol=0.25)
    assert float(np.linalg.norm(report.velocity_ned_m_s)) > 0.3
    assert 0.0 <= rig.link.velocity_age_s(rig.now) < 0.05
    assert not [name for name in dir(rig.link) if "position" in name.lower()]


def test_link_asks_again_when_velocity_stops_coming() -> None:
    rig = Rig()
    rig.run(1.0)
    rig.ap.links[0].streams.set_interval(mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, -1, rig.ap.t_s)

    rig.run(2.0)

    assert rig.ap.links[0].streams.intervals_s[mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED] == \
        pytest.approx(0.04)
    assert rig.link.velocity_age_s(rig.now) < 0.1
    assert len(rig.sent(ev.CommandLong, command=511)) >= 2


def test_link_takes_the_autopilot_system_id() -> None:
    rig = Rig(system_id=42)

    rig.run(1.5)
    rig.link.send_accel([0.1, 0.0, 0.0])

    setpoint = rig.sent(ev.SetPositionTarget)[-1]
    assert setpoint.target_system == 42
    assert rig.link.codec.system_id == 42
    assert rig.ap.counters.setpoints_taken == 1


def test_link_accel_setpoint_uses_the_mission_mask() -> None:
    rig = Rig(type_mask=3135)
    rig.run(1.0)

    rig.link.send_accel([0.5, 0.0, 0.0])
    rig.link.send_stop()

    accel, stop = rig.sent(ev.SetPositionTarget)
    assert accel.type_mask == 3135 and stop.type_mask == 1479
    assert rig.link.setpoints_sent == 2


def test_link_not_in_control_outside_guided() -> None:
    rig = Rig()
    rig.run(1.0)

    rig.link.set_mode("LOITER")
    rig.run(1.5)

    assert rig.link.status is not None and rig.link.status.mode == "LOITER"
    assert not rig.link.in_control(rig.now)


def test_link_gimbal_refused_is_logged_once_and_then_not_sent(
        caplog: pytest.LogCaptureFixture) -> None:
    rig = Rig(answer_gimbal=mav.MAV_RESULT_UNSUPPORTED)
    rig.run(1.0)
    caplog.set_level(logging.WARNING)

    for _ in range(5):
        rig.link.send_gimbal(-0.5, 0.3)
        rig.run(0.1)

    assert rig.link.gimbal_unsupported
    assert len(rig.sent(ev.CommandLong, command=1000)) == 1
    assert sum("gimbal" in r.message for r in caplog.records) == 1


def test_link_gimbal_unanswered_is_logged_once_and_flight_goes_on(
        caplog: pytest.LogCaptureFixture) -> None:
    rig = Rig(system_id=99)  # the wire swallows gimbal commands for this autopilot
    rig.run(1.0)
    caplog.set_level(logging.WARNING)

    rig.link.send_gimbal(-0.5, 0.3)
    rig.run(3.0)
    rig.link.send_gimbal(-0.5, 0.3)
    rig.run(3.0)

    assert rig.link.gimbal_unsupported
    assert sum("gimbal" in r.message for r in caplog.records) == 1
    assert rig.link.in_control(rig.now)


def test_link_px4_offboard_switch_waits_for_a_setpoint_stream() -> None:
    rig = Rig(flavour="px4")
    rig.run(0.5)
    rig.link.set_mode("POSCTL")
    rig.run(1.5)
    assert rig.link.status is not None and rig.link.status.mode == "POSCTL"

    rig.link.set_mode("OFFBOARD")
    rig.run(0.5, each=rig.link.send_stop)
    early = rig.sent(ev.CommandLong, command=176)
    rig.run(2.0, each=rig.link.send_stop)

    assert len(early) == 1  # only the POSCTL request: OFFBOARD is held back
    assert rig.link.status.mode == "OFFBOARD"
    assert rig.link.in_control(rig.now)


def test_link_asks_for_velocity_again_when_the_autopilot_comes_back() -> None:
    rig = Rig()
    rig.run(1.0)
    requests_before = len(rig.sent(ev.CommandLong, command=511))
    cut = {"on": True}
    real_recv = rig.wire.recv

    def silent(now_s: float) -> list[bytes]:
        frames = real_recv(now_s)
        return [] if cut["on"] else frames

    rig.wire.recv = silent  # type: ignore[method-assign]
    rig.run(4.0)  # autopilot silent for longer than it takes to be declared lost
    lost = not rig.link.autopilot_alive(rig.now)
    rig.ap.links[0].streams.set_interval(mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 0, rig.ap.t_s)
    cut["on"] = False
    rig.run(1.5)

    assert lost
    assert rig.link.autopilot_alive(rig.now)
    assert len(rig.sent(ev.CommandLong, command=511)) > requests_before
    assert rig.ap.links[0].streams.intervals_s[mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED] == \
        pytest.approx(0.04)


def test_link_asks_for_attitude_and_keeps_the_heading_while_it_is_fresh() -> None:
    rig = Rig()
    rig.ap.state = type(rig.ap.state)(rig.ap.state.position_m, np.zeros(3), np.zeros(3),
                                      heading_rad=2.5)
    assert rig.link.heading_rad(rig.now) is None

    rig.run(1.0)

    assert rig.ap.links[0].streams.intervals_s[mav.MAVLINK_MSG_ID_ATTITUDE] == \
        pytest.approx(0.05)
    heading = rig.link.heading_rad(rig.now)
    assert heading is not None and heading == pytest.approx(rig.ap.state.heading_rad, abs=1e-6)
    assert rig.link.heading_rad(rig.now + 0.6) is None  # stale: not used
