"""``homing fly``: the composition root of the companion (the one loop).

This module runs the loop (:meth:`Companion.run`, the hand-over) and wires the real I/O
(:func:`fly`); one control step is companion.tick, the flight-log records
companion.app_records, the I/O it needs companion.app_ports.

Frames -> tracker -> field -> control -> supervisor -> setpoints::

    Zenoh bearings --> tracker (tracker.engine) --> HomingLaw (field + damped double
    integrator) --> SafetyFilter (mission ``safety``, off by default) --> ArrivalMonitor
    --> Supervisor --> MAVLink accel / stop
                                                  --> gimbal pitch-yaw, STATUSTEXT
                                                  --> status on Zenoh, flight log

The loop waits for a new camera frame with the time to the next deadline as the
timeout: a frame is folded into the tracker and a control step runs at once, so
the setpoint it causes leaves within a millisecond or two of its arrival; with no
frame, a step runs at ``control.rate_hz`` with the tracker predicting. The
deadlines lie on a grid of the control period (companion.core.tick_grid): a late
step does not push the later ones back, a frame step starts the grid again from
its start, and periods missed whole are skipped, not run in a burst. Every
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

import functools
import logging
from pathlib import Path

from companion.app_ports import AutopilotStatusLike, BearingsIn, LinkLike, Received
from companion.config import Mission
from companion.core.supervisor import Action, Decision, State
from companion.core.tick_grid import TickGrid
from companion.logs.sink import open_log
from companion.protocol.mavlink_events import Intent, intent_mode
from companion.tick import (
    SEND_ERROR_REPORT_S,
    VELOCITY_STALE_S,
    CompanionTick,
    endpoints_text,
)
from companion.tick_report import STATUS_PERIOD_S

__all__ = ["HANDOVER_CONFIRM_S", "HANDOVER_RETRY_S", "SEND_ERROR_REPORT_S", "STATUS_PERIOD_S",
           "VELOCITY_STALE_S", "AutopilotStatusLike", "BearingsIn", "Companion", "LinkLike",
           "Received", "fly"]

log = logging.getLogger("homing.fly")

HANDOVER_CONFIRM_S = 3.0
"""How long the companion waits for the autopilot to show the hand-over mode before exiting."""

HANDOVER_RETRY_S = 1.0


class Companion(CompanionTick):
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
                # The autopilot keeps the last setpoint; after arrival on the inertial
                # velocity that is a velocity (PX4's estimated error, core.arrival_stop).
                # Leave the documented stop behind instead: zero velocity (docs/interfaces.md).
                for _ in range(3):
                    self._guarded("stop setpoint", self.link.send_stop, self.mono())
                return False
            if now >= next_request:
                next_request = now + HANDOVER_RETRY_S
                self._guarded(f"{intent} request", lambda: self.link.request(intent), now)
            self.sleep(0.02)

    def run(self) -> int:
        """The loop, until DONE (exit 0), ABORT (exit 1); a signal ends it through STOPPING."""
        self.log.header(self._log_header())
        self.log.event("start", t=self.wall(), mission=self.mission.source)
        from companion.security_report import mission_security  # noqa: PLC0415

        summary, warnings = mission_security(self.mission)
        log.info("%s", summary)  # the locks in force, in the journal
        for text in warnings:  # an open link another computer reaches, a certificate's end
            log.warning("%s", text)
            self.log.event("security_warning", t=self.wall(), text=text)
        grid = TickGrid(self.period_s, self.mono())
        d: Decision | None = None
        try:
            while True:
                got = self.bus.wait_bearings(self._seq, grid.timeout_s(self.mono()))
                woke = self.mono()
                used = False
                if got is not None:
                    self._seq = got.seq
                    used = self.ingest(got.value)
                else:
                    self._lateness_ms.append(max(0.0, (woke - grid.deadline_s) * 1000.0))
                d = self.step(new_frame=used)
                grid.stepped(woke, self.mono())
                if d.finished:
                    confirmed = self.confirm_handover(d.handover) if d.handover else False
                    if self.repeat and d.state is State.DONE and not self.stop_requested.is_set():
                        self._rearm(confirmed)
                        grid.restart(self.mono())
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


def fly(mission: Mission, log_path: Path | list[Path] | None = None,
        tlog_path: Path | None = None, foxglove: str | None = None,
        repeat: bool = False) -> int:
    """Open the real link and bus, install signal handlers, run, close everything.
    ``log_path``: the flight log(s) (companion.logs); ``tlog_path``: the MAVLink tlog;
    ``foxglove``: ``[HOST:]PORT`` of the live view (companion.logs.live); ``repeat``:
    ``homing fly --repeat`` (home again after each hand-over)."""
    import signal  # noqa: PLC0415

    from companion.io import zenoh_refusals  # noqa: PLC0415
    from companion.io.mavlink_link import MavlinkLink  # noqa: PLC0415
    from companion.io.zenoh_bus import ZenohBus  # noqa: PLC0415
    from companion.logs.tlog import open_tlog_transport  # noqa: PLC0415

    flight_log = open_log(log_path, live=foxglove)
    link = MavlinkLink(mission.mavlink, transport=open_tlog_transport(mission.mavlink.url, tlog_path))
    tap = None
    try:
        tap = zenoh_refusals.install_for(mission.zenoh)
        with ZenohBus(mission.zenoh) as bus:
            app = Companion(mission, link, bus, flight_log=flight_log, repeat=repeat)
            z = mission.zenoh
            log.info("%s: %d landmarks (%s); autopilot (%s) on %s; bearings on %s, %s",
                     mission.source, len(mission.landmark_ids), " ".join(mission.landmark_ids),
                     mission.mavlink.autopilot, mission.mavlink.url, z.bearings_key,
                     endpoints_text(z.mode, z.connect, z.listen))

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
        if tap is not None:
            tap.close()
