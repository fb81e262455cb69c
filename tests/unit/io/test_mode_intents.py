"""Every mode the companion can ask for, through the real link and encoder, for both autopilots.

The supervisor asks for intents (``hold``, ``land``; the link adds ``control``); the one table
that names them is ``companion.protocol.mavlink_events.INTENT_MODES``. These tests walk every
intent the supervisor can produce (driven through its rules to the hand-over) and every intent of
the link through :class:`MavlinkLink`, capture the bytes it writes and decode them with plain
pymavlink (not our codec). The expected numbers are written here from the autopilots' sources,
not read from the code under test:

- ArduCopter ``mode.h`` ``Mode::Number``: GUIDED 4, LOITER 5, LAND 9 (param2 of
  MAV_CMD_DO_SET_MODE).
- PX4 ``px4_custom_mode.h``: main mode OFFBOARD 6; AUTO 4 with sub mode LOITER 3 (Hold) and
  LAND 6 (param2 main, param3 sub).

The bug this guards: the supervisor asked PX4 for ``AUTO.LOITER`` while the codec knew
``AUTO_LOITER``; the encoder raised at arrival and the companion died.
"""

from __future__ import annotations

from dataclasses import replace
from typing import get_args

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.config import MavlinkConfig
from companion.core.supervisor import Handover, Inputs, State, Supervisor
from companion.io.mavlink_link import MavlinkLink
from companion.protocol.mavlink_events import Intent

EXPECTED = {
    ("ardupilot", "control"): (4.0, 0.0),
    ("ardupilot", "hold"): (5.0, 0.0),
    ("ardupilot", "land"): (9.0, 0.0),
    ("px4", "control"): (6.0, 0.0),
    ("px4", "hold"): (4.0, 3.0),
    ("px4", "land"): (4.0, 6.0),
}


class Capture:
    """Transport fake: keeps what the link writes."""

    url = "fake:capture"
    datagram = True

    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def recv(self, now_s: float) -> list[bytes]:
        return []

    def send(self, data: bytes, now_s: float) -> None:
        self.frames.append(data)

    def close(self) -> None:
        pass


def _set_mode_commands(frames: list[bytes]) -> list[mav.MAVLink_command_long_message]:
    parser = mav.MAVLink(None)
    out = []
    for frame in frames:
        for msg in parser.parse_buffer(frame) or []:
            if msg.get_type() == "COMMAND_LONG" and msg.command == mav.MAV_CMD_DO_SET_MODE:
                out.append(msg)
    return out


def _requested(flavour: str, intent: Intent) -> tuple[float, float]:
    capture = Capture()
    link = MavlinkLink(MavlinkConfig(autopilot=flavour), transport=capture)  # type: ignore[arg-type]
    if flavour == "px4" and intent == "control":
        # OFFBOARD goes out only behind a setpoint stream (PX4's rule): stream, then poll.
        t = 0.0
        while t < 2.0:
            link.poll(t)
            link.send_stop()
            if t == 0.0:
                link.request(intent)
            t = round(t + 0.02, 3)
    else:
        link.request(intent)
    cmds = _set_mode_commands(capture.frames)
    assert cmds, f"{flavour} {intent}: no MAV_CMD_DO_SET_MODE sent"
    cmd = cmds[0]
    assert int(cmd.param1) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert (cmd.target_system, cmd.target_component) == (1, 1)
    return float(cmd.param2), float(cmd.param3)


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
@pytest.mark.parametrize("intent", get_args(Intent))
def test_every_link_intent_encodes_the_autopilots_own_mode_number(flavour: str,
                                                                  intent: Intent) -> None:
    assert _requested(flavour, intent) == EXPECTED[(flavour, intent)]


def _handover_of(autopilot: str, then: str) -> Handover | None:
    sup = Supervisor(autopilot, then)
    flying = Inputs(t_s=0.0, link_ok=True, mode_ok=True, armed=True, bearings_fresh=True,
                    field_ok=True)
    t = 0.0
    for extra in ({}, {}, {"arrived": True}, {"still": True}):
        t += 0.02
        d = sup.step(replace(flying, t_s=t, **extra))
    assert d.state is State.DONE
    return d.handover


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
@pytest.mark.parametrize("then", ["hold", "land", "none"])
def test_every_supervisor_handover_reaches_the_wire(flavour: str, then: str) -> None:
    handover = _handover_of(flavour, then)
    if then == "none":
        assert handover is None
        return
    assert handover in get_args(Handover)
    assert _requested(flavour, handover) == EXPECTED[(flavour, then)]


def test_the_supervisor_cannot_request_an_intent_the_link_does_not_know() -> None:
    assert set(get_args(Handover)) <= set(get_args(Intent))
