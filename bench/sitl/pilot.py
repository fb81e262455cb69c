"""The pilot: what a ground-station user does before and after the companion flies.

Plain pymavlink on the GCS link (:class:`bench.sitl.link.AutopilotLink`); the mode names come
from the project's intent table (:func:`companion.protocol.mavlink_events.intent_mode`).

ArduCopter: heartbeat, GPS fix and EKF position, GUIDED re-sent until HEARTBEAT says
custom_mode 4 (the firmware resets to STABILIZE about 2.5 s after the first connection),
arming retried until the EKF uses GPS (about 42 s), NAV_TAKEOFF to the start height, a GUIDED
position setpoint to the start, then a wait until the vehicle is still there; ``homing fly``
then takes over in GUIDED. Its RC throttle input defaults to 1000 without a transmitter
(``AP_RCProtocol_UDP.cpp`` ``set_default_pwm_input_values``), so LOITER after the hand-over
would descend: with ``--rc-centre`` the pilot sends centred sticks (RC_CHANNELS_OVERRIDE).

PX4: arming retried, NAV_TAKEOFF, OFFBOARD position setpoints streamed by the pilot to the
start, Hold (AUTO_LOITER), a wait until still; ``homing fly`` starts (it streams stop
setpoints while it waits), and after 1.5 s of that stream the pilot selects OFFBOARD, as a
user would (as :class:`sim.pilot.DemoPilot` does for the mock). The streams the pilot does not
read (~400 messages/s) are switched off.

The setpoints to the start are the true start plus the offset of the autopilot's local frame
from the truth, refreshed every second.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import threading
import time
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from bench.sitl.companion import CompanionProcess, StatusLog
from bench.sitl.errors import SetupError
from bench.sitl.link import AutopilotLink, LinkState
from bench.sitl.truth import Projection, TruthStore, interp_rows
from companion.protocol.mavlink_events import intent_mode
from sim.lockstep.metrics import ARRIVAL_SPEED_M_S

log = logging.getLogger("sitl_flight")

PX4_OFFBOARD_STREAM_S = 1.5
"""PX4 SITL accepted OFFBOARD and held it after a 1.5 s setpoint stream (docs/sitl.md)."""


class Pilot:
    """What a ground-station user does before and after the companion flies."""

    def __init__(self, link: AutopilotLink, truth: TruthStore, args: argparse.Namespace) -> None:
        self.link = link
        self.truth = truth
        self.args = args
        self.control_mode = intent_mode(link.flavour, "control")  # type: ignore[arg-type]
        self.hold_mode = intent_mode(link.flavour, "hold")  # type: ignore[arg-type]
        self.timeline: list[tuple[float, str]] = []
        self.airborne_s: float | None = None
        """When the takeoff height was reached (the hover window for the velocity bias starts)."""
        self.flies_on_start = False
        """The companion takes over as soon as it runs (the pilot left the vehicle in the control
        mode: ArduCopter's GUIDED), so ``--engage-at-s`` must wait before it starts, not before
        :meth:`engage`."""

    def note(self, what: str) -> None:
        self.timeline.append((time.time(), what))
        log.info("pilot: %s", what)

    def wait_truth(self) -> None:
        deadline = time.monotonic() + 30.0
        while self.truth.count == 0:
            if time.monotonic() > deadline:
                raise SetupError("no truth sample within 30 s (ArduCopter: SIM_STATE on the GCS "
                                 "link; PX4: HIL_STATE_QUATERNION on --truth-url)")
            time.sleep(0.1)

    def hello(self) -> None:
        """The autopilot's first HEARTBEAT, then the streams the pilot reads, then the truth."""
        self.link.wait_for("autopilot heartbeat", lambda s: s.mode is not None, 60.0)
        self.streams()
        self.wait_truth()

    def streams(self) -> None:
        """Ask for the messages the pilot reads (and stop those it does not)."""
        raise NotImplementedError

    def airborne(self, st: LinkState) -> bool:
        return st.armed and st.relative_alt_m is not None and st.relative_alt_m > 1.0

    def take_origin(self, st: LinkState) -> None:
        """The origin: the true takeoff point, or (already airborne) the autopilot's home."""
        if self.airborne(st):
            if st.home is None:
                self.link.request_message("HOME_POSITION")
                st = self.link.wait_for("HOME_POSITION", lambda s: s.home is not None, 10.0,
                                        poke=lambda: self.link.request_message("HOME_POSITION"))
            assert st.home is not None
            self.truth.projection = Projection(self.truth.kind, *st.home)
            self.note("already airborne: origin = the autopilot's HOME_POSITION (not the true "
                      "takeoff point)")
        else:
            proj = self.truth.set_origin_here()
            self.note(f"origin = true takeoff point {proj.describe()}")

    def local_offset(self) -> np.ndarray:
        """The autopilot's local frame minus the truth's, over the last second (NED m)."""
        lpn = self.link.lpn_arrays()
        t, pos, _ = self.truth.arrays()
        if len(lpn) == 0 or len(t) < 2:
            return np.zeros(3)
        recent = lpn[lpn[:, 0] >= lpn[-1, 0] - 1.0]
        recent = recent[(recent[:, 0] >= t[0]) & (recent[:, 0] <= t[-1])]
        if len(recent) == 0:
            return np.zeros(3)
        out: np.ndarray = (recent[:, 1:4] - interp_rows(recent[:, 0], t, pos)).mean(axis=0)
        return out

    def wait_still_at(self, target: np.ndarray, what: str, timeout_s: float,
                      still_timeout_s: float = 15.0, each: Callable[[], None] | None = None) -> None:
        """Until the truth is within --start-tol-m of ``target`` (SetupError after ``timeout_s``),
        then until it also stays under 0.2 m/s for --settle-s (after ``still_timeout_s`` more, a
        warning and on: PX4's SIH quad wanders at 0.1-0.25 m/s in Hold, docs/sitl.md). ``each`` is
        called every 50 ms (the pilot's setpoint refresh)."""
        tol, settle = self.args.start_tol_m, self.args.settle_s
        deadline = time.monotonic() + timeout_s
        still_deadline: float | None = None
        since: float | None = None
        while True:
            now = self.truth.latest()
            if now is not None:
                near = bool(np.linalg.norm(now.position_m - target) <= tol)
                if near and still_deadline is None:
                    still_deadline = time.monotonic() + still_timeout_s
                ok = near and bool(np.linalg.norm(now.velocity_m_s) < ARRIVAL_SPEED_M_S)
                since = (since or time.monotonic()) if ok else None
                where = (f"at {np.round(now.position_m, 2).tolist()} "
                         f"({np.linalg.norm(now.position_m - target):.2f} m from the target)")
                if since is not None and time.monotonic() - since >= settle:
                    self.note(f"{what}: still {where}")
                    return
                if near and still_deadline is not None and time.monotonic() > still_deadline:
                    self.note(f"{what}: within {tol} m but not still for {settle:g} s in "
                              f"{still_timeout_s:.0f} s; going on {where}")
                    return
            if still_deadline is None and time.monotonic() > deadline:
                where_now = np.round(now.position_m, 2).tolist() if now is not None else None
                raise SetupError(f"{what}: not within {tol} m of {target.tolist()} after "
                                 f"{timeout_s:.0f} s (truth at {where_now})")
            if not self.link.alive(5.0):
                raise SetupError(f"{what}: the autopilot's heartbeat stopped")
            if each is not None:
                each()
            time.sleep(0.05)

    def start_tracker(self, start: np.ndarray, send: Callable[[np.ndarray], None],
                      min_change_m: float) -> Callable[[], None]:
        """A refresh of the local-frame setpoint for the true ``start``, at most once a second.

        The setpoint is the start plus the autopilot's local frame minus the truth's, so the
        truth reaches the start although the estimate drifts (PX4's EKF wandered 0.5-1 m from
        the SIH truth; with a setpoint fixed at takeoff the truth took 86 s to come within 0.5 m).
        """
        next_s = 0.0
        sent: np.ndarray | None = None

        def refresh() -> None:
            nonlocal next_s, sent
            if time.monotonic() < next_s:
                return
            next_s = time.monotonic() + 1.0
            target = start + self.local_offset()
            if sent is None or float(np.linalg.norm(target - sent)) >= min_change_m:
                sent = target
                send(target)

        return refresh

    def arm(self, retry_s: float, before: Callable[[], None] | None = None,
            confirm_s: float | None = None) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM until accepted (SetupError after 120 s); the attempts.

        ``before`` runs before each attempt; with ``confirm_s`` an accepted arm also waits that
        long for the HEARTBEAT to say armed, and is tried again if it does not.
        """
        link = self.link
        deadline = time.monotonic() + 120.0
        attempts = 0
        while True:
            if before is not None:
                before()
            attempts += 1
            result = link.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout_s=3.0)
            if result == mavlink.MAV_RESULT_ACCEPTED:
                if confirm_s is None:
                    return attempts
                with contextlib.suppress(SetupError):
                    link.wait_for("armed", lambda s: s.armed, confirm_s)
                    return attempts
            if time.monotonic() > deadline:
                raise SetupError(f"arming refused for 120 s ({attempts} attempts; last result {result}, "
                                 f"last text {link.last_text()!r})")
            time.sleep(retry_s)

    def takeoff(self, *params: float, target: str = "") -> None:
        """MAV_CMD_NAV_TAKEOFF with ``params``; SetupError (naming ``target``) if refused."""
        result = self.link.command(mavlink.MAV_CMD_NAV_TAKEOFF, *params, timeout_s=3.0)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            what = f"NAV_TAKEOFF {target}" if target else "NAV_TAKEOFF"
            raise SetupError(f"{what} refused (result {result}; last text {self.link.last_text()!r})")

    def prepare(self) -> None:
        raise NotImplementedError

    def fly_to_start(self, start: np.ndarray) -> None:
        raise NotImplementedError

    def engage(self, statuses: StatusLog, companion: CompanionProcess) -> None:
        """Give the companion control (the pilot's part after ``homing fly`` started)."""

    def tick(self) -> None:
        """Called every loop iteration while the companion flies."""

    def finish(self) -> None:
        """Leave the vehicle in a hold mode (``--connect``; a launched SITL is killed anyway)."""
        st = self.link.snapshot()
        if st.mode == self.control_mode and self.link.alive():
            with contextlib.suppress(SetupError):
                self.link.ensure_mode(self.hold_mode, 10.0)
                self.note(f"left the vehicle in {self.hold_mode}")


class ArduPilotPilot(Pilot):
    """ArduCopter: GUIDED, arm, NAV_TAKEOFF, a position setpoint to the start (module docstring)."""

    def __init__(self, link: AutopilotLink, truth: TruthStore, args: argparse.Namespace) -> None:
        super().__init__(link, truth, args)
        self._next_rc = 0.0
        self._rc = False
        self.flies_on_start = True  # GUIDED from the set-up: homing fly homes at once

    def streams(self) -> None:
        # SIM_STATE is in no stream by default (GCS_MAVLink_Parameters.cpp lists SIMSTATE, 164,
        # in EXTRA1, not SIM_STATE): it is asked for by id. Re-sent at each step: harmless.
        link = self.link
        link.message_interval("SIM_STATE", self.args.truth_hz)
        link.message_interval("LOCAL_POSITION_NED", 25.0)
        for name, hz in (("GLOBAL_POSITION_INT", 5.0), ("GPS_RAW_INT", 2.0),
                         ("EKF_STATUS_REPORT", 2.0), ("EXTENDED_SYS_STATE", 2.0), ("SYS_STATUS", 1.0)):
            link.message_interval(name, hz)

    def prepare(self) -> None:
        link, guided = self.link, self.control_mode
        self.hello()
        st = link.snapshot()
        if not self.airborne(st):
            self.note("waiting for GPS fix and EKF horizontal position (about 42 s after start)")
            link.wait_for("GPS fix and EKF position",
                          lambda s: s.gps_fix >= 3 and bool(s.ekf_flags & mavlink.EKF_POS_HORIZ_ABS)
                          and not s.ekf_flags & mavlink.EKF_CONST_POS_MODE, 180.0,
                          poke=self.streams, poke_every_s=10.0)
        # GUIDED until HEARTBEAT says so: a request sent before the firmware's STABILIZE reset
        # (about 2.5 s after the first connection) is lost.
        link.ensure_mode(guided, 30.0)
        self.note(guided)
        if not link.snapshot().armed:

            def in_guided() -> None:
                if link.snapshot().mode != guided:
                    link.ensure_mode(guided, 10.0)

            attempts = self.arm(2.0, before=in_guided, confirm_s=3.0)
            self.note(f"armed after {attempts} attempt(s)")
        st = link.snapshot()
        self.take_origin(st)
        if not self.airborne(st):
            height = -float(self.args.start[2])
            self.takeoff(0, 0, 0, 0, 0, 0, height, target=f"{height:.1f} m")
            self.note(f"NAV_TAKEOFF to {height:.1f} m")
            link.wait_for(f"takeoff to {height:.1f} m",
                          lambda s: s.relative_alt_m is not None and s.relative_alt_m >= height - 0.5,
                          60.0)
            self.note("takeoff height reached")
        self.airborne_s = time.time()
        self._rc = self.args.rc_centre

    def fly_to_start(self, start: np.ndarray) -> None:
        # GUIDED holds a position target with no time-out; re-sent only when the frame offset moved
        # by 10 cm or more (each new target restarts the position controller's path).
        refresh = self.start_tracker(start, self.link.position_target, 0.1)
        refresh()
        self.note(f"{self.control_mode} position setpoint to the start {start.tolist()}")
        self.wait_still_at(start, "at the start", 90.0, each=refresh)

    def finish(self) -> None:
        """GUIDED with a position setpoint where the vehicle is: it holds there with no RC (LOITER
        would descend on the default RC throttle of 1000 once the override lapses)."""
        st = self.link.snapshot()
        if not (st.armed and self.link.alive()):
            return
        with contextlib.suppress(SetupError):
            self.link.ensure_mode(self.control_mode, 10.0)
            lpn = self.link.lpn_arrays()
            if len(lpn):
                self.link.position_target(lpn[-1, 1:4])
            self.note(f"left the vehicle in {self.control_mode}, holding its position")

    def tick(self) -> None:
        if self._rc and time.monotonic() >= self._next_rc:
            # RC_OVERRIDE_TIME is 3 s by default; 2 Hz keeps the override alive.
            self._next_rc = time.monotonic() + 0.5
            self.link.rc_centre()


class Px4Pilot(Pilot):
    """PX4: arm, NAV_TAKEOFF, the pilot's OFFBOARD stream to the start, Hold (module docstring)."""

    def __init__(self, link: AutopilotLink, truth: TruthStore, args: argparse.Namespace) -> None:
        super().__init__(link, truth, args)
        self._target: np.ndarray | None = None
        self._stream_stop = threading.Event()
        self._stream: threading.Thread | None = None

    def prepare(self) -> None:
        link = self.link
        self.hello()
        st = link.wait_for("GPS fix and home position", lambda s: s.gps_fix >= 3 and s.home is not None,
                           120.0, poke=lambda: link.request_message("HOME_POSITION"), poke_every_s=3.0)
        if not st.armed:
            # PX4 refuses for a few seconds ("heading estimate not stable").
            attempts = self.arm(1.0)
            self.note(f"arm accepted after {attempts} attempt(s)")
        st = link.snapshot()
        self.take_origin(st)
        if not self.airborne(st):
            height = -float(self.args.start[2])
            amsl = st.amsl_alt_m
            if amsl is None:
                raise SetupError("no GLOBAL_POSITION_INT altitude to take off from")
            # AMSL target from the vehicle's own current altitude: HOME_POSITION's altitude
            # wanders by metres in this SITL (docs/sitl.md); the fly-to-start corrects the rest.
            nan = float("nan")
            self.takeoff(-1, 0, 0, nan, nan, nan, amsl + height)
            self.note(f"NAV_TAKEOFF to {amsl + height:.1f} m AMSL ({height:.1f} m up)")
            link.wait_for("takeoff", lambda s: s.relative_alt_m is not None
                          and s.relative_alt_m >= height - 1.0 and s.mode == self.hold_mode, 90.0)
            self.note("takeoff done, in Hold")
        self.airborne_s = time.time()

    def streams(self) -> None:
        # px4-rc.mavlink streams ATTITUDE, ATTITUDE_QUATERNION, ATTITUDE_TARGET,
        # POSITION_TARGET_LOCAL_NED, SERVO_OUTPUT_RAW, GLOBAL_POSITION_INT and LOCAL_POSITION_NED
        # at 50 Hz each on the GCS link: some 400 messages a second that pymavlink decodes in
        # Python. On a loaded machine that starved this script's camera thread (the companion
        # lost its bearings for > 0.3 s); only what the pilot reads is kept.
        for name in ("ATTITUDE", "ATTITUDE_QUATERNION", "ATTITUDE_TARGET", "POSITION_TARGET_LOCAL_NED",
                     "SERVO_OUTPUT_RAW"):
            self.link.message_interval(name, 0.0)
        self.link.message_interval("GLOBAL_POSITION_INT", 5.0)
        self.link.message_interval("EXTENDED_SYS_STATE", 5.0)

    def _stream_run(self) -> None:
        while not self._stream_stop.wait(0.1):
            if self._target is not None:
                with contextlib.suppress(OSError):
                    self.link.position_target(self._target)

    def fly_to_start(self, start: np.ndarray) -> None:
        link = self.link

        def set_target(target: np.ndarray) -> None:
            self._target = target

        refresh = self.start_tracker(start, set_target, 0.0)
        refresh()
        self._stream = threading.Thread(target=self._stream_run, name="px4-pilot-stream", daemon=True)
        self._stream.start()
        try:
            time.sleep(PX4_OFFBOARD_STREAM_S)
            link.ensure_mode(self.control_mode, 20.0)
            self.note(f"{self.control_mode} with the pilot's position setpoints (10 Hz) to the start "
                      f"{start.tolist()}")
            self.wait_still_at(start, "at the start", 90.0, each=refresh)
            link.ensure_mode(self.hold_mode, 10.0)
            self.note(f"Hold ({self.hold_mode})")
        finally:
            self._stream_stop.set()
            self._stream.join(2.0)
        self.wait_still_at(start, "still in Hold", 60.0)

    def engage(self, statuses: StatusLog, companion: CompanionProcess) -> None:
        """Select OFFBOARD once the companion has streamed its stop setpoints for 1.5 s."""
        deadline = time.monotonic() + 30.0
        since: float | None = None
        while True:
            got = statuses.latest()
            waiting = got is not None and got[1].state == "WAIT_MODE"
            since = (since or time.monotonic()) if waiting else None
            if since is not None and time.monotonic() - since >= PX4_OFFBOARD_STREAM_S:
                break
            if companion.poll() is not None:
                raise SetupError(f"homing fly exited before the pilot could select {self.control_mode}")
            if time.monotonic() > deadline:
                state = got[1].state if got else "no status"
                raise SetupError(f"the companion did not wait in WAIT_MODE within 30 s ({state})")
            time.sleep(0.05)
        self.link.ensure_mode(self.control_mode, 20.0)
        self.note(f"{self.control_mode} selected for the companion")
