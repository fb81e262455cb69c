"""COMMAND_LONG handling of the mock autopilot: command -> MAV_RESULT (and its effect).

Handled as ArduCopter does (``GCS_MAVLink_Copter.cpp`` ``handle_command_long_packet``,
``GCS_Common.cpp``):

- 400 MAV_CMD_COMPONENT_ARM_DISARM: param1 1 arms, 0 disarms. Arming before
  the pre-arm checks pass (``autopilot.ekf_ready_s``: ArduCopter SITL arms in GUIDED
  only once the EKF uses GPS, about 42 s), or in a mode that cannot arm (RTL, LAND), is
  MAV_RESULT_FAILED with a "PreArm:"/"Arm:" STATUSTEXT; disarming in the air
  is FAILED unless param2 is 21196 (force).
- 22 MAV_CMD_NAV_TAKEOFF: param7 altitude above home (m); armed, landed and in
  GUIDED (px4: any mode, it switches to AUTO_TAKEOFF) or FAILED.
- 176 MAV_CMD_DO_SET_MODE: param1 needs MAV_MODE_FLAG_CUSTOM_MODE_ENABLED; param2
  is the Copter mode (px4: param2 main, param3 sub mode). Unknown: FAILED.
  px4 OFFBOARD without a 1 s setpoint stream: TEMPORARILY_REJECTED.
- 511 MAV_CMD_SET_MESSAGE_INTERVAL: per link, see :mod:`sim.autopilot.streams`.
- 1000 MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW: param1 pitch deg (up +), param2 yaw
  deg, param5 flags (GIMBAL_MANAGER_FLAGS_YAW_LOCK: earth-frame yaw).
- 512 MAV_CMD_REQUEST_MESSAGE (param1 the message id), and the older 520
  MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES (AUTOPILOT_VERSION) and 410 MAV_CMD_GET_HOME_POSITION
  (HOME_POSITION): the message once on the link it was asked on, then ACCEPTED (PX4
  ``mavlink_receiver.cpp`` ``handle_request_message_command``; ArduPilot ``GCS_Common.cpp``
  ``handle_command_request_message``). A message the mock cannot send: px4 DENIED,
  ardupilot FAILED; ArduPilot acks a HOME_POSITION request before home is set and sends nothing.
  MAVSDK asks for AUTOPILOT_VERSION and HOME_POSITION on connection and again every 2 s until
  HOME_POSITION comes (its telemetry health ``is_home_position_ok``).
- anything else: MAV_RESULT_UNSUPPORTED.
"""

from __future__ import annotations

import math
from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.protocol import mavlink_events as ev
from companion.protocol.mavlink_codec import MavlinkCodec
from sim.autopilot.gimbal import Gimbal
from sim.autopilot.streams import StreamTable


class ReadyParams(Protocol):
    @property
    def ekf_ready_s(self) -> float: ...


class Autopilot(Protocol):
    """What a command may read and change of the autopilot (:class:`sim.autopilot.mock.MockAutopilot`)."""

    armed: bool
    landed: bool
    mode: str
    gimbal: Gimbal

    @property
    def flavour(self) -> ev.Flavour: ...

    @property
    def t_s(self) -> float: ...

    @property
    def ekf_ready(self) -> bool: ...

    @property
    def params(self) -> ReadyParams: ...

    def request_mode(self, name: str) -> None: ...

    def status_text(self, severity: int, text: str) -> None: ...

    def offboard_available(self) -> bool: ...

    def takeoff(self, altitude_m: float) -> None: ...

    def message_frame(self, codec: MavlinkCodec, msg_id: int) -> bytes | None: ...


class Endpoint(Protocol):
    """The link a command came in on (:class:`sim.autopilot.mock.Link`)."""

    outbox: list[bytes]

    @property
    def streams(self) -> StreamTable: ...

    @property
    def codec(self) -> MavlinkCodec: ...

RESULT_ACCEPTED: int = mav.MAV_RESULT_ACCEPTED
RESULT_DENIED: int = mav.MAV_RESULT_DENIED
RESULT_FAILED: int = mav.MAV_RESULT_FAILED
RESULT_TEMPORARILY_REJECTED: int = mav.MAV_RESULT_TEMPORARILY_REJECTED
RESULT_UNSUPPORTED: int = mav.MAV_RESULT_UNSUPPORTED
FORCE_MAGIC = 21196
LEGACY_REQUESTS = {mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                   mav.MAV_CMD_GET_HOME_POSITION: mav.MAVLINK_MSG_ID_HOME_POSITION}
NOT_ARMABLE = {"RTL", "LAND", "AUTO_RTL", "AUTO_LAND"}


def handle_command(ap: Autopilot, ep: Endpoint, cmd: ev.CommandLong) -> int:
    """Act on one COMMAND_LONG; the MAV_RESULT to acknowledge it with."""
    p = cmd.params
    if cmd.command == mav.MAV_CMD_COMPONENT_ARM_DISARM:
        return _arm(ap, p[0], p[1])
    if cmd.command == mav.MAV_CMD_NAV_TAKEOFF:
        return _takeoff(ap, p[6])
    if cmd.command == mav.MAV_CMD_DO_SET_MODE:
        if not (math.isfinite(p[0]) and math.isfinite(p[1]) and abs(p[1]) < 2**32) or \
                not int(p[0]) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return RESULT_FAILED
        if ap.flavour == "px4":
            sub = int(p[2]) & 0xFF if math.isfinite(p[2]) and abs(p[2]) < 256 else 0
            main = int(p[1]) & 0xFF
            return set_mode_by_number(ap, int(p[0]), (main << 16) | (sub << 24))
        return set_mode_by_number(ap, int(p[0]), int(p[1]) & 0xFFFFFFFF)
    if cmd.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
        if not (math.isfinite(p[0]) and math.isfinite(p[1])):
            return RESULT_FAILED
        if abs(p[0]) > 2**24:
            return RESULT_FAILED
        ok = ep.streams.set_interval(int(p[0]), p[1], ap.t_s)
        return RESULT_ACCEPTED if ok else RESULT_FAILED
    if cmd.command == mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW:
        flags = int(p[4]) & 0xFFFFFFFF if math.isfinite(p[4]) and abs(p[4]) < 2**32 else 0
        ok = ap.gimbal.command(math.radians(p[0]), math.radians(p[1]),
                               yaw_lock=bool(flags & mav.GIMBAL_MANAGER_FLAGS_YAW_LOCK))
        return RESULT_ACCEPTED if ok else RESULT_DENIED
    if cmd.command == mav.MAV_CMD_REQUEST_MESSAGE:
        if not (math.isfinite(p[0]) and 0 <= p[0] < 2**24):
            return RESULT_DENIED if ap.flavour == "px4" else RESULT_FAILED
        return _request_message(ap, ep, round(p[0]))
    if cmd.command in LEGACY_REQUESTS:
        return _request_message(ap, ep, LEGACY_REQUESTS[cmd.command])
    return RESULT_UNSUPPORTED


def _request_message(ap: Autopilot, ep: Endpoint, msg_id: int) -> int:
    frame = ap.message_frame(ep.codec, msg_id)
    if frame is not None:
        # Before the ACK, as PX4 sends it (the stream's request_message, then the ack).
        ep.outbox.append(frame)
        return RESULT_ACCEPTED
    if ap.flavour == "ardupilot" and msg_id == mav.MAVLINK_MSG_ID_HOME_POSITION:
        return RESULT_ACCEPTED  # send_home_position() returns early until home is set
    return RESULT_DENIED if ap.flavour == "px4" else RESULT_FAILED


def _arm(ap: Autopilot, param1: float, param2: float) -> int:
    force = param2 == FORCE_MAGIC
    if param1 == 1.0:
        if ap.armed:
            return RESULT_ACCEPTED
        if not ap.ekf_ready and not force:
            ap.status_text(mav.MAV_SEVERITY_CRITICAL, "PreArm: EKF3 still initialising")
            return RESULT_FAILED
        if ap.mode in NOT_ARMABLE and not force:
            ap.status_text(mav.MAV_SEVERITY_CRITICAL, "Arm: Mode not armable")
            return RESULT_FAILED
        ap.armed = True
        ap.status_text(mav.MAV_SEVERITY_INFO, "Arming motors")
        return RESULT_ACCEPTED
    if param1 == 0.0:
        if not ap.armed:
            return RESULT_ACCEPTED
        if not ap.landed and not force:
            ap.status_text(mav.MAV_SEVERITY_CRITICAL, "Disarm: vehicle is flying")
            return RESULT_FAILED
        ap.armed = False
        ap.status_text(mav.MAV_SEVERITY_INFO, "Disarming motors")
        return RESULT_ACCEPTED
    return RESULT_DENIED


def _takeoff(ap: Autopilot, altitude_m: float) -> int:
    if not math.isfinite(altitude_m) or altitude_m <= 0.0:
        return RESULT_DENIED
    if not ap.armed or not ap.landed:
        return RESULT_FAILED
    if ap.flavour == "px4":
        ap.request_mode("AUTO_TAKEOFF")
    elif ap.mode != "GUIDED":
        return RESULT_FAILED
    ap.takeoff(altitude_m)
    return RESULT_ACCEPTED


def set_mode_by_number(ap: Autopilot, base_mode: int, custom_mode: int) -> int:
    """Mode change by custom mode number (command 176 or the SET_MODE message)."""
    if not base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
        return RESULT_FAILED
    name = ev.mode_name_for(ap.flavour, custom_mode)
    if name.startswith("UNKNOWN"):
        return RESULT_FAILED
    if ap.flavour == "px4" and name == "OFFBOARD" and ap.mode != "OFFBOARD" and \
            not ap.offboard_available():
        # PX4 commander: offboard mode needs a live setpoint stream before the switch.
        ap.status_text(mav.MAV_SEVERITY_CRITICAL, "Switching to Offboard is not available")
        return RESULT_TEMPORARILY_REJECTED
    if ap.flavour == "ardupilot" and name == "GUIDED" and ap.armed and not ap.ekf_ready:
        # ArduCopter mode.cpp set_mode: ModeGuided::init fails without a position estimate
        # (copter.position_ok()) while armed; the EKF starts over after a reboot.
        ap.status_text(mav.MAV_SEVERITY_WARNING, "Flight mode change failed")
        return RESULT_FAILED
    ap.request_mode(name)
    return RESULT_ACCEPTED
