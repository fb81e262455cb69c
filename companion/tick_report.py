"""What a control tick reports (:class:`TickReports`, a base of
:class:`companion.tick.CompanionTick`): the status message on Zenoh (every
``STATUS_PERIOD_S`` and on every state change), the flight log's header and tick records
(companion.app_records builds them from the values passed), and the parts of both that the
safety filter, the gain schedule and the velocity correction add. Reads the tick's state;
changes nothing but the status's next due time and the log's per-tick leftovers."""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING

from companion.app_ports import BearingsIn, LinkLike
from companion.app_records import header_record, safety_status, tick_record
from companion.config import Mission
from companion.core.arrival import ArrivalMonitor
from companion.core.control import VelocityReference
from companion.core.gain_schedule import RangeGainSchedule
from companion.core.homing import HomingStep
from companion.core.inertial_velocity import TrackedInertial
from companion.core.quantile import percentile_linear
from companion.core.safety import SafetyFilter, SafetyStep
from companion.core.stamps import StampCheck
from companion.core.supervisor import Decision
from companion.core.types import BearingFrame, FloatArray, TrackedBearings
from companion.core.velocity_correction import TrackedCorrection
from companion.logs.sink import LogSink
from companion.protocol.bearing_codec import StatusMessage

if TYPE_CHECKING:
    from collections.abc import Callable

    import numpy as np

    from companion.core.tracking import Tracker
    from companion.flywatch import LandmarkWatch

STATUS_PERIOD_S = 0.2


class TickReports:
    """The status and the flight-log records of :class:`companion.tick.CompanionTick` (which
    sets every attribute declared here)."""

    mission: Mission
    link: LinkLike
    bus: BearingsIn
    log: LogSink
    wall: Callable[[], float]
    tracker: Tracker
    safety: SafetyFilter | None
    schedule: RangeGainSchedule | None
    correction: TrackedCorrection | None
    inertial: TrackedInertial | None
    monitor: ArrivalMonitor
    vref: VelocityReference
    stamps: StampCheck
    landmark_watch: LandmarkWatch
    last_safety: SafetyStep | None
    last_accel: np.ndarray
    last_arrival_velocity: FloatArray | None
    last_tick_speed: float | None
    last_velocity_sigma: float | None
    safety_ticks: int
    declared: bool
    arrivals: int
    send_errors: int
    _velocity_mode: bool
    _overruns: int
    _lateness_ms: deque[float]
    _next_status_s: float
    _log_frame: BearingFrame | None
    _log_gimbal: tuple[float, float] | None
    _log_axis: FloatArray | None
    _log_law: tuple[TrackedBearings | None, FloatArray | None]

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
                   "bearing_msgs_oversized": self.bus.bearings_oversized,
                   "zenoh_refused": self.bus.zenoh_refused,
                   "mavlink_rejected": self.link.frames_rejected,
                   "mavlink_bytes_discarded": self.link.bytes_discarded,
                   "mavlink_stale_bytes": self.link.stale_bytes,
                   "gated_out": self.tracker.gated_out, "declared": self.declared,
                   "arrivals": self.arrivals,
                   "send_errors": self.send_errors, "frames_stale": self.stamps.stale,
                   "frames_future": self.stamps.future, "clock_steps": self.stamps.steps,
                   "landmarks": self.landmark_watch.status(), **self._safety_status(),
                   **self._schedule_status()}))

    def _schedule_status(self) -> dict[str, object]:
        """The gain schedule's scale and range estimate for the status (empty when it is off)."""
        if self.schedule is None:
            return self._correction_status()
        r = self.schedule.range_m()
        return {**self._correction_status(),
                "gain_scale": round(float(self.schedule.scale), 4),
                "range_estimate_m": round(r, 2) if r is not None and math.isfinite(r) else None}

    def _correction_status(self) -> dict[str, object]:
        """|n_hat| of the velocity correction, m/s, and the inertial estimate's source (each
        absent when it is off)."""
        out: dict[str, object] = {} if self.inertial is None else inertial_status(self.inertial)
        if self.correction is None:
            return out
        return {**out, "velocity_correction_m_s":
                round(self.correction.correction.correction_m_s(), 4)}

    def _safety_status(self) -> dict[str, object]:
        """The safety filter's last step for the status and the log (empty when it is off):
        whether it changed the command, by how much, the barrier and the worst margin."""
        return safety_status(self.last_safety if self.safety is not None else None,
                             self.safety_ticks)

    def _log_tick(self, unix: float, hs: HomingStep, d: Decision, velocity: FloatArray,
                  new_frame: bool, took_ms: float) -> None:
        frame, self._log_frame = (self._log_frame, None) if new_frame else (None, None)
        gimbal, self._log_gimbal = self._log_gimbal, None
        tracked, nominal = self._log_law
        self.log.tick(tick_record(
            unix, hs, d, velocity, new_frame, took_ms, last_accel=self.last_accel,
            safety={**self._safety_status(), **self._schedule_status()}, frame=frame,
            tracked=tracked, nominal=nominal,
            axis=self._log_axis,
            velocity_setpoint=self.vref.velocity_m_s if self._velocity_mode else None,
            gimbal=gimbal,
            window=self.monitor._t,  # the arrival test's held window (its sample times)
            arrival_velocity=self.last_arrival_velocity, tick_speed=self.last_tick_speed,
            velocity_sigma=self.last_velocity_sigma))

    def _log_header(self) -> dict[str, object]:
        return header_record(self.mission, self.wall())


def inertial_status(inertial: TrackedInertial) -> dict[str, object]:
    """The inertial velocity estimate for the status and the log: which velocity is in use, and
    while the filter runs its velocity (NED m/s), 1-sigma (m/s) and range scale k."""
    f = inertial.filter
    out: dict[str, object] = {"velocity_source": f.state()}
    if bool(f.on):
        d = f.dim
        out["inertial_velocity_m_s"] = [round(float(x), 4) for x in f.x[d:2 * d]]
        out["inertial_sigma_m_s"] = round(float(f.velocity_sigma()), 4)
        out["inertial_scale"] = round(float(f.x[3 * d]), 3)
    return out
