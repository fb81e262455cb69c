"""``homing fly``: the composition root of the companion (the one loop).

Frames -> tracker -> field -> control -> supervisor -> setpoints::

    Zenoh bearings --> tracker (tracker.engine) --> HomingLaw (field + damped double
    integrator) --> SafetyFilter (mission ``safety``, off by default) --> ArrivalMonitor
    --> Supervisor --> MAVLink accel / stop
                                                  --> gimbal pitch-yaw, STATUSTEXT
                                                  --> status on Zenoh, flight log

The loop waits for a new camera frame with a timeout of one control period:
a frame is folded into the tracker and a control step runs at once, so the
setpoint it causes leaves within a millisecond or two of its arrival; with no
frame, a step runs at ``control.rate_hz`` with the tracker predicting. Every
step polls the MAVLink link first (heartbeat at 1 Hz from this loop, so a
stuck loop also stops the heartbeat). The homing law reads bearings and the
reported velocity only, never a position; so does the safety filter
(companion.core.safety), which reads the tracker's bearings and rates and the reported
velocity and, while homing, replaces the law's acceleration by the nearest one that keeps
every landmark in the camera cone. The status (``extra.safety``) and the flight log's
ticks (``safety``) show what it did: the barrier value, the worst landmark's margin, the
correction's size.

Clocks are injected: ``mono`` (monotonic seconds) for the loop, link and
supervisor; ``wall`` (UNIX seconds) for the bearing stamps the tracker
predicts from. A tick that takes longer than a control period is logged as an
overrun; the status carries the loop jitter (p99 lateness of the periodic
ticks, ms).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

import numpy as np

from companion.config import Mission, homing_params, safety_params
from companion.core.arrival import ArrivalMonitor
from companion.core.control import VelocityReference, axis_to_pitch_yaw
from companion.core.homing import HomingLaw, HomingStep
from companion.core.quantile import percentile_linear
from companion.core.safety import SafetyFilter, SafetyStep
from companion.core.stamps import StampCheck, Verdict
from companion.core.supervisor import STILL_SPEED_M_S, Action, Decision, Inputs, State, Supervisor
from companion.core.tracking import tracker_from_config
from companion.core.types import BearingFrame, FloatArray, TrackedBearings, VelocityReport
from companion.flywatch import LandmarkWatch, Narrator, Situation
from companion.logs.sink import LogSink, NullSink, open_log
from companion.protocol.bearing_codec import StatusMessage
from companion.protocol.mavlink_events import Intent, intent_mode

log = logging.getLogger("homing.fly")

VELOCITY_STALE_S = 0.5
STATUS_PERIOD_S = 0.2
HANDOVER_CONFIRM_S = 3.0
"""How long the companion waits for the autopilot to show the hand-over mode before exiting."""

HANDOVER_RETRY_S = 1.0

SEND_ERROR_REPORT_S = 5.0
"""A failing send is logged and told to the pilot (STATUSTEXT) at most this often."""


class Received(Protocol):
    @property
    def value(self) -> BearingFrame: ...

    @property
    def seq(self) -> int: ...


class BearingsIn(Protocol):
    """What the loop needs from the Zenoh bus."""

    def wait_bearings(self, after_seq: int, timeout_s: float) -> Received | None: ...

    @property
    def bearings_rejected(self) -> int: ...

    def publish_status(self, status: StatusMessage) -> None: ...


class AutopilotStatusLike(Protocol):
    @property
    def mode(self) -> str: ...

    @property
    def armed(self) -> bool: ...


class LinkLike(Protocol):
    """What the loop needs from the MAVLink link."""

    @property
    def status(self) -> AutopilotStatusLike | None: ...

    @property
    def setpoints_sent(self) -> int: ...

    @property
    def frames_rejected(self) -> int: ...

    @property
    def bytes_discarded(self) -> int: ...

    def poll(self, now_s: float) -> object: ...

    def autopilot_alive(self, now_s: float, timeout_s: float = ...) -> bool: ...

    def velocity(self) -> VelocityReport | None: ...

    def velocity_age_s(self, now_s: float) -> float: ...

    def send_accel(self, accel_ned_m_s2: FloatArray) -> None: ...

    def send_velocity(self, velocity_ned_m_s: FloatArray, accel_ned_m_s2: FloatArray) -> None: ...

    def send_stop(self) -> None: ...

    def send_gimbal(self, pitch_rad: float, yaw_rad: float) -> None: ...

    def send_statustext(self, text: str) -> None: ...

    def request(self, intent: Intent) -> None: ...


class Companion:
    """The companion loop around injected I/O (see the module docstring).

    Parameters
    ----------
    mission
        The validated mission.
    link
        MAVLink link (``companion.io.mavlink_link.MavlinkLink`` or a test fake).
    bus
        Zenoh bus (``companion.io.zenoh_bus.ZenohBus`` or a test fake).
    mono, wall
        Monotonic and UNIX clocks, seconds.
    sleep
        Waits (only while confirming the hand-over; the loop itself waits on the bearings).
    flight_log
        The flight log (``--log``: companion.logs), or none.
    repeat
        Home again after each hand-over when the pilot takes the vehicle back
        (:meth:`companion.core.supervisor.Supervisor.rearm`).
    """

    def __init__(self, mission: Mission, link: LinkLike, bus: BearingsIn, *,
                 mono: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep,
                 wall: Callable[[], float] = time.time,
                 flight_log: LogSink | None = None, repeat: bool = False) -> None:
        self.mission = mission
        self.repeat = repeat
        """``homing fly --repeat``: after a hand-over, re-arm and home on the next take-back."""
        self.arrivals = 0
        self.ticks = 0
        self.link = link
        self.bus = bus
        self.mono = mono
        self.sleep = sleep
        self.wall = wall
        self.log: LogSink = flight_log or NullSink()
        self.tracker = tracker_from_config(mission.landmark_ids, mission.tracker)
        self.law = HomingLaw(homing_params(mission))
        self.monitor = ArrivalMonitor(self.law.params.arrival, mission.arrival.smoothing)
        sp = safety_params(mission)
        self.safety = (SafetyFilter(sp, mission.landmark_ids, mission.home_bearings.shape[1],
                                    self.law.params.fov_rad, self.law.params.gains.max_accel_m_s2)
                       if sp.enabled else None)
        self.last_safety: SafetyStep | None = None
        self.safety_ticks = 0
        self.supervisor = Supervisor(mission.mavlink.autopilot, mission.arrival.then, mono())
        self.stop_requested = threading.Event()
        self.period_s = 1.0 / mission.control.rate_hz
        self.last_frame_s = -math.inf
        self.last_step: HomingStep | None = None
        self.last_decision: Decision | None = None
        self.last_accel = np.zeros(3)
        self.declared = False
        self._seq = 0
        self._next_gimbal_s = -math.inf
        self._next_status_s = -math.inf
        self._lateness_ms: deque[float] = deque(maxlen=500)
        self._overruns = 0
        self.send_errors = 0
        self._next_error_report_s = -math.inf
        self._control_mode = intent_mode(mission.mavlink.autopilot, "control")
        self._velocity_mode = mission.mavlink.setpoint == "velocity"
        self.vref = VelocityReference()
        self._last_act_s = mono()
        self.landmark_watch = LandmarkWatch(mission.landmark_ids,
                                            mission.timeouts.landmark_missing_s)
        self.narrator = Narrator(mono())
        self.stop_signal: int | None = None
        """The signal that asked for the stop (SIGINT, SIGTERM), for the exit status."""
        self._log_frame: BearingFrame | None = None  # the flight log's, per tick
        self._log_gimbal: tuple[float, float] | None = None
        self._log_axis: FloatArray | None = None  # the last gimbal command's axis (at its rate)
        self._log_law: tuple[TrackedBearings | None, FloatArray | None] = (None, None)
        # Stale (a backlog after a stall) and future frames, steps of the wall clock.
        self.stamps = StampCheck(mission.timeouts.bearings_s)
        self._next_stamp_report_s = -math.inf

    def ingest(self, frame: BearingFrame) -> bool:
        """Fold a camera frame into the tracker (its stamp is the capture time); True if used.

        A frame stamped more than ``timeouts.bearings_s`` before the wall clock (the backlog
        a stall leaves) or ahead of it is counted and dropped: it neither refreshes the
        bearings' timeout nor reaches the tracker (companion.core.stamps).
        """
        now, unix = self.mono(), self.wall()
        self._watch_clock(now, unix)
        verdict = self.stamps.verdict(frame.stamp_s, unix)
        if verdict != "ok":
            self._stamp_dropped(verdict, unix - frame.stamp_s, unix, now)
            return False
        self.last_frame_s = now
        self.landmark_watch.observe((det.landmark_id for det in frame.detections), now)
        self.tracker.update(frame)
        self._log_frame = frame
        return True

    def _watch_clock(self, now: float, unix: float) -> None:
        """A step of the wall clock: forget the tracks and the arrival window (their stamps
        are in the old time base) and re-acquire from the next frames."""
        step = self.stamps.clock_step(now, unix)
        if step:
            self.tracker.reset()
            self.monitor.reset()
            log.warning("the wall clock stepped by %+.3f s: tracks forgotten, re-acquiring",
                        step)
            self.log.event("clock_step", t=unix, step_s=round(step, 3))

    def _stamp_dropped(self, verdict: Verdict, age_s: float, unix: float, now: float) -> None:
        if now < self._next_stamp_report_s:
            return
        self._next_stamp_report_s = now + SEND_ERROR_REPORT_S
        log.warning("dropped a %s bearing frame (stamp %.3f s behind the clock; %d stale, "
                    "%d future so far)", verdict, age_s, self.stamps.stale, self.stamps.future)
        self.log.event("frame_dropped", t=unix, verdict=verdict, age_s=round(age_s, 3))

    def step(self, new_frame: bool = False) -> Decision:
        """One control step: poll the link, run the law and the supervisor, send."""
        t0 = self.mono()
        now = t0
        unix = self.wall()
        self._watch_clock(now, unix)
        m = self.mission
        link = self.link
        self._guarded("poll", lambda: link.poll(now), now)
        vel_report = link.velocity()
        vel_ok = vel_report is not None and link.velocity_age_s(now) <= VELOCITY_STALE_S
        velocity = vel_report.velocity_ned_m_s if vel_report is not None else np.zeros(3)
        speed = math.sqrt(float(velocity @ velocity))
        homing = self.supervisor.state is State.HOMING
        # Velocity mode: the law damps on its own reference (companion.core.control).
        law_velocity = self.vref.start(velocity) if homing and self._velocity_mode else velocity
        tracked = self.tracker.estimate(unix)
        # The gimbal axis only when the gimbal is commanded (_gimbal asks the law for it).
        hs = self.law.step(tracked, law_velocity, aim=False)
        self._log_law = (tracked, hs.accel_ned_m_s2)  # the flight log's tracked and nominal
        if self.safety is not None:
            # Every tick (its range estimates follow the motion while nothing is sent), on the
            # reported velocity: the vehicle's motion, not the law's velocity reference.
            ss = self.safety.step_tracked(tracked, velocity,
                                          hs.accel_ned_m_s2 if homing else None)
            self.last_safety = ss
            if ss.accel_ned_m_s2 is not None:
                hs = dataclasses.replace(hs, accel_ned_m_s2=ss.accel_ned_m_s2)
            self.safety_ticks += int(ss.active)
        arrived = self.monitor.update(unix, hs, velocity) if homing else False
        if not homing:
            self.monitor.reset()
        status = link.status
        alive = link.autopilot_alive(now, m.timeouts.autopilot_s)
        inputs = Inputs(
            t_s=now, link_ok=alive,
            mode_ok=alive and status is not None and status.mode == self._control_mode,
            armed=status is not None and status.armed,
            bearings_fresh=now - self.last_frame_s <= m.timeouts.bearings_s,
            field_ok=hs.accel_ned_m_s2 is not None, velocity_ok=vel_ok, arrived=arrived,
            still=vel_ok and speed < STILL_SPEED_M_S,
            stop_requested=self.stop_requested.is_set())
        before = self.supervisor.state
        d = self.supervisor.step(inputs)
        if d.state is not State.HOMING:
            # Not homing (WAIT_MODE: the pilot has it, HOLD, handed over): the law still runs,
            # so its integral is forgotten every such tick, and the tick that re-enters HOMING
            # (its step ran before the supervisor's decision, just after a reset) starts it
            # from zero (tests/unit/test_app_integral.py).
            self.vref.reset()
            self.law.reset_integral()
        self._act(d, hs, now)
        if d.changed:
            if d.state is State.ARRIVED:
                self.declared = True
                self.arrivals += 1
            self.log.event("state", t=unix, **{"from": before.value}, to=d.state.value,
                           reason=d.reason)
            log.info("%s -> %s (%s)", before.value, d.state.value, d.reason)
            text = d.statustext
            if text:
                self._guarded("STATUSTEXT", lambda: link.send_statustext(text), now)
        handover = d.handover
        if handover:
            self._guarded(f"{handover} request", lambda: link.request(handover), now)
            self.log.event("mode_request", t=unix, intent=handover,
                           mode=intent_mode(m.mavlink.autopilot, handover))
        self._gimbal(now, hs, d)
        self._watch(now, unix, d, hs, speed, inputs)
        self._status(now, unix, hs, d)
        took_ms = (self.mono() - t0) * 1000.0
        if took_ms > self.period_s * 1000.0:
            self._overruns += 1
            self.log.event("overrun", t=unix, loop_ms=took_ms)
            log.warning("control step took %.1f ms (period %.1f ms)", took_ms, self.period_s * 1e3)
        if type(self.log) is not NullSink:  # no record is built without a flight log
            self._log_tick(unix, hs, d, velocity, new_frame, took_ms)
        self.ticks += 1
        self.last_step, self.last_decision = hs, d
        return d

    def _act(self, d: Decision, hs: HomingStep, now: float) -> None:
        accel = hs.accel_ned_m_s2
        dt = now - self._last_act_s
        self._last_act_s = now
        # Stopped between the decision and the send (SIGSTOP, a stall in the poll): the
        # decision is on bearings older than their timeout; brake instead.
        stale = self.mono() - now > self.mission.timeouts.bearings_s
        if d.action is Action.ACCEL and accel is not None and not stale and \
                self._send_command(accel, dt, now):
            self.last_accel = accel
        elif d.action in (Action.STOP, Action.ACCEL):
            # A stop, or an acceleration that could not be sent: brake (CONTRACT 6).
            self._guarded("stop setpoint", self.link.send_stop, now)
            self.last_accel = np.zeros(3)

    def _send_command(self, accel: FloatArray, dt: float, now: float) -> bool:
        """The law's acceleration as the mission's setpoint (acceleration, or the velocity
        reference advanced by it with the acceleration as feed-forward)."""
        if not self._velocity_mode:
            return self._guarded("acceleration setpoint", lambda: self.link.send_accel(accel), now)
        if self.vref.velocity_m_s is None:
            return False
        velocity = self.vref.advance(accel, dt)
        return self._guarded("velocity setpoint",
                             lambda: self.link.send_velocity(velocity, accel), now)

    def _guarded(self, what: str, send: Callable[[], object], now: float) -> bool:
        """Run one send (or the link poll); an error in it must not end the flight.

        Any exception is caught here, at the loop's boundary with the link: one message that
        cannot be built (``LocalProtocolError``) or sent (``OSError``), or a bug in an encoder,
        costs that message only. It is counted, logged and told to the pilot at most every
        :data:`SEND_ERROR_REPORT_S`; the caller keeps the safe behaviour of the state (an
        acceleration that fails falls back to the stop setpoint).
        """
        try:
            send()
        except Exception as exc:  # the loop must survive any one send (see the docstring)
            self.send_errors += 1
            if now >= self._next_error_report_s:
                self._next_error_report_s = now + SEND_ERROR_REPORT_S
                log.error("%s failed: %s: %s (%d send errors so far; flying on)", what,
                          type(exc).__name__, exc, self.send_errors)
                self.log.event("send_error", t=self.wall(), what=what,
                               error=f"{type(exc).__name__}: {exc}")
                if what != "STATUSTEXT":
                    with contextlib.suppress(Exception):
                        self.link.send_statustext(f"homing: {what} failed")
            return False
        return True

    def _gimbal(self, now: float, hs: HomingStep, d: Decision) -> None:
        g = self.mission.gimbal
        if not g.enabled or d.finished or now < self._next_gimbal_s:
            return
        if self.supervisor.state in (State.WAIT_LINK, State.DONE, State.ABORT):
            return
        axis = self.law.aim_axis()
        if axis is None:
            return
        self._next_gimbal_s = now + 1.0 / g.rate_hz
        pitch, yaw = axis_to_pitch_yaw(axis)
        self._log_gimbal = (pitch, yaw)
        self._log_axis = axis
        self._guarded("gimbal command", lambda: self.link.send_gimbal(pitch, yaw), now)

    def _watch(self, now: float, unix: float, d: Decision, hs: HomingStep, speed: float,
               inputs: Inputs) -> None:
        """Landmark-id warnings (companion.flywatch.LandmarkWatch) and the lines a person
        watching stderr reads: what it waits for, and the status in flight."""
        for event in self.landmark_watch.check(now):
            (log.info if event.kind == "back" else log.warning)("%s", event.text())
            self.log.event("landmark", t=unix, state=event.kind, id=event.landmark_id)
            self._guarded("STATUSTEXT",
                          functools.partial(self.link.send_statustext, event.statustext()), now)
        if not log.isEnabledFor(logging.INFO) or not self.narrator.due(now, d.state.value):
            return  # --quiet, or nothing to say yet
        m = self.mission
        z = m.zenoh
        status = self.link.status
        fv = hs.field
        line = self.narrator.line(Situation(
            now_s=now, state=d.state.value, mavlink_url=m.mavlink.url, heartbeat=inputs.link_ok,
            mode=status.mode if status is not None else None, armed=inputs.armed,
            control_mode=self._control_mode, bearings_key=z.bearings_key,
            zenoh_endpoints=_endpoints(z.mode, z.connect, z.listen),
            bearings_age_s=now - self.last_frame_s, visible=tuple(hs.visible_ids),
            landmarks=len(m.landmark_ids),
            angle_to_home_deg=math.degrees(fv.angle_to_home_rad) if fv else None,
            speed_m_s=speed, accel_m_s2=float(np.linalg.norm(self.last_accel)),
            setpoints=self.link.setpoints_sent))
        if line is not None:
            log.info("%s", line)

    def jitter_ms(self) -> float:
        """p99 lateness of the periodic ticks over the last 500, ms."""
        # numpy.percentile's value, without its 40 us per call (companion.core.quantile).
        return percentile_linear(self._lateness_ms, 99.0) if self._lateness_ms else 0.0

    def _status(self, now: float, unix: float, hs: HomingStep, d: Decision) -> None:
        if now < self._next_status_s and not d.changed:
            return
        self._next_status_s = now + STATUS_PERIOD_S
        fv = hs.field
        self.bus.publish_status(StatusMessage(
            stamp_s=unix, state=d.state.value, visible=hs.visible_ids,
            angle_to_home_deg=math.degrees(fv.angle_to_home_rad) if fv else None,
            delta_min=fv.delta_min if fv else None,
            accel_cmd_ned_m_s2=(float(self.last_accel[0]), float(self.last_accel[1]),
                                float(self.last_accel[2])),
            fov_margin_deg=hs.fov_margin_deg,
            extra={"loop_jitter_ms": round(self.jitter_ms(), 3), "overruns": self._overruns,
                   "setpoints_sent": self.link.setpoints_sent,
                   "bearing_msgs_rejected": self.bus.bearings_rejected,
                   "mavlink_rejected": self.link.frames_rejected,
                   "mavlink_bytes_discarded": self.link.bytes_discarded,
                   "gated_out": self.tracker.gated_out, "declared": self.declared,
                   "arrivals": self.arrivals,
                   "send_errors": self.send_errors, "frames_stale": self.stamps.stale,
                   "frames_future": self.stamps.future, "clock_steps": self.stamps.steps,
                   "landmarks": self.landmark_watch.status(), **self._safety_status()}))

    def _safety_status(self) -> dict[str, object]:
        """The safety filter's last step for the status and the log (empty when it is off):
        whether it changed the command, by how much, the barrier and the worst margin."""
        ss = self.last_safety
        if self.safety is None or ss is None:
            return {}
        return {"safety": {
            "active": ss.active, "infeasible": ss.infeasible,
            "correction_m_s2": round(ss.correction_m_s2, 4),
            "barrier_deg": None if ss.barrier_deg is None else round(ss.barrier_deg, 3),
            "margin_deg": None if ss.margin_deg is None else round(ss.margin_deg, 3),
            "worst": ss.worst, "ticks_active": self.safety_ticks}}

    def _log_tick(self, unix: float, hs: HomingStep, d: Decision, velocity: FloatArray,
                  new_frame: bool, took_ms: float) -> None:
        fv = hs.field
        frame, self._log_frame = (self._log_frame, None) if new_frame else (None, None)
        gimbal, self._log_gimbal = self._log_gimbal, None
        tracked, nominal = self._log_law
        window = self.monitor._t  # the arrival test's held window (its sample times)
        self.log.tick({
            "t": unix, "state": d.state.value, "action": d.action.value,
            "visible": list(hs.visible_ids), "velocity": velocity,
            "accel_cmd": self.last_accel if d.action is not Action.SILENT else None,
            "v": fv.v if fv else None, "v_star": fv.v_star if fv else None,
            "delta_min": fv.delta_min if fv else None,
            "delta_range": fv.delta_range if fv else None, "s": fv.s if fv else None,
            "g_t": fv.g_t if fv else None, "f": fv.f if fv else None,
            "angle_to_home_deg": math.degrees(fv.angle_to_home_rad) if fv else None,
            "fov_margin_deg": hs.fov_margin_deg, "frame": new_frame, "loop_ms": took_ms,
            **self._safety_status(),
            "measured": {x.landmark_id: x.bearing_ned for x in frame.detections} if frame else None,
            "measured_sigma": ({x.landmark_id: x.sigma_rad for x in frame.detections}
                               if frame else None),
            "tracked": {"ids": list(tracked.landmark_ids), "bearings": tracked.bearings_ned,
                        "rate_sigma": tracked.rate_sigma} if tracked is not None else None,
            "axis": self._log_axis, "accel_nominal": nominal, "accel_filtered": hs.accel_ned_m_s2,
            "velocity_setpoint": self.vref.velocity_m_s if self._velocity_mode else None,
            **({"gimbal": list(gimbal)} if gimbal is not None else {}),
            "arrival": {"condition": hs.arrival_condition,
                        "max_abs_delta": float(np.abs(fv.deltas).max()) if fv else None,
                        "window_s": unix - window[0] if window else 0.0}})

    def _log_header(self) -> dict[str, object]:
        m = self.mission
        return {"t": self.wall(), "landmark_ids": list(m.landmark_ids),
                "home_bearings": m.home_bearings,
                "fov_deg": math.degrees(m.fov_rad), "rate_hz": m.control.rate_hz,
                "mission": str(m.source), "autopilot": m.mavlink.autopilot,
                "setpoint": m.mavlink.setpoint}

    def confirm_handover(self, intent: Intent) -> bool:
        """After the hand-over request: keep the link alive until the autopilot's heartbeat
        shows the mode, asking again every :data:`HANDOVER_RETRY_S`, for at most
        :data:`HANDOVER_CONFIRM_S`; nothing but the request is sent. A request is a single
        COMMAND_LONG that a busy link can lose (and closing a TCP link with unread telemetry
        resets it, dropping what was not sent yet): ground stations resend until they see the
        mode. True if confirmed; False is logged and told to the pilot."""
        mode = intent_mode(self.mission.mavlink.autopilot, intent)
        start = self.mono()
        next_request = start + HANDOVER_RETRY_S
        while True:
            now = self.mono()
            self._guarded("poll", functools.partial(self.link.poll, now), now)
            status = self.link.status
            if status is not None and status.mode == mode:
                log.info("handed over: the autopilot is in %s", mode)
                self.log.event("handover", t=self.wall(), mode=mode, confirmed=True,
                               after_s=round(now - start, 3))
                return True
            if now - start >= HANDOVER_CONFIRM_S:
                log.warning("the autopilot did not switch to %s within %.0f s; it keeps its "
                            "mode (%s)", mode, HANDOVER_CONFIRM_S,
                            status.mode if status is not None else "unknown")
                self.log.event("handover", t=self.wall(), mode=mode, confirmed=False,
                               after_s=round(now - start, 3))
                self._guarded("STATUSTEXT", lambda: self.link.send_statustext(
                    f"homing: {mode} not confirmed"), now)
                return False
            if now >= next_request:
                next_request = now + HANDOVER_RETRY_S
                self._guarded(f"{intent} request", lambda: self.link.request(intent), now)
            self.sleep(0.02)

    def run(self) -> int:
        """The loop, until DONE (exit 0), ABORT (exit 1); a signal ends it through STOPPING."""
        self.log.header(self._log_header())
        self.log.event("start", t=self.wall(), mission=self.mission.source)
        next_tick = self.mono()
        d: Decision | None = None
        try:
            while True:
                got = self.bus.wait_bearings(self._seq, max(0.0, next_tick - self.mono()))
                used = False
                if got is not None:
                    self._seq = got.seq
                    used = self.ingest(got.value)
                else:
                    self._lateness_ms.append(max(0.0, (self.mono() - next_tick) * 1000.0))
                d = self.step(new_frame=used)
                next_tick = self.mono() + self.period_s
                if d.finished:
                    confirmed = self.confirm_handover(d.handover) if d.handover else False
                    if self.repeat and d.state is State.DONE and not self.stop_requested.is_set():
                        self._rearm(confirmed)
                        next_tick = self.mono()
                        continue
                    return 0 if d.state is State.DONE else 1
        finally:
            if d is None or d.action is Action.ACCEL:
                # Never end on an acceleration (CONTRACT 6): leave a stop behind.
                for _ in range(3):
                    self._guarded("stop setpoint", self.link.send_stop, self.mono())
            self.log.event("stop", t=self.wall(), state=self.supervisor.state.value,
                           ticks=self.ticks)

    def _rearm(self, handed_over: bool) -> None:
        """``--repeat``: DONE -> WAIT_MODE, told like any state change (log, stderr, pilot);
        ``handed_over``: the autopilot was seen in the hand-over's mode (out of GUIDED)."""
        d = self.supervisor.rearm(self.mono(), left_mode=handed_over)
        self.log.event("state", t=self.wall(), **{"from": State.DONE.value}, to=d.state.value,
                       reason=d.reason)
        log.info("%s -> %s (%s)", State.DONE.value, d.state.value, d.reason)
        text = d.statustext
        if text:
            self._guarded("STATUSTEXT", lambda: self.link.send_statustext(text), self.mono())


def _endpoints(mode: str, connect: list[str], listen: list[str]) -> str:
    """``zenoh peer connecting to tcp/...; listening on tcp/...`` for the waiting message."""
    parts = [f"connecting to {', '.join(connect)}"] if connect else []
    parts += [f"listening on {', '.join(listen)}"] if listen else []
    return f"zenoh {mode} " + ("; ".join(parts) or "with no endpoint")


def fly(mission: Mission, log_path: Path | list[Path] | None = None,
        tlog_path: Path | None = None, foxglove: str | None = None,
        repeat: bool = False) -> int:
    """Open the real link and bus, install signal handlers, run, close everything.
    ``log_path``: the flight log(s) (companion.logs); ``tlog_path``: the MAVLink tlog;
    ``foxglove``: ``[HOST:]PORT`` of the live view (companion.logs.live); ``repeat``:
    ``homing fly --repeat`` (home again after each hand-over)."""
    import signal  # noqa: PLC0415

    from companion.io.mavlink_link import MavlinkLink  # noqa: PLC0415
    from companion.io.zenoh_bus import ZenohBus  # noqa: PLC0415
    from companion.logs.tlog import open_tlog_transport  # noqa: PLC0415

    flight_log = open_log(log_path, live=foxglove)
    link = MavlinkLink(mission.mavlink, transport=open_tlog_transport(mission.mavlink.url, tlog_path))
    try:
        with ZenohBus(mission.zenoh) as bus:
            app = Companion(mission, link, bus, flight_log=flight_log, repeat=repeat)
            z = mission.zenoh
            log.info("%s: %d landmarks (%s); autopilot (%s) on %s; bearings on %s, %s",
                     mission.source, len(mission.landmark_ids), " ".join(mission.landmark_ids),
                     mission.mavlink.autopilot, mission.mavlink.url, z.bearings_key,
                     _endpoints(z.mode, z.connect, z.listen))

            def on_signal(signum: int, frame: object) -> None:
                app.stop_signal = signum
                app.stop_requested.set()

            previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
            try:
                code = app.run()
                # After the braking stop: the shell's convention, 128 + the signal number
                # (130 for Ctrl-C, 143 for SIGTERM), so a service manager sees why it ended.
                return code if app.stop_signal is None else 128 + app.stop_signal
            finally:
                for sig, handler in previous.items():
                    signal.signal(sig, handler)
    finally:
        link.close()
        flight_log.close()
