"""The mock's COMMAND_LONG rules (sim/autopilot/commands.py) on a hand-written fake autopilot.

Each ArduCopter rule the module docstring cites, both sides: arming (pre-arm EKF wait, modes
that cannot arm, force 21196), disarming in the air, takeoff (altitude, armed and landed,
GUIDED; PX4 any mode via AUTO_TAKEOFF), DO_SET_MODE (custom-mode flag, number range, PX4 main
and sub modes, OFFBOARD behind a setpoint stream), SET_MESSAGE_INTERVAL, the gimbal and
anything else. Mode numbers are ArduCopter mode.h / PX4 px4_custom_mode.h, written here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.protocol import mavlink_events as ev
from sim.autopilot.commands import handle_command, set_mode_by_number
from sim.autopilot.streams import StreamTable

CUSTOM = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
ACCEPTED, DENIED, FAILED = mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_DENIED, mav.MAV_RESULT_FAILED
LPN = mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED


@dataclass
class FakeGimbal:
    answer: bool = True
    calls: list[tuple[float, float, bool]] = field(default_factory=list)

    def command(self, pitch_rad: float, yaw_rad: float, yaw_lock: bool) -> bool:
        self.calls.append((pitch_rad, yaw_rad, yaw_lock))
        return self.answer


@dataclass
class FakeParams:
    ekf_ready_s: float = 10.0


@dataclass
class FakeAutopilot:
    flavour: str = "ardupilot"
    armed: bool = False
    landed: bool = True
    mode: str = "GUIDED"
    t_s: float = 20.0
    offboard: bool = False
    gimbal: FakeGimbal = field(default_factory=FakeGimbal)
    params: FakeParams = field(default_factory=FakeParams)
    texts: list[tuple[int, str]] = field(default_factory=list)
    modes: list[str] = field(default_factory=list)
    takeoffs: list[float] = field(default_factory=list)
    messages: tuple[int, ...] = ()  # the ids message_frame can send
    asked: list[int] = field(default_factory=list)

    @property
    def ekf_ready(self) -> bool:
        return self.t_s >= self.params.ekf_ready_s

    def request_mode(self, name: str) -> None:
        self.modes.append(name)
        self.mode = name

    def status_text(self, severity: int, text: str) -> None:
        self.texts.append((severity, text))

    def offboard_available(self) -> bool:
        return self.offboard

    def takeoff(self, altitude_m: float) -> None:
        self.takeoffs.append(altitude_m)

    def message_frame(self, codec: object, msg_id: int) -> bytes | None:
        self.asked.append(msg_id)
        return f"frame {msg_id}".encode() if msg_id in self.messages else None


@dataclass
class FakeEndpoint:
    streams: StreamTable = field(default_factory=StreamTable)
    outbox: list[bytes] = field(default_factory=list)
    codec: object = None


def cmd(command: int, *params: float) -> ev.CommandLong:
    p = (*params, *([0.0] * (7 - len(params))))
    return ev.CommandLong(255, 190, 1, 1, command, 0, p)  # type: ignore[arg-type]


def run(ap: FakeAutopilot, command: int, *params: float) -> int:
    return handle_command(ap, FakeEndpoint(), cmd(command, *params))  # type: ignore[arg-type]


ARM = mav.MAV_CMD_COMPONENT_ARM_DISARM
CRIT, INFO = mav.MAV_SEVERITY_CRITICAL, mav.MAV_SEVERITY_INFO


@pytest.mark.parametrize(("state", "params", "result", "armed", "text"), [
    ({}, (1.0,), ACCEPTED, True, (INFO, "Arming motors")),
    ({"armed": True}, (1.0,), ACCEPTED, True, None),
    ({"t_s": 5.0}, (1.0,), FAILED, False, (CRIT, "PreArm: EKF3 still initialising")),
    ({"t_s": 5.0}, (1.0, 21196.0), ACCEPTED, True, (INFO, "Arming motors")),
    ({"t_s": 10.0}, (1.0,), ACCEPTED, True, (INFO, "Arming motors")),  # the EKF ready at 10 s
    ({"mode": "RTL"}, (1.0,), FAILED, False, (CRIT, "Arm: Mode not armable")),
    ({"mode": "LAND"}, (1.0,), FAILED, False, (CRIT, "Arm: Mode not armable")),
    ({"mode": "RTL"}, (1.0, 21196.0), ACCEPTED, True, (INFO, "Arming motors")),
    ({"mode": "LOITER"}, (1.0,), ACCEPTED, True, (INFO, "Arming motors")),
    ({}, (0.0,), ACCEPTED, False, None),
    ({"armed": True}, (0.0,), ACCEPTED, False, (INFO, "Disarming motors")),
    ({"armed": True, "landed": False}, (0.0,), FAILED, True, (CRIT, "Disarm: vehicle is flying")),
    ({"armed": True, "landed": False}, (0.0, 21196.0), ACCEPTED, False, (INFO, "Disarming motors")),
    ({"armed": True, "landed": False}, (0.0, 21195.0), FAILED, True, (CRIT, "Disarm: vehicle is flying")),
    ({}, (0.5,), DENIED, False, None),
])
def test_arm_disarm_as_arducopter(state: dict[str, object], params: tuple[float, ...], result: int,
                                  armed: bool, text: tuple[int, str] | None) -> None:
    ap = FakeAutopilot(**state)  # type: ignore[arg-type]

    assert run(ap, ARM, *params) == result

    assert ap.armed is armed
    assert ap.texts == ([text] if text else [])


@pytest.mark.parametrize(("state", "alt", "result", "modes", "takeoffs"), [
    ({"armed": True}, 5.0, ACCEPTED, [], [5.0]),
    ({"armed": True}, 0.0, DENIED, [], []),
    ({"armed": True}, -2.0, DENIED, [], []),
    ({"armed": True}, math.nan, DENIED, [], []),
    ({}, 5.0, FAILED, [], []),
    ({"armed": True, "landed": False}, 5.0, FAILED, [], []),
    ({"armed": True, "mode": "LOITER"}, 5.0, FAILED, [], []),
    ({"armed": True, "mode": "AUTO_LOITER", "flavour": "px4"}, 5.0, ACCEPTED, ["AUTO_TAKEOFF"],
     [5.0]),
])
def test_takeoff_as_arducopter_and_px4(state: dict[str, object], alt: float, result: int,
                                       modes: list[str], takeoffs: list[float]) -> None:
    ap = FakeAutopilot(**state)  # type: ignore[arg-type]

    assert run(ap, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt) == result

    assert (ap.modes, ap.takeoffs) == (modes, takeoffs)


SET_MODE = mav.MAV_CMD_DO_SET_MODE


@pytest.mark.parametrize(("flavour", "params", "result", "mode"), [
    ("ardupilot", (CUSTOM, 4.0), ACCEPTED, "GUIDED"),   # mode.h: GUIDED 4
    ("ardupilot", (CUSTOM, 5.0), ACCEPTED, "LOITER"),   # LOITER 5
    ("ardupilot", (CUSTOM, 9.0), ACCEPTED, "LAND"),     # LAND 9
    ("ardupilot", (0.0, 4.0), FAILED, None),            # no custom-mode flag
    ("ardupilot", (CUSTOM, 99.0), FAILED, None),        # no such mode
    ("ardupilot", (CUSTOM, math.nan), FAILED, None),
    ("ardupilot", (math.inf, 4.0), FAILED, None),
    ("ardupilot", (CUSTOM, 2.0**32), FAILED, None),
    ("px4", (CUSTOM, 4.0, 3.0), ACCEPTED, "AUTO_LOITER"),  # px4_custom_mode.h: AUTO 4, LOITER 3
    ("px4", (CUSTOM, 4.0, 6.0), ACCEPTED, "AUTO_LAND"),    # AUTO 4, LAND 6
    ("px4", (CUSTOM, 3.0, 0.0), ACCEPTED, "POSCTL"),       # POSCTL 3
    ("px4", (CUSTOM, 3.0, math.nan), ACCEPTED, "POSCTL"),  # a bad sub mode reads as 0
    ("px4", (CUSTOM, 3.0, 300.0), ACCEPTED, "POSCTL"),
    ("px4", (CUSTOM, 6.0, 0.0), mav.MAV_RESULT_TEMPORARILY_REJECTED, None),  # OFFBOARD 6, no stream
])
def test_set_mode_command(flavour: str, params: tuple[float, ...], result: int,
                          mode: str | None) -> None:
    ap = FakeAutopilot(flavour=flavour, mode="STABILIZE")

    assert run(ap, SET_MODE, *params) == result

    assert ap.modes == ([mode] if mode else [])


def test_px4_offboard_needs_the_setpoint_stream_unless_already_in_it() -> None:
    ap = FakeAutopilot(flavour="px4", mode="POSCTL")
    assert run(ap, SET_MODE, CUSTOM, 6.0) == mav.MAV_RESULT_TEMPORARILY_REJECTED
    assert ap.texts == [(CRIT, "Switching to Offboard is not available")]
    ap.offboard = True
    assert run(ap, SET_MODE, CUSTOM, 6.0) == ACCEPTED and ap.mode == "OFFBOARD"
    ap.offboard = False
    assert run(ap, SET_MODE, CUSTOM, 6.0) == ACCEPTED  # already OFFBOARD
    assert set_mode_by_number(ap, 0, 6 << 16) == FAILED  # type: ignore[arg-type]


def test_message_interval_per_link() -> None:
    ap, ep = FakeAutopilot(), FakeEndpoint()
    interval = mav.MAV_CMD_SET_MESSAGE_INTERVAL

    def go(*p: float) -> int:
        return handle_command(ap, ep, cmd(interval, *p))  # type: ignore[arg-type]

    assert go(LPN, 40_000.0) == ACCEPTED
    assert ep.streams.intervals_s[LPN] == pytest.approx(0.04)
    assert go(LPN, -1.0) == ACCEPTED and ep.streams.intervals_s[LPN] is None
    assert go(12345.0, 40_000.0) == FAILED  # not a streamed message
    assert go(math.nan, 40_000.0) == FAILED and go(LPN, math.inf) == FAILED
    assert go(2.0**24 + 1, 1.0) == FAILED
    assert ep.streams.intervals_s[LPN] is None  # the refused ones changed nothing


def test_gimbal_pitch_yaw_in_degrees_with_the_yaw_lock_flag() -> None:
    ap = FakeAutopilot()
    pitchyaw = mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
    lock = float(mav.GIMBAL_MANAGER_FLAGS_YAW_LOCK)

    assert run(ap, pitchyaw, -30.0, 45.0, 0, 0, lock) == ACCEPTED
    assert run(ap, pitchyaw, -30.0, 45.0, 0, 0, 0.0) == ACCEPTED
    assert run(ap, pitchyaw, -30.0, 45.0, 0, 0, math.nan) == ACCEPTED
    ap.gimbal.answer = False
    assert run(ap, pitchyaw, -30.0, 45.0) == DENIED

    (p, y, locked), (_, _, unlocked), (_, _, nan_flags), _ = ap.gimbal.calls
    assert (p, y) == pytest.approx((math.radians(-30.0), math.radians(45.0)))
    assert (locked, unlocked, nan_flags) == (True, False, False)


def test_other_commands_are_unsupported() -> None:
    assert run(FakeAutopilot(), mav.MAV_CMD_DO_SET_SERVO, 1.0) == mav.MAV_RESULT_UNSUPPORTED


# --- Survivors of the mutmut 3 run of 2026-12-16 (tests/mutation/equivalent.md lists the rest).


def test_takeoff_to_half_a_metre_is_taken() -> None:
    # ArduCopter Mode::do_user_takeoff refuses only a target at or below the current altitude
    ap = FakeAutopilot(armed=True)
    assert run(ap, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0.5) == ACCEPTED
    assert ap.takeoffs == [0.5]


@pytest.mark.parametrize(("params", "mode"), [
    ((CUSTOM, 4.0, 3.0, math.nan), "AUTO_LOITER"),  # param4 is not read
    ((CUSTOM, 4.0, 3.0, 300.0), "AUTO_LOITER"),
    ((CUSTOM, 4.0, math.nan), None),  # AUTO with a bad sub mode: sub 0, no such AUTO mode
    ((CUSTOM, 4.0, 259.0), None),     # out of the byte: read as 0, not as its low byte 3
    ((CUSTOM, 4.0, 1.0), "AUTO_READY"),
])
def test_px4_set_mode_sub_mode_from_param3_only(params: tuple[float, ...], mode: str | None) -> None:
    ap = FakeAutopilot(flavour="px4", mode="POSCTL")

    assert run(ap, SET_MODE, *params) == (ACCEPTED if mode else FAILED)

    assert ap.modes == ([mode] if mode else [])


def test_message_interval_of_a_slow_stream_and_of_a_high_id() -> None:
    ap, ep = FakeAutopilot(), FakeEndpoint()
    interval = mav.MAV_CMD_SET_MESSAGE_INTERVAL
    sys_state = mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE  # 245

    # 60 s (6e7 us, beyond 2^24) is the slowest interval, not a refusal; param1 only is the id.
    assert handle_command(ap, ep, cmd(interval, LPN, 6e7)) == ACCEPTED  # type: ignore[arg-type]
    assert ep.streams.intervals_s[LPN] == pytest.approx(60.0)
    assert handle_command(ap, ep, cmd(interval, sys_state, 1e5)) == ACCEPTED  # type: ignore[arg-type]
    assert ep.streams.intervals_s[sys_state] == pytest.approx(0.1)


def test_gimbal_yaw_lock_among_other_flags_and_other_params_unread() -> None:
    ap = FakeAutopilot()
    pitchyaw = mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
    lock = float(mav.GIMBAL_MANAGER_FLAGS_YAW_LOCK)  # 16
    earth = float(mav.GIMBAL_MANAGER_FLAGS_YAW_IN_EARTH_FRAME)  # 64

    assert run(ap, pitchyaw, -30.0, 45.0, 0, 0, lock + earth) == ACCEPTED
    assert run(ap, pitchyaw, -30.0, 45.0, 0, 0, lock, math.nan) == ACCEPTED  # param6 not read
    assert run(ap, pitchyaw, -30.0, 45.0, 0, 0, lock, 2.0**40) == ACCEPTED

    assert [locked for _, _, locked in ap.gimbal.calls] == [True, True, True]


def test_request_message_of_id_0_and_a_nan_param2() -> None:
    """HEARTBEAT is message 0, a valid id; param2 (a message-specific index) is not the id."""
    ap, ep = FakeAutopilot(messages=(mav.MAVLINK_MSG_ID_HEARTBEAT,)), FakeEndpoint()

    got = handle_command(ap, ep, cmd(mav.MAV_CMD_REQUEST_MESSAGE, 0.0, math.nan))  # type: ignore[arg-type]

    assert got == ACCEPTED and ap.asked == [0] and ep.outbox == [b"frame 0"]
