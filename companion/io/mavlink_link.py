"""The companion's MAVLink link: a transport, the sans-IO codec, and what it learns.

:class:`MavlinkLink` is driven from the companion's one control loop: call
:meth:`MavlinkLink.poll` with the current time every iteration (no side
threads, so a stuck loop also stops the heartbeat, which is what an autopilot
needs to see). ``poll`` reads every pending datagram, decodes events, and:

- sends HEARTBEAT at 1 Hz (MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID,
  component 191, MAV_COMP_ID_ONBOARD_COMPUTER); once the autopilot is known our
  system id becomes its system id (a companion is part of the vehicle's system);
- tracks the autopilot's HEARTBEAT: flavour, mode name, armed, last seen;
- asks for LOCAL_POSITION_NED at 25 Hz (MAV_CMD_SET_MESSAGE_INTERVAL) when
  the autopilot appears, again when velocity goes stale, and after the
  autopilot comes back from silence (it may have rebooted and forgotten) or
  its boot time (LOCAL_POSITION_NED ``time_boot_ms``) goes back by more than
  ``REBOOT_BACKSTEP_S``: it rebooted, however short the gap (``reboots``);
- keeps the latest velocity with its receive time (never a position: the
  codec drops LOCAL_POSITION_NED's x, y, z);
- keeps the latest GIMBAL_DEVICE_ATTITUDE_STATUS (``gimbal_attitude``);
- asks for ATTITUDE at 20 Hz with the velocity and keeps its yaw, the heading
  (:meth:`MavlinkLink.heading_rad`), for the gimbal's pan (companion.core.pan_aim);
- logs once if the gimbal command is refused or never answered, and carries on;
- after a gap of more than ``STALL_DISCARD_S`` between two polls (the loop stalled: SIGSTOP, a
  starved CPU) drops unread what the transport queued meanwhile (``stale_bytes``): a UDP
  socket's full buffer keeps the stall's *oldest* datagrams, so without this the first polls
  would take seconds-old heartbeats, modes and velocities for news. The autopilot then counts
  as seen when it was last read, and its next heartbeat and velocity report restore it.

Flavours (mission ``mavlink.autopilot``): ``ardupilot`` is commanded in
GUIDED (custom mode 4); ``px4`` in OFFBOARD, which PX4 only enters after
setpoints have streamed: :meth:`MavlinkLink.set_mode` for OFFBOARD waits
until our setpoint stream is ``PX4_PRESTREAM_S`` old, then sends the switch.

Time is injected: every method that needs it takes ``now_s`` (any monotonic
clock in seconds); the wall clock is read only for the signing timestamp.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.config import MavlinkConfig
from companion.core.types import FloatArray, VelocityReport
from companion.errors import ConfigError
from companion.io.mavlink_transport import Transport, open_transport
from companion.protocol import mavlink_events as ev
from companion.protocol.mavlink_codec import MavlinkCodec, SigningConfig

log = logging.getLogger(__name__)

COMPONENT_ID = 191  # MAV_COMP_ID_ONBOARD_COMPUTER
AUTOPILOT_COMPONENT = 1  # MAV_COMP_ID_AUTOPILOT1
HEARTBEAT_PERIOD_S = 1.0
VELOCITY_INTERVAL_S = 0.04  # 25 Hz, above the 20 Hz the contract asks for
VELOCITY_STALE_S = 0.5
REQUEST_RETRY_S = 1.0
AUTOPILOT_LOST_S = 3.0
REBOOT_BACKSTEP_S = 1.0
ATTITUDE_INTERVAL_S = 0.05
"""ATTITUDE at 20 Hz: the heading for the gimbal's pan, two reports per gimbal command."""
HEADING_STALE_S = 0.5
"""A heading older than this is not used (the gimbal falls back to the axis alone)."""
"""The autopilot's boot time going back by more than this: it rebooted."""
STALL_DISCARD_S = VELOCITY_STALE_S
"""A gap between polls longer than this drops the transport's backlog (module docstring): a
velocity report queued in it may be older than the velocity's staleness limit."""
STALL_LOG_S = 5.0
"""At most one warning for the stalls within this, s (a starved loop stalls often)."""
GIMBAL_ACK_TIMEOUT_S = 2.0
PX4_PRESTREAM_S = 1.2


def load_signing_key(path: str | Path, key: str = "mavlink.signing_key_file") -> bytes:
    """A MAVLink 2 signing key file: 32 raw bytes (or 64 hex digits). ConfigError otherwise,
    naming the file and ``key`` (the setting that gave it)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ConfigError(f"{p}: {key}: cannot read: {exc}") from exc
    if len(raw) == 32:
        return raw
    text = raw.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            pass
    raise ConfigError(f"{p}: {key}: a key is 32 bytes (or 64 hex digits), got {len(raw)} bytes")


@dataclass(frozen=True, slots=True)
class AutopilotStatus:
    """What the last autopilot HEARTBEAT said, and when it came (link clock, s)."""

    system_id: int
    flavour: ev.Flavour
    mode: str
    armed: bool
    last_seen_s: float


class MavlinkLink:
    """The companion end of the MAVLink link (see the module docstring).

    Parameters
    ----------
    config
        The mission's ``mavlink`` section (url, autopilot, signing_key_file, type_mask,
        source_system).
    transport
        An already open transport (tests); default: opened from ``config.url``.
    wall_clock
        UNIX time source for the signing timestamp only.
    """

    def __init__(self, config: MavlinkConfig, transport: Transport | None = None,
                 wall_clock: Callable[[], float] = time.time) -> None:
        self.config = config
        self.flavour: ev.Flavour = config.autopilot
        key = load_signing_key(config.signing_key_file) if config.signing_key_file else None
        signing = SigningConfig(key, wall_clock()) if key is not None else None
        self.codec = MavlinkCodec(config.source_system, COMPONENT_ID, signing)
        self.transport = transport if transport is not None else open_transport(config.url)
        self.status: AutopilotStatus | None = None
        self.setpoints_sent = 0
        self.frames_sent = 0
        """Every frame handed to the transport (the received ones: ``codec.stats.frames``)."""
        self.statustexts: list[ev.StatusText] = []
        self._velocity: FloatArray | None = None
        self._velocity_at_s = -math.inf
        self._next_heartbeat_s = -math.inf
        self._next_request_s = -math.inf
        self._stream_since_s: float | None = None
        self._last_setpoint_s = -math.inf
        self._pending_mode: str | None = None
        self._next_mode_request_s = -math.inf
        self._gimbal_sent_at_s: float | None = None
        self._gimbal_answered = False
        self.gimbal_unsupported = False
        self.gimbal_attitude: ev.GimbalAttitude | None = None
        self._heading: float | None = None
        self._heading_at_s = -math.inf
        self._flavour_warned = False
        self._now_s = 0.0
        self._boot_s = -math.inf
        self.reboots = 0
        """Autopilot reboots seen (its boot time went back)."""
        self.stale_bytes = 0
        """Bytes dropped unread after stalls of the loop (``STALL_DISCARD_S``)."""
        self._polled_s: float | None = None
        self._next_stall_log_s = -math.inf

    @property
    def target_system(self) -> int:
        return self.status.system_id if self.status is not None else self.config.source_system

    def poll(self, now_s: float) -> list[ev.Event]:
        """Read and decode everything pending, then do the periodic duties. Returns the events."""
        self._now_s = now_s
        if self._polled_s is not None and now_s - self._polled_s > STALL_DISCARD_S:
            self._drop_backlog(now_s, now_s - self._polled_s)
        self._polled_s = now_s
        events: list[ev.Event] = []
        for data in self.transport.recv(now_s):
            self.codec.receive_data(data, frame_boundary=self.transport.datagram)
            for event in self.codec.events():
                self._on_event(event, now_s)
                events.append(event)
        if now_s >= self._next_heartbeat_s:
            self._next_heartbeat_s = now_s + HEARTBEAT_PERIOD_S
            self._send(self.codec.companion_heartbeat())
        if self.status is not None and self.autopilot_alive(now_s) and \
                self.velocity_age_s(now_s) > VELOCITY_STALE_S and now_s >= self._next_request_s:
            self._request_streams(now_s)
        self._gimbal_watchdog(now_s)
        self._pending_mode_switch(now_s)
        return events

    def _drop_backlog(self, now_s: float, gap_s: float) -> None:
        """What queued during a stall of ``gap_s``, dropped unread (module docstring)."""
        dropped = self.transport.discard(now_s) + self.codec.discard_buffered()
        self.stale_bytes += dropped
        if now_s < self._next_stall_log_s:
            return
        self._next_stall_log_s = now_s + STALL_LOG_S
        log.warning("the loop stalled %.1f s: dropped %d bytes of MAVLink queued meanwhile "
                    "unread (old news); waiting for fresh reports", gap_s, dropped)

    def _on_event(self, event: ev.Event, now_s: float) -> None:
        if isinstance(event, ev.AutopilotHeartbeat):
            if event.component_id != AUTOPILOT_COMPONENT:
                return
            back = self.status is None or not self.autopilot_alive(now_s)
            if self.status is not None and (event.mode != self.status.mode or
                                            event.armed != self.status.armed):
                log.info("autopilot: mode %s, %s", event.mode,
                         "armed" if event.armed else "disarmed")
            if event.flavour != self.flavour and not self._flavour_warned:
                self._flavour_warned = True
                log.warning("mission says autopilot %s but the heartbeat says %s; commanding "
                            "as %s", self.flavour, event.flavour, self.flavour)
            self.status = AutopilotStatus(event.system_id, event.flavour, event.mode,
                                          event.armed, now_s)
            self.codec.system_id = event.system_id
            if back:
                log.info("autopilot %d (%s) in %s", event.system_id, event.flavour, event.mode)
                self._next_request_s = -math.inf
                self._request_streams(now_s)
        elif isinstance(event, ev.LocalVelocity):
            if self.status is None or event.system_id == self.status.system_id:
                self._velocity = event.velocity_ned_m_s
                self._velocity_at_s = now_s
                if event.stamp_s < self._boot_s - REBOOT_BACKSTEP_S:
                    self.reboots += 1
                    log.warning("the autopilot rebooted (its boot time went back from %.1f s "
                                "to %.1f s): asking for the velocity stream again",
                                self._boot_s, event.stamp_s)
                    self._request_streams(now_s)
                self._boot_s = event.stamp_s
        elif isinstance(event, ev.GimbalAttitude):
            self.gimbal_attitude = event
        elif isinstance(event, ev.VehicleAttitude):
            if self.status is not None and event.system_id == self.status.system_id and \
                    event.component_id == AUTOPILOT_COMPONENT:
                self._heading = event.yaw_rad
                self._heading_at_s = now_s
        elif isinstance(event, ev.CommandAck):
            self._on_ack(event)
        elif isinstance(event, ev.StatusText):
            log.info("autopilot says: %s", event.text)
            self.statustexts = [*self.statustexts[-49:], event]

    def _on_ack(self, ack: ev.CommandAck) -> None:
        if ack.command == mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW:
            self._gimbal_answered = True
            if ack.result != mav.MAV_RESULT_ACCEPTED and not self.gimbal_unsupported:
                self.gimbal_unsupported = True
                log.warning("autopilot refused the gimbal command (MAV_RESULT %d); "
                            "flying without gimbal control", ack.result)
        elif ack.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL and \
                ack.result != mav.MAV_RESULT_ACCEPTED:
            log.warning("autopilot refused SET_MESSAGE_INTERVAL (MAV_RESULT %d)", ack.result)
        elif ack.command == mav.MAV_CMD_DO_SET_MODE and ack.result != mav.MAV_RESULT_ACCEPTED:
            log.warning("autopilot refused the mode change (MAV_RESULT %d)", ack.result)

    def _request_streams(self, now_s: float) -> None:
        self._next_request_s = now_s + REQUEST_RETRY_S
        self._send(self.codec.set_message_interval(
            self.target_system, AUTOPILOT_COMPONENT, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
            VELOCITY_INTERVAL_S))
        self._send(self.codec.set_message_interval(
            self.target_system, AUTOPILOT_COMPONENT, mav.MAVLINK_MSG_ID_ATTITUDE,
            ATTITUDE_INTERVAL_S))

    def _gimbal_watchdog(self, now_s: float) -> None:
        if self._gimbal_sent_at_s is None or self._gimbal_answered or self.gimbal_unsupported:
            return
        if now_s - self._gimbal_sent_at_s > GIMBAL_ACK_TIMEOUT_S:
            self.gimbal_unsupported = True
            log.warning("no answer to the gimbal command in %.0f s; flying without gimbal "
                        "control", GIMBAL_ACK_TIMEOUT_S)

    def _pending_mode_switch(self, now_s: float) -> None:
        if self._pending_mode is None:
            return
        if self.status is not None and self.status.mode == self._pending_mode:
            self._pending_mode = None
            return
        streaming = (self._stream_since_s is not None and
                     now_s - self._last_setpoint_s < 0.5 and
                     now_s - self._stream_since_s >= PX4_PRESTREAM_S)
        if streaming and now_s >= self._next_mode_request_s:
            self._next_mode_request_s = now_s + REQUEST_RETRY_S
            self._send(self.codec.set_mode(self.target_system, AUTOPILOT_COMPONENT,
                                           self.flavour, self._pending_mode))

    def _send(self, frame: bytes) -> None:
        self.transport.send(frame, self._now_s)
        self.frames_sent += 1

    def autopilot_alive(self, now_s: float, timeout_s: float = AUTOPILOT_LOST_S) -> bool:
        """An autopilot heartbeat came within ``timeout_s``."""
        return self.status is not None and now_s - self.status.last_seen_s <= timeout_s

    def in_control(self, now_s: float, timeout_s: float = AUTOPILOT_LOST_S) -> bool:
        """Alive, armed and in the mode we command in (GUIDED or OFFBOARD)."""
        return (self.autopilot_alive(now_s, timeout_s) and self.status is not None
                and self.status.armed and self.status.mode == ev.intent_mode(self.flavour, "control"))

    @property
    def frames_rejected(self) -> int:
        """Frames the codec dropped for the peer's or the link's fault (bad CRC, header...)."""
        return self.codec.stats.rejected

    @property
    def bytes_discarded(self) -> int:
        """Bytes skipped while looking for a frame start (garbage between frames)."""
        return self.codec.stats.bytes_discarded

    def velocity(self) -> VelocityReport | None:
        """Latest reported velocity (NED m/s) stamped with its receive time, or None."""
        if self._velocity is None:
            return None
        return VelocityReport(stamp_s=self._velocity_at_s, velocity_ned_m_s=self._velocity)

    def heading_rad(self, now_s: float) -> float | None:
        """The vehicle's heading (ATTITUDE's yaw, rad from north) if received within
        ``HEADING_STALE_S``, else None."""
        if self._heading is None or now_s - self._heading_at_s > HEADING_STALE_S:
            return None
        return self._heading

    def velocity_age_s(self, now_s: float) -> float:
        """Seconds since the last velocity report (inf if none yet)."""
        return now_s - self._velocity_at_s

    def _note_setpoint(self) -> None:
        now = self._now_s
        if self._stream_since_s is None or now - self._last_setpoint_s > 0.5:
            self._stream_since_s = now
        self._last_setpoint_s = now
        self.setpoints_sent += 1

    def send_accel(self, accel_ned_m_s2: FloatArray | list[float]) -> None:
        """Acceleration setpoint, NED m/s^2, with the mission's type_mask (1087 or 3135)."""
        self._note_setpoint()
        self._send(self.codec.accel_setpoint(self.target_system, AUTOPILOT_COMPONENT,
                                             np.asarray(accel_ned_m_s2, dtype=np.float64),
                                             type_mask=self.config.type_mask))

    def send_velocity(self, velocity_ned_m_s: FloatArray, accel_ned_m_s2: FloatArray) -> None:
        """Velocity setpoint with acceleration feed-forward, NED (mask 1031; mission
        ``mavlink.setpoint: velocity``)."""
        self._note_setpoint()
        self._send(self.codec.velocity_setpoint(self.target_system, AUTOPILOT_COMPONENT,
                                                np.asarray(velocity_ned_m_s, dtype=np.float64),
                                                np.asarray(accel_ned_m_s2, dtype=np.float64)))

    def send_stop(self) -> None:
        """Zero-velocity setpoint (mask 1479): the way to stop, never a silent link."""
        self._note_setpoint()
        self._send(self.codec.stop_setpoint(self.target_system, AUTOPILOT_COMPONENT))

    def send_gimbal(self, pitch_rad: float, yaw_rad: float) -> None:
        """Point the camera: earth-frame pitch (up +) and yaw (rad). Skipped once unsupported."""
        if self.gimbal_unsupported:
            return
        if self._gimbal_sent_at_s is None:
            self._gimbal_sent_at_s = self._now_s
        self._send(self.codec.gimbal_pitch_yaw(self.target_system, AUTOPILOT_COMPONENT,
                                               pitch_rad, yaw_rad))

    def send_statustext(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        """STATUSTEXT to the autopilot (and on to the ground station); cut to 50 bytes."""
        raw = text.encode("utf-8")[:50].decode("utf-8", "ignore")
        self._send(self.codec.statustext(severity, raw))

    def request(self, intent: ev.Intent) -> None:
        """Ask the autopilot for an intent (``control``, ``hold``, ``land``): the flavour's mode
        of :data:`companion.protocol.mavlink_events.INTENT_MODES`, sent by :meth:`set_mode`."""
        self.set_mode(ev.intent_mode(self.flavour, intent))

    def set_mode(self, name: str) -> None:
        """Ask for a mode by the codec's name. px4 OFFBOARD waits for a setpoint stream first
        (see the module docstring).

        Raises
        ------
        LocalProtocolError
            ``name`` is not a mode of this flavour (nothing is sent).
        """
        if self.flavour == "px4" and name == "OFFBOARD":
            self._pending_mode = name
            self._next_mode_request_s = -math.inf
            self._pending_mode_switch(self._now_s)
            return
        self._send(self.codec.set_mode(self.target_system, AUTOPILOT_COMPONENT, self.flavour,
                                       name))

    def close(self) -> None:
        """Close the transport."""
        self.transport.close()
