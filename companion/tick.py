"""One control tick of the companion (:meth:`CompanionTick.step`): the loop's state, built
from the mission, and everything a tick does; :class:`companion.app.Companion` runs it (the
module docstring of companion.app describes the loop).

Frames -> tracker -> field -> control -> safety filter -> arrival -> supervisor, then the
setpoint, the gimbal command, the stderr lines, the status on Zenoh and the flight-log tick.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable

import numpy as np

from companion.app_ports import BearingsIn, LinkLike
from companion.config import (
    Mission,
    correction_params,
    homing_params,
    inertial_params,
    safety_params,
    schedule_params,
)
from companion.core.aim_yaw import command_pitch_yaw
from companion.core.arrival import ArrivalMonitor, inertial_tick_speed
from companion.core.arrival_stop import stop_speed, stop_velocity
from companion.core.control import VelocityReference
from companion.core.gain_schedule import RangeGainSchedule
from companion.core.homing import HomingLaw, HomingStep
from companion.core.inertial_velocity import TrackedInertial
from companion.core.pan_aim import pan_command, tolerance_rad, wrap_pi
from companion.core.safety import SafetyFilter, SafetyStep
from companion.core.stamps import StampCheck, Verdict
from companion.core.supervisor import STILL_SPEED_M_S, Action, Decision, Inputs, State, Supervisor
from companion.core.tracking import tracker_from_config
from companion.core.types import BearingFrame, FloatArray, TrackedBearings
from companion.core.velocity_correction import TrackedCorrection
from companion.flywatch import LandmarkWatch, Narrator, Situation
from companion.logs.sink import LogSink, NullSink
from companion.protocol.mavlink_events import intent_mode
from companion.tick_report import TickReports

log = logging.getLogger("homing.fly")

VELOCITY_STALE_S = 0.5

SEND_ERROR_REPORT_S = 5.0
"""A failing send is logged and told to the pilot (STATUSTEXT) at most this often."""


class CompanionTick(TickReports):
    """The companion's state and its control step around injected I/O; the parameters are
    :class:`companion.app.Companion`'s, which adds the loop that runs the steps. What a tick
    reports (the status, the flight-log records) is :class:`companion.tick_report.TickReports`."""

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
        gp = schedule_params(mission)
        self.schedule = (RangeGainSchedule(gp, mission.landmark_ids,
                                           mission.home_bearings.shape[1])
                         if gp.enabled else None)
        """``control.gain_schedule: range``: the gains follow the range (core.gain_schedule)."""
        cp = correction_params(mission)
        self.correction = (TrackedCorrection(cp, mission.landmark_ids,
                                             mission.home_bearings.shape[1], self.schedule, gp)
                           if cp.enabled else None)
        """``control.velocity_correction: bearings`` (core.velocity_correction)."""
        ip = inertial_params(mission)
        self.inertial = (TrackedInertial(ip, mission.landmark_ids, mission.home_bearings,
                                         self.schedule, gp) if ip.enabled else None)
        """``control.velocity_source: bearings_inertial`` (core.inertial_velocity)."""
        self.n_hat: FloatArray | None = None
        self.arrival_stop: FloatArray | None = None
        """The stop's velocity (NED m/s) after an arrival declared on the inertial velocity:
        the report's error there (core.arrival_stop); None otherwise."""
        self.last_safety: SafetyStep | None = None
        self.safety_ticks = 0
        self.supervisor = Supervisor(mission.mavlink.autopilot, mission.arrival.then, mono())
        self.stop_requested = threading.Event()
        self.period_s = 1.0 / mission.control.rate_hz
        self.last_frame_s = -math.inf
        self.last_step: HomingStep | None = None
        self.last_decision: Decision | None = None
        self.last_accel = np.zeros(3)
        # What the arrival test read at the last tick, for the flight log's arrival record
        # (_keep_arrival_inputs): all None on a tick it was not fed (not HOMING).
        self.last_arrival_velocity: FloatArray | None = None
        """The velocity the arrival test was given (NED m/s)."""
        self.last_tick_speed: float | None = None
        """The every-tick clause's speed (m/s): None where none was given (no inertial filter),
        inf where the inertial filter fell back on the report."""
        self.last_velocity_sigma: float | None = None
        """The inertial filter's velocity 1-sigma (m/s) where it runs (taken with a flight log
        only)."""
        self.declared = False
        self._seq = 0
        self._next_gimbal_s = -math.inf
        self._next_status_s = -math.inf
        self._lateness_ms: deque[float] = deque(maxlen=500)
        self._overruns = 0
        self.send_errors = 0
        self._stale_bytes = 0  # the link's count of bytes dropped after stalls, as last logged
        self._zenoh_refused = 0  # refused Zenoh connections, as last logged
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
        self._gimbal_yaw: float | None = None
        self._gimbal_pan: float | None = None  # the pan last asked of the mount (body, rad)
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
        self.tracker.update(frame, received_s=unix)  # the hold counts from receipt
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
        if link.stale_bytes != self._stale_bytes:  # a stall: the link dropped its backlog
            self.log.event("mavlink_backlog_dropped", t=unix,
                           bytes=link.stale_bytes - self._stale_bytes)
            self._stale_bytes = link.stale_bytes
        refused = self.bus.zenoh_refused
        if refused != self._zenoh_refused:  # somebody failed to connect
            self.log.event("zenoh_refused", t=unix, attempts=refused - self._zenoh_refused)
            self._zenoh_refused = refused
        vel_report = link.velocity()
        vel_ok = vel_report is not None and link.velocity_age_s(now) <= VELOCITY_STALE_S
        velocity = vel_report.velocity_ned_m_s if vel_report is not None else np.zeros(3)
        speed = math.sqrt(float(velocity @ velocity))
        homing = self.supervisor.state is State.HOMING
        # Velocity mode: the law damps on its own reference (companion.core.control).
        law_velocity = self.vref.start(velocity) if homing and self._velocity_mode else velocity
        tracked = self.tracker.estimate(unix)
        # The gain schedule every tick, on the vehicle's motion: the reported velocity, or the
        # inertial filter's where it runs settled (core.inertial_velocity.schedule_velocity).
        sched_v = (self.inertial.schedule_velocity(velocity) if self.inertial is not None
                   else velocity)
        scale = (self.schedule.step_tracked(tracked, sched_v) if self.schedule is not None
                 else 1.0)
        # The reported velocity's error from the bearings: sent with the velocity reference,
        # or taken off the damped velocity (core.velocity_correction).
        n_hat = self.n_hat = (self.correction.step(tracked, velocity)
                              if self.correction is not None else None)
        if n_hat is not None and not self._velocity_mode:
            law_velocity = law_velocity - n_hat
        # The velocity from the bearings and the commanded acceleration (the reported one where
        # the filter does not run): damped on and tested (core.inertial_velocity).
        v_in = self.inertial.step(tracked, velocity) if self.inertial is not None else None
        if v_in is not None:
            law_velocity = v_in
            if self.schedule is not None and self.inertial is not None:
                scale = self.inertial.gain_scale(scale, tracked)  # the range corrected by k
        # The gimbal axis only when the gimbal is commanded (_gimbal asks the law for it).
        hs = self.law.step(tracked, law_velocity, aim=False, gain_scale=scale)
        self._log_law = (tracked, hs.accel_ned_m_s2)  # the flight log's tracked and nominal
        if self.safety is not None:
            # Every tick (its range estimates follow the motion while nothing is sent), on the
            # reported velocity: the vehicle's motion, not the law's velocity reference.
            ss = self.safety.step_tracked(tracked, velocity,
                                          hs.accel_ned_m_s2 if homing else None)
            self.last_safety = ss
            if ss.accel_ned_m_s2 is not None:
                hs = _with_accel(hs, ss.accel_ned_m_s2)
            self.safety_ticks += int(ss.active)
        arrival_velocity = (self.inertial.arrival_velocity(velocity)
                            if self.inertial is not None else velocity - n_hat
                            if n_hat is not None and m.arrival.corrected_speed else velocity)
        tick_speed = (float(inertial_tick_speed(
            arrival_velocity, self.inertial.filter.on, self.inertial.filter.velocity_sigma()
            if m.arrival.speed_sigmas > 0.0 else 0.0, m.arrival.speed_sigmas))
            if self.inertial is not None else None)  # not still where it fell back
        arrived = self.monitor.update(unix, hs, arrival_velocity, tick_speed) if homing else False
        if not homing:
            self.monitor.reset()
        self._keep_arrival_inputs(homing, arrival_velocity, tick_speed)
        if arrived and self.inertial is not None:
            stop = self.arrival_stop = stop_velocity(velocity, arrival_velocity)
            self.log.event("arrival_stop", t=unix, velocity_m_s=np.round(stop, 4).tolist())
        elif self.supervisor.state is not State.ARRIVED:
            self.arrival_stop = None
        still_speed = (speed if self.arrival_stop is None
                       else stop_speed(velocity, self.arrival_stop))
        status = link.status
        alive = link.autopilot_alive(now, m.timeouts.autopilot_s)
        inputs = Inputs(
            t_s=now, link_ok=alive,
            mode_ok=alive and status is not None and status.mode == self._control_mode,
            armed=status is not None and status.armed,
            bearings_fresh=now - self.last_frame_s <= m.timeouts.bearings_s,
            field_ok=hs.accel_ned_m_s2 is not None, velocity_ok=vel_ok, arrived=arrived,
            still=vel_ok and still_speed < STILL_SPEED_M_S,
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
            if self.correction is not None:
                self.correction.reset()
            if self.inertial is not None:
                self.inertial.reset()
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

    def _keep_arrival_inputs(self, fed: bool, velocity: FloatArray,
                             tick_speed: float | None) -> None:
        """What the arrival test read this tick (``fed``: it ran), kept for the flight log's
        arrival record; the filter's 1-sigma is taken here, before the tick's command or a
        reset changes the filter, and only with a flight log (an eigenvalue a tick otherwise,
        where ``arrival.speed_sigmas`` is 0)."""
        if not fed:
            self.last_arrival_velocity = self.last_tick_speed = self.last_velocity_sigma = None
            return
        self.last_arrival_velocity, self.last_tick_speed = velocity, tick_speed
        f = self.inertial.filter if self.inertial is not None else None
        self.last_velocity_sigma = (float(f.velocity_sigma())
                                    if f is not None and bool(f.on)
                                    and type(self.log) is not NullSink else None)

    def _act(self, d: Decision, hs: HomingStep, now: float) -> None:
        accel = hs.accel_ned_m_s2
        dt = now - self._last_act_s
        self._last_act_s = now
        # Stopped between the decision and the send (SIGSTOP, a stall in the poll): the
        # decision is on bearings older than their timeout; brake instead.
        stale = self.mono() - now > self.mission.timeouts.bearings_s
        flown: FloatArray | None = None
        if d.action is Action.ACCEL and accel is not None and not stale and \
                self._send_command(accel, dt, now):
            self.last_accel = flown = accel
        elif d.action in (Action.STOP, Action.ACCEL):
            # A stop, or an acceleration that could not be sent: brake (CONTRACT 6). After an
            # arrival on the inertial velocity the stop's velocity is the report's error there.
            stop = self.arrival_stop if d.state is State.ARRIVED else None
            if stop is not None:
                held: FloatArray = stop
                self._guarded("stop setpoint",
                              lambda: self.link.send_velocity(held, np.zeros(3)), now)
            else:
                self._guarded("stop setpoint", self.link.send_stop, now)
            self.last_accel = np.zeros(3)
        if self.inertial is not None:
            self.inertial.command(flown)  # what flies until the next tick (None: not known)

    def _send_command(self, accel: FloatArray, dt: float, now: float) -> bool:
        """The law's acceleration as the mission's setpoint (acceleration, or the velocity
        reference advanced by it with the acceleration as feed-forward)."""
        if not self._velocity_mode:
            return self._guarded("acceleration setpoint", lambda: self.link.send_accel(accel), now)
        if self.vref.velocity_m_s is None:
            return False
        velocity = self.vref.advance(accel, dt)
        if self.n_hat is not None:
            velocity = velocity + self.n_hat  # the autopilot's estimate goes there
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
        pitch, yaw = self._gimbal_command(axis, now)
        self._gimbal_yaw = yaw
        self._log_gimbal = (pitch, yaw)
        self._log_axis = axis
        self._guarded("gimbal command", lambda: self.link.send_gimbal(pitch, yaw), now)

    def _gimbal_command(self, axis: FloatArray, now: float) -> tuple[float, float]:
        """(pitch, yaw) rad, earth frame: with the heading known and ``gimbal.pan_tolerance_deg``
        above 0, the pan-tilt command whose pan stays put within the room the landmarks leave
        (companion.core.pan_aim); else the axis, its yaw held at the nadir (core.aim_yaw)."""
        g = self.mission.gimbal
        heading = self.link.heading_rad(now)
        if heading is None or g.pan_tolerance_deg <= 0.0:
            pitch, yaw = command_pitch_yaw(axis, self._gimbal_yaw)  # yaw held at the nadir
            self._gimbal_pan = None if heading is None else wrap_pi(yaw - heading)
            return pitch, yaw
        tol = tolerance_rad(axis, self.law.aim_bearings(), self.law.params.fov_rad,
                            math.radians(g.pan_tolerance_deg))
        lo, hi = g.pan_range_deg
        cmd = pan_command(axis, heading, self._gimbal_pan, tol,
                          (math.radians(lo), math.radians(hi)))
        self._gimbal_pan = cmd.pan_rad
        return cmd.pitch_rad, cmd.yaw_rad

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
            zenoh_endpoints=endpoints_text(z.mode, z.connect, z.listen),
            bearings_age_s=now - self.last_frame_s, visible=tuple(hs.visible_ids),
            landmarks=len(m.landmark_ids),
            angle_to_home_deg=math.degrees(fv.angle_to_home_rad) if fv else None,
            speed_m_s=speed, accel_m_s2=float(np.linalg.norm(self.last_accel)),
            setpoints=self.link.setpoints_sent))
        if line is not None:
            log.info("%s", line)



def _with_accel(hs: HomingStep, accel: FloatArray) -> HomingStep:
    """``dataclasses.replace(hs, accel_ned_m_s2=accel)`` without its per-call introspection
    (every field by position; tests/unit/test_tick_with_accel.py checks it names them all)."""
    return HomingStep(hs.field, accel, hs.gimbal_axis_ned, hs.visible_ids, hs.all_visible,
                      hs.arrival_condition, hs.fov_margin_deg, hs.integral_accel_m_s2)


def endpoints_text(mode: str, connect: list[str], listen: list[str]) -> str:
    """``zenoh peer connecting to tcp/...; listening on tcp/...`` for the waiting message."""
    parts = [f"connecting to {', '.join(connect)}"] if connect else []
    parts += [f"listening on {', '.join(listen)}"] if listen else []
    return f"zenoh {mode} " + ("; ".join(parts) or "with no endpoint")
