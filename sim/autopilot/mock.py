"""Mock ArduPilot-Copter-4.x-like autopilot (or PX4-like), MAVLink in, MAVLink out, no I/O.

:class:`MockAutopilot` is a state machine on simulated time. The caller (the
``homing sim`` node, or a test) feeds each link's received bytes with
:meth:`MockAutopilot.receive`, advances physics with :meth:`MockAutopilot.step`
and writes what :meth:`MockAutopilot.drain` returns to each link. Every link has
its own :class:`~companion.protocol.mavlink_codec.MavlinkCodec` (sequence,
signing, counters), as ArduPilot has one channel per serial/UDP port.

What it does, after ArduCopter (``GCS_MAVLink_Copter.cpp``, ``mode_guided.cpp``,
``GCS_Common.cpp``) and PX4 (``mavlink_receiver.cpp``, commander offboard rules):

- HEARTBEAT at 1 Hz on every link: MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_ARDUPILOTMEGA
  (or MAV_AUTOPILOT_PX4), base mode with CUSTOM_MODE_ENABLED and SAFETY_ARMED,
  the Copter (or PX4) custom mode. Streams SYS_STATUS, ATTITUDE (tilt from the
  achieved acceleration), LOCAL_POSITION_NED (position shifted by the world's
  ``position_report_offset_m``; velocity with noise) and
  GIMBAL_DEVICE_ATTITUDE_STATUS at per-link intervals (:mod:`sim.autopilot.streams`).
- COMMAND_LONG -> COMMAND_ACK on the link it came from (:mod:`sim.autopilot.commands`):
  400, 22, 176, 511, 1000 handled, everything else MAV_RESULT_UNSUPPORTED.
  SET_MODE taken (and acked with command id 11, as ArduPilot does).
- SET_POSITION_TARGET_LOCAL_NED in GUIDED only (ArduPilot drops it silently
  otherwise: ``if (!copter.flightmode->in_guided_mode()) return;``), read by
  :func:`sim.autopilot.guidance.interpret_setpoint`. The last acceleration or velocity
  setpoint is held for GUID_TIMEOUT (3 s, ``ModeGuided::accel_control_run``:
  "set velocity to zero ... if no updates received for 3 seconds"), then the
  vehicle brakes to a hover.
- px4: setpoints are taken in any mode but act only in OFFBOARD. A vehicle that
  starts airborne is in Hold (AUTO_LOITER): a real PX4 cannot sit in OFFBOARD
  without a setpoint stream. OFFBOARD is accepted once a setpoint came within
  COM_OF_LOSS_T (one is enough: ``HealthAndArmingChecks/checks/offboardCheck.cpp``
  sets ``offboard_control_signal_lost`` from the age of the last
  offboard_control_mode; measured on PX4 SITL, main of 2026-03: accepted after
  one setpoint); in OFFBOARD, COM_OF_LOSS_T (1 s) without one triggers the loss
  action (``failsafe/failsafe.cpp`` ``fromOffboardLossActParam(COM_OBL_RC_ACT)``;
  measured without RC: Return, AUTO_RTL), the world's ``autopilot.offboard_loss_action``.
- The autopilot's velocity estimate (:class:`sim.lockstep.vehicle.VelocityEstimate`)
  carries the world's bias and noise: LOCAL_POSITION_NED and GLOBAL_POSITION_INT
  report it, and the mock's own velocity loops fly on it, as a real EKF feeds its
  controllers; the achieved acceleration has the world's scale and offset.
- A ground start (``start_airborne: false``), ArduPilot: the mode resets to
  STABILIZE ``autopilot.boot_mode_reset_s`` after the first frame from a peer
  (ArduCopter SITL: ~2.5 s after the first connection, an earlier GUIDED is lost);
  arming is refused until ``autopilot.ekf_ready_s`` (SITL: ~42 s, the EKF using GPS).
- EXTENDED_SYS_STATE (landed state) on both flavours, as both autopilots send it
  (MAVSDK's ``in_air`` reads it), and GLOBAL_POSITION_INT about ``autopilot.origin``.
- Messages on request (MAV_CMD_REQUEST_MESSAGE, :mod:`sim.autopilot.commands`): the streamed
  ones, AUTOPILOT_VERSION (the SITL's version; only the capabilities the mock serves) and
  HOME_POSITION (the start, once the EKF is ready; px4 also streams it at 0.5 Hz). SYS_STATUS
  carries the sensor bits and the pre-arm check health, as MAVSDK's ``health`` reads them.
- Faults from the world: ``link_cut`` drops MAVLink both ways, ``mode`` has
  the pilot switch to a mode and back to GUIDED (OFFBOARD) after ``duration_s``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.protocol import mavlink_events as ev
from companion.protocol.mavlink_codec import MavlinkCodec, SigningConfig
from sim.autopilot import commands, reboot
from sim.autopilot.gimbal import Gimbal
from sim.autopilot.guidance import Target, control, interpret_setpoint, tilt_from_accel, update_heading
from sim.autopilot.streams import DEFAULT_INTERVALS_S, PX4_INTERVALS_S, StreamTable
from sim.lockstep.truth import SimTruth
from sim.lockstep.vehicle import VehicleState, step
from sim.lockstep.world import World, vehicle_model

GUIDED_MODES = {f: modes["control"] for f, modes in ev.INTENT_MODES.items()}
HOLD_MODES = {f: modes["hold"] for f, modes in ev.INTENT_MODES.items()}
GROUND_MODES = {"ardupilot": "STABILIZE", "px4": "POSCTL"}
AIRBORNE_MODES = {"ardupilot": GUIDED_MODES["ardupilot"], "px4": HOLD_MODES["px4"]}
"""The mode of a vehicle that starts airborne: ArduPilot in GUIDED (a convenience of the
mock: the companion flies at once), PX4 in Hold (it cannot be in OFFBOARD without a
stream; the pilot selects OFFBOARD once the companion streams)."""
LOSS_MODES = {"rtl": "AUTO_RTL", "hold": "AUTO_LOITER", "land": "AUTO_LAND"}
EARTH_RADIUS_M = 6378137.0
TARGET_MODES = {"AUTO", "RTL", "LOITER", "GUIDED", "CIRCLE", "POSHOLD", "BRAKE", "SMART_RTL",
                "OFFBOARD", "POSCTL", "AUTO_LOITER", "AUTO_RTL", "AUTO_MISSION"}
SENSORS_PRESENT = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                   | mav.MAV_SYS_STATUS_SENSOR_GPS | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
                   | mav.MAV_SYS_STATUS_SENSOR_BATTERY | mav.MAV_SYS_STATUS_AHRS)
"""SYS_STATUS sensors both autopilots report present, enabled and (here, always) healthy:
ArduPilot ``GCS.cpp`` ``update_sensor_status_flags``, PX4 ``streams/SYS_STATUS.hpp``
(``fillOutComponent`` per health component). MAVSDK's health (global position ok: GPS present
and healthy) reads them."""
FLIGHT_SW_VERSIONS = {"px4": (1 << 24) | (18 << 16), "ardupilot": (4 << 24) | (7 << 16)}
"""AUTOPILOT_VERSION.flight_sw_version, major << 24 | minor << 16 | patch << 8 | type, of the
SITLs the mock follows: PX4 v1.18.0-dev (``version.c`` FIRMWARE_TYPE_DEV 0), ArduCopter
V4.7.0-dev (``GCS_Common.cpp`` ``send_autopilot_version``, FIRMWARE_VERSION_TYPE_DEV 0)."""
CAPABILITIES = (mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED)
"""What the mock implements, no more: PX4 and ArduPilot also claim parameters, missions, FTP
and COMMAND_INT, which the mock does not serve, so a client must not be told it can use them."""
MOCK_UID = 0x484F4D494E470000


@dataclass(frozen=True, slots=True)
class AutopilotParams:
    """Autopilot constants, with the parameter each one mimics."""

    flavour: ev.Flavour = "ardupilot"
    system_id: int = 1
    component_id: int = 1
    guid_timeout_s: float = 3.0          # ArduCopter GUID_TIMEOUT
    offboard_loss_s: float = 1.0         # PX4 COM_OF_LOSS_T
    offboard_prestream_s: float = 0.0    # PX4 main 2026-03: one setpoint makes OFFBOARD available
    offboard_loss_action: str = "rtl"    # PX4 COM_OBL_RC_ACT without RC: rtl | hold | land
    ekf_ready_s: float = 5.0             # pre-arm checks (EKF) pass after this much time
    boot_mode_reset_s: float | None = 2.5  # ArduCopter: STABILIZE this long after first contact
    land_speed_m_s: float = 0.5          # ArduCopter LAND_SPEED 50 cm/s
    takeoff_speed_m_s: float = 2.5       # ArduCopter WPNAV_SPEED_UP 250 cm/s


@dataclass(slots=True)
class Link:
    """One MAVLink endpoint of the autopilot: its codec, streams and outgoing frames."""

    codec: MavlinkCodec
    streams: StreamTable
    outbox: list[bytes] = field(default_factory=list)
    dropped_link_cut: int = 0


@dataclass(slots=True)
class Counters:
    setpoints_taken: int = 0
    setpoints_dropped_mode: int = 0
    commands: int = 0


class MockAutopilot:
    """The mock autopilot driving :func:`sim.lockstep.vehicle.step` (see the module docstring).

    Parameters
    ----------
    world
        The world: start, vehicle constants, flavour, faults, landmarks (gimbal aim).
    links
        Number of MAVLink endpoints (companion, ground stations).
    start_unix_s
        Wall time of t = 0 (stamps, signing timestamps).
    signing_key
        32-byte MAVLink 2 signing key for every link, or None.
    rng
        Noise source (reported velocity).
    """

    def __init__(self, world: World, links: int = 1, *, start_unix_s: float = 0.0,
                 signing_key: bytes | None = None, rng: np.random.Generator | None = None,
                 params: AutopilotParams | None = None) -> None:
        flavour: ev.Flavour = world.file.mavlink.flavour
        apc = world.file.autopilot
        self.params = params or AutopilotParams(
            flavour=flavour, offboard_loss_action=apc.offboard_loss_action,
            ekf_ready_s=apc.ekf_ready_s, boot_mode_reset_s=apc.boot_mode_reset_s)
        self.flavour = self.params.flavour
        self.world = world
        self.start_unix_s = start_unix_s
        self.t_s = 0.0
        self._rng = rng if rng is not None else np.random.default_rng(world.file.seed)
        vc = world.vehicle
        self.vehicle_params, self.velocity_estimate = vehicle_model(world, self._rng)
        self._offset = np.asarray(vc.position_report_offset_m, dtype=np.float64)
        self._origin = apc.origin
        start = np.asarray(world.start_m, dtype=np.float64).copy()
        airborne = world.file.start_airborne
        if not airborne:
            start[2] = 0.0
        self.state = VehicleState.at_rest(start, world.start_velocity_m_s if airborne else None)
        self.home_m = start.copy()
        self.gimbal = Gimbal.aimed_at(start, world.landmarks_m)
        self.armed = airborne
        self.landed = not airborne
        self.mode = AIRBORNE_MODES[self.flavour] if airborne else GROUND_MODES[self.flavour]
        self.intended_mode = self.mode
        """PX4: the mode the pilot asked for last; a failsafe fallback flies another until it
        clears (``failsafe.cpp`` user_intended_mode)."""
        self.target = Target.hold() if airborne else Target.simple("idle")
        self.stream_started_s: float | None = None
        self.last_setpoint_s: float | None = None
        self.counters = Counters()
        self.signing_key = signing_key
        self.boot_s = 0.0
        """Simulated time of the last boot (0, or the end of a ``reboot`` fault)."""
        self.reboots = 0
        signing = (SigningConfig(signing_key, start_unix_s) if signing_key is not None else None)
        defaults = PX4_INTERVALS_S if self.flavour == "px4" else DEFAULT_INTERVALS_S
        self.links = [
            Link(MavlinkCodec(self.params.system_id, self.params.component_id, signing),
                 StreamTable(dict(defaults)))
            for _ in range(links)
        ]
        self._next_heartbeat_s = 0.0
        self._fault_active: set[int] = set()
        self._first_contact_s: float | None = None
        self._boot_reset_done = airborne
        self._taking_off = False

    @property
    def time_boot_ms(self) -> int:
        return int((self.t_s - self.boot_s) * 1000.0)

    @property
    def ekf_ready(self) -> bool:
        """The estimator has a position: ``autopilot.ekf_ready_s`` after the last boot."""
        if self.reboots == 0 and self.world.file.start_airborne:
            return True  # a vehicle that starts in the air has long had its position
        return self.t_s - self.boot_s >= self.params.ekf_ready_s

    @property
    def custom_mode(self) -> int:
        value = ev.custom_mode_for(self.flavour, self.mode)
        return 0 if value is None else value

    @property
    def in_guided(self) -> bool:
        return self.mode == GUIDED_MODES[self.flavour]

    def link_cut(self) -> bool:
        """True while a ``link_cut`` fault is active."""
        return any(f.kind == "link_cut" and f.at_s <= self.t_s < f.at_s + f.duration_s
                   for f in self.world.file.faults)

    def receive(self, link: int, data: bytes, *, frame_boundary: bool = False) -> None:
        """Bytes from endpoint ``link``: decode and act on every complete message.

        ``frame_boundary``: ``data`` is one whole datagram (see ``MavlinkCodec.receive_data``).
        """
        ep = self.links[link]
        if reboot.rebooting(self):
            return  # a board that is booting reads nothing
        if self.link_cut():
            ep.dropped_link_cut += 1
            return
        ep.codec.receive_data(data, frame_boundary=frame_boundary)
        for event in ep.codec.events():
            if self._first_contact_s is None:
                self._first_contact_s = self.t_s
            self._handle(ep, event)

    def _handle(self, ep: Link, event: ev.Event) -> None:
        if isinstance(event, ev.SetPositionTarget):
            self._setpoint(event)
        elif isinstance(event, ev.CommandLong):
            self.counters.commands += 1
            result = commands.handle_command(self, ep, event)
            ep.outbox.append(ep.codec.command_ack(event.command, result, event.system_id,
                                                  event.component_id))
        elif isinstance(event, ev.SetMode):
            result = commands.set_mode_by_number(self, event.base_mode, event.custom_mode)
            ep.outbox.append(ep.codec.command_ack(mav.MAVLINK_MSG_ID_SET_MODE, result,
                                                  event.system_id, event.component_id))

    def _setpoint(self, sp: ev.SetPositionTarget) -> None:
        now = self.t_s
        if self.flavour == "px4":
            # PX4 takes setpoints in any mode (they make OFFBOARD available) but acts on them
            # only in OFFBOARD; a gap of COM_OF_LOSS_T or more (the signal was lost) restarts
            # the stream.
            if self.last_setpoint_s is None or now - self.last_setpoint_s >= \
                    self.params.offboard_loss_s:
                self.stream_started_s = now
            self.last_setpoint_s = now
            if not self.in_guided:
                self.counters.setpoints_dropped_mode += 1
                return
        elif not self.in_guided:
            self.counters.setpoints_dropped_mode += 1
            return
        if self.landed:
            self.counters.setpoints_dropped_mode += 1
            return
        self.counters.setpoints_taken += 1
        self.target = interpret_setpoint(sp, self.state, now)

    def offboard_available(self) -> bool:
        """PX4: a setpoint within COM_OF_LOSS_T (and streamed for ``offboard_prestream_s``).

        Recent while younger than COM_OF_LOSS_T: ``offboardCheck.cpp``, ``data_is_recent =
        hrt_absolute_time() < offboard_control_mode.timestamp + COM_OF_LOSS_T``.
        """
        if self.stream_started_s is None or self.last_setpoint_s is None:
            return False
        fresh = self.t_s - self.last_setpoint_s < self.params.offboard_loss_s
        return fresh and self.t_s - self.stream_started_s >= self.params.offboard_prestream_s

    def request_mode(self, name: str) -> None:
        """A mode chosen by the pilot or a ground station: it becomes the intended mode."""
        self.intended_mode = name
        self.enter_mode(name)

    def enter_mode(self, name: str) -> None:
        """Switch mode and set the target that mode implies (no checks: callers check)."""
        if name == self.mode:
            return
        self.mode = name
        if self.landed:
            self.target = Target.simple("idle", self.t_s)
        elif name in ("LAND", "AUTO_LAND"):
            self.target = Target.simple("land", self.t_s)
        elif name in ("RTL", "AUTO_RTL"):
            self.target = replace(Target.simple("position", self.t_s),
                                  position_m=np.array([self.home_m[0], self.home_m[1],
                                                       min(self.state.position_m[2], -15.0)]))
        else:
            self.target = Target.hold(self.t_s)

    def status_text(self, severity: int, text: str) -> None:
        """Queue a STATUSTEXT on every link."""
        for ep in self.links:
            ep.outbox.append(ep.codec.statustext(severity, text[:50]))

    def _faults(self) -> None:
        for idx, fault in enumerate(self.world.file.faults):
            if fault.kind in ("reboot", "reposition"):
                reboot.apply(self, idx, fault)
            if fault.kind != "mode":
                continue
            active = fault.at_s <= self.t_s < fault.at_s + fault.duration_s
            if active and idx not in self._fault_active:
                self._fault_active.add(idx)
                self.request_mode(fault.mode)
            elif not active and idx in self._fault_active:
                self._fault_active.discard(idx)
                # The pilot puts the switch back; the harness forces it (no pre-stream
                # check) and, for px4, gives the companion COM_OF_LOSS_T to resume streaming.
                self.request_mode(GUIDED_MODES[self.flavour])
                self.last_setpoint_s = self.t_s

    def _timeouts(self) -> None:
        now = self.t_s
        if self.flavour == "ardupilot":
            if self.in_guided and self.target.kind in ("accel", "velocity") and \
                    now - self.target.received_s > self.params.guid_timeout_s:
                self.target = Target.hold(now)
        elif self.intended_mode == "OFFBOARD":
            # PX4 failsafe.cpp checkModeFallback: while the user's intended mode is OFFBOARD and
            # offboard_control_signal_lost (no setpoint for COM_OF_LOSS_T), the vehicle flies
            # the COM_OBL_RC_ACT fallback (no RC: Return); the fallback clears as soon as the
            # signal is back, and the vehicle is in OFFBOARD again (seen on PX4 SITL: 0.4 s
            # after the setpoints resumed). The intended mode changes only by a mode request.
            lost = not self.offboard_available()
            if lost and self.in_guided:
                self.status_text(mav.MAV_SEVERITY_WARNING, "Failsafe: offboard control lost")
                self.enter_mode(LOSS_MODES[self.params.offboard_loss_action])
            elif not lost and not self.in_guided:
                self.status_text(mav.MAV_SEVERITY_INFO, "Failsafe cleared: offboard control back")
                self.enter_mode("OFFBOARD")
        if not self._boot_reset_done and self.flavour == "ardupilot" and \
                self.params.boot_mode_reset_s is not None and self._first_contact_s is not None \
                and now - self._first_contact_s >= self.params.boot_mode_reset_s:
            # ArduCopter SITL: the mode is reset to STABILIZE about 2.5 s after the first
            # connection; a GUIDED request sent before is lost (measured, docs/interfaces.md).
            self._boot_reset_done = True
            if self.landed and not self.armed:
                self.enter_mode(GROUND_MODES["ardupilot"])
        if self.target.kind == "land" and self.landed:
            self.armed = False
            self.target = Target.simple("idle", now)
        if self.target.kind == "position" and self.mode in ("RTL", "AUTO_RTL") and \
                self.target.position_m is not None and \
                float(np.linalg.norm(self.target.position_m - self.state.position_m)) < 0.5:
            self.target = Target.simple("land", now)
        if self._taking_off and (self.target.kind != "position" or self.target.position_m is None
                                 or float(np.linalg.norm(self.target.position_m
                                                         - self.state.position_m)) < 0.3):
            self._taking_off = False
        if self.mode == "AUTO_TAKEOFF" and self.target.position_m is not None and \
                float(np.linalg.norm(self.target.position_m - self.state.position_m)) < 0.3:
            self.request_mode(HOLD_MODES["px4"])

    def step(self, dt_s: float) -> None:
        """Advance the world by ``dt_s``: faults, timeouts, control, physics, gimbal, telemetry."""
        self._faults()
        self._timeouts()
        if not self.armed:
            self.target = Target.simple("fall" if not self.landed else "idle", self.t_s)
        estimate = self.velocity_estimate
        self.target, accel_cmd = control(self.target, self.state, self.params.land_speed_m_s,
                                         estimate.estimate(self.state.velocity_m_s))
        heading = update_heading(self.target, self.state, dt_s)
        new = step(self.state, accel_cmd, dt_s, self.vehicle_params, self.world.wind_m_s)
        estimate.step(dt_s)
        self.state = replace(new, heading_rad=heading)
        self.landed = bool(self.state.position_m[2] >= 0.0 and self.state.velocity_m_s[2] >= 0.0
                           and (self.target.kind in ("land", "idle", "fall")))
        self.gimbal.step(dt_s, heading)
        self.t_s += dt_s
        self._telemetry()

    def _telemetry(self) -> None:
        now = self.t_s
        heartbeat = now >= self._next_heartbeat_s
        if heartbeat:
            self._next_heartbeat_s = now + 1.0
        for ep in self.links:
            if heartbeat:
                ep.outbox.append(self._heartbeat(ep.codec))
            for msg_id in ep.streams.due(now):
                frame = self.message_frame(ep.codec, msg_id)
                if frame is not None:
                    ep.outbox.append(frame)

    def _heartbeat(self, codec: MavlinkCodec) -> bytes:
        # ArduCopter GCS_MAVLINK_Copter::base_mode(): STABILIZE and MANUAL_INPUT always,
        # GUIDED_ENABLED in the modes that fly to targets, SAFETY_ARMED when armed.
        base = (mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
                | mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
        if self.armed:
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        if self.mode in TARGET_MODES:
            base |= mav.MAV_MODE_FLAG_GUIDED_ENABLED
        autopilot = (mav.MAV_AUTOPILOT_PX4 if self.flavour == "px4"
                     else mav.MAV_AUTOPILOT_ARDUPILOTMEGA)
        status = mav.MAV_STATE_STANDBY if self.landed else mav.MAV_STATE_ACTIVE
        return codec.heartbeat(mav.MAV_TYPE_QUADROTOR, autopilot, base, self.custom_mode, status)

    @property
    def home_valid(self) -> bool:
        """Home is known once the EKF has a position (pre-arm checks pass) or the vehicle is armed."""
        return self.armed or self.ekf_ready

    @property
    def armable(self) -> bool:
        """SYS_STATUS MAV_SYS_STATUS_PREARM_CHECK healthy: ArduPilot ``GCS.cpp`` "healthy if armed
        or checks are passing"; PX4 ``SYS_STATUS.hpp`` when arming is possible in the current
        mode. The mock's checks are those of command 400 (:mod:`sim.autopilot.commands`)."""
        return self.armed or (self.ekf_ready
                              and self.mode not in commands.NOT_ARMABLE)

    def message_frame(self, codec: MavlinkCodec, msg_id: int) -> bytes | None:
        """Message ``msg_id`` as it stands now, framed by ``codec`` (a stream, or an answer to
        MAV_CMD_REQUEST_MESSAGE); None when the mock has no such message to send: an id it
        does not produce, or HOME_POSITION before home is known (PX4 ``HOME_POSITION.hpp``
        sends only a valid home)."""
        if msg_id == mav.MAVLINK_MSG_ID_HEARTBEAT:
            return self._heartbeat(codec)
        if msg_id == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return codec.autopilot_version(CAPABILITIES, FLIGHT_SW_VERSIONS[self.flavour],
                                           MOCK_UID + self.params.system_id)
        if msg_id == mav.MAVLINK_MSG_ID_HOME_POSITION:
            if not self.home_valid:
                return None
            lat, lon, alt = self._geodetic(self.home_m + self._offset)
            return codec.home_position(round(self.t_s * 1e6), lat, lon, alt,
                                       self.home_m + self._offset)
        if msg_id == mav.MAVLINK_MSG_ID_SYS_STATUS:
            remaining = max(0, 100 - int(self.t_s / 30.0))
            # ArduPilot reports PREARM_CHECK present and enabled; PX4 only sets its health bit.
            present = SENSORS_PRESENT | (mav.MAV_SYS_STATUS_PREARM_CHECK
                                         if self.flavour == "ardupilot" else 0)
            health = SENSORS_PRESENT | (mav.MAV_SYS_STATUS_PREARM_CHECK if self.armable else 0)
            return codec.sys_status(12600 - 10 * (100 - remaining), remaining, sensors=present,
                                    health=health)
        if msg_id in DEFAULT_INTERVALS_S:
            return self._stream_message(codec, msg_id)
        return None

    def _stream_message(self, codec: MavlinkCodec, msg_id: int) -> bytes | None:
        t_ms = self.time_boot_ms
        if msg_id == mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            vel = self.velocity_estimate.report(self.state.velocity_m_s)
            return codec.local_position_ned(t_ms, self.state.position_m + self._offset, vel)
        if msg_id == mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            return self._global_position(codec, t_ms)
        if msg_id == mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            return codec.extended_sys_state(self.landed_state)
        if msg_id == mav.MAVLINK_MSG_ID_ATTITUDE:
            roll, pitch = tilt_from_accel(self.state.accel_m_s2, self.state.heading_rad)
            return codec.attitude(t_ms, roll, pitch, self.state.heading_rad)
        if msg_id == mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS:
            flags = mav.GIMBAL_DEVICE_FLAGS_YAW_LOCK | mav.GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME
            return codec.gimbal_device_attitude_status(t_ms, self.gimbal.pitch_rad,
                                                       self.gimbal.yaw_rad, flags)
        return None

    @property
    def landed_state(self) -> int:
        """MAV_LANDED_STATE: on the ground, taking off, landing or in the air."""
        if self.landed:
            return int(mav.MAV_LANDED_STATE_ON_GROUND)
        if self.target.kind == "land":
            return int(mav.MAV_LANDED_STATE_LANDING)
        climbing = self.target.kind == "position" and self.mode in ("GUIDED", "AUTO_TAKEOFF") \
            and self.target.position_m is not None and self._taking_off
        return int(mav.MAV_LANDED_STATE_TAKEOFF if climbing else mav.MAV_LANDED_STATE_IN_AIR)

    def _global_position(self, codec: MavlinkCodec, t_ms: int) -> bytes:
        """GLOBAL_POSITION_INT about the world's origin (flat earth: metres to degrees).

        ``relative_alt`` is the height above home, offset-free: the report offset shifts the
        position and home alike (HOME_POSITION is reported shifted too).
        """
        pos = self.state.position_m + self._offset
        lat, lon, alt = self._geodetic(pos)
        vel = self.velocity_estimate.estimate(self.state.velocity_m_s)
        height_m = float(self.home_m[2] - self.state.position_m[2])
        return codec.global_position_int(t_ms, lat, lon, alt, height_m, vel,
                                         self.state.heading_rad)

    def _geodetic(self, position_m: np.ndarray) -> tuple[float, float, float]:
        """Latitude, longitude (deg) and altitude (m AMSL) of a local NED position (flat earth)."""
        lat0, lon0, alt0 = self._origin
        lat = lat0 + np.degrees(position_m[0] / EARTH_RADIUS_M)
        lon = lon0 + np.degrees(position_m[1] / (EARTH_RADIUS_M * np.cos(np.radians(lat0))))
        return float(lat), float(lon), alt0 - float(position_m[2])

    def drain(self) -> list[list[bytes]]:
        """Frames to send, one list per link (empty while a ``link_cut`` fault is active)."""
        out = []
        cut = self.link_cut() or reboot.rebooting(self)
        for ep in self.links:
            out.append([] if cut else ep.outbox)
            ep.outbox = []
        return out

    def truth(self) -> SimTruth:
        """Truth for plugins (camera node, truth output)."""
        return SimTruth(t_s=self.t_s, stamp_s=self.start_unix_s + self.t_s,
                        position_m=self.state.position_m.copy(),
                        velocity_m_s=self.state.velocity_m_s.copy(),
                        camera_axis_ned=self.gimbal.axis_ned)

    def takeoff(self, altitude_m: float) -> None:
        """Climb to ``altitude_m`` above home at the takeoff speed, holding the horizontal point."""
        self.landed = False
        self._taking_off = True
        goal = self.state.position_m.copy()
        goal[2] = self.home_m[2] - altitude_m
        self.target = replace(Target.simple("position", self.t_s), position_m=goal)
