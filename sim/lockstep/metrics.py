"""Episode metrics (CONTRACT section 8), from the truth the simulator knows.

The recorder is fed at every control tick (truth position, velocity, the
commanded acceleration) and at every camera frame (FOV margin and whether a
landmark that should be in view lay outside the cone), plus the companion's
own arrival declaration. ``finish`` returns the metrics dict with exactly the
contract's keys, and the traces for the plot.

Definitions:

- arrived: truth within ``arrival_radius_m`` of home at speed < 0.2 m/s,
  continuously for 1 s; ``time_to_arrival_s`` is when that 1 s window began.
- fov_margin_deg: phi_FOV minus the widest pairwise angle between the true
  bearings of the landmarks (the paper's constraint, eq. (FOV)).
- fov_violations: camera frames in which a landmark that should be in view
  (every landmark not occluded by an injected fault) lay outside the cone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from companion.core.types import FloatArray

ARRIVAL_SPEED_M_S = 0.2
ARRIVAL_HOLD_S = 1.0

METRIC_KEYS = (
    "arrived",
    "time_to_arrival_s",
    "declared_arrived",
    "error_at_declaration_m",
    "time_to_0p1m_s",
    "final_error_m",
    "path_length_m",
    "straight_line_m",
    "min_fov_margin_deg",
    "fov_violations",
    "max_speed_mps",
    "max_accel_cmd_mps2",
    "setpoints_sent",
    "bearing_msgs_rejected",
)


@dataclass
class Trace:
    """Time series kept for plots (lists while recording)."""

    t_s: list[float] = field(default_factory=list)
    position_m: list[FloatArray] = field(default_factory=list)
    distance_m: list[float] = field(default_factory=list)
    accel_cmd_m_s2: list[float] = field(default_factory=list)
    frame_t_s: list[float] = field(default_factory=list)
    fov_margin_deg: list[float] = field(default_factory=list)


class EpisodeRecorder:
    """Accumulates one episode's truth and computes its metrics.

    Parameters
    ----------
    home_m
        Truth home, NED m.
    arrival_radius_m
        Success radius (world ``arrival_radius_m``).
    keep_trace
        Keep the time series for plotting (costs memory; off in benchmarks).
    """

    def __init__(self, home_m: FloatArray, arrival_radius_m: float, keep_trace: bool = True) -> None:
        self.home_m = np.asarray(home_m, dtype=np.float64)
        self.radius_m = arrival_radius_m
        self.keep_trace = keep_trace
        self.trace = Trace()
        self._start: FloatArray | None = None
        self._last: FloatArray | None = None
        self._path_m = 0.0
        self._rest_since: float | None = None
        self.arrival_time_s: float | None = None
        self._t_0p1: float | None = None
        self._max_speed = 0.0
        self._max_accel = 0.0
        self._min_margin = math.inf
        self.fov_violations = 0
        self.setpoints_sent = 0
        self.bearing_msgs_rejected = 0
        self.declared_time_s: float | None = None
        self.error_at_declaration_m: float | None = None
        self._final_error = math.nan

    @property
    def arrived(self) -> bool:
        return self.arrival_time_s is not None

    def sample(
        self,
        t_s: float,
        position_m: FloatArray,
        velocity_m_s: FloatArray,
        accel_cmd_m_s2: FloatArray | None,
    ) -> None:
        """One control tick of truth; ``accel_cmd_m_s2`` None when no setpoint was sent."""
        pos = np.asarray(position_m, dtype=np.float64)
        if self._start is None:
            self._start = pos.copy()
        if self._last is not None:
            step = pos - self._last
            self._path_m += math.sqrt(float(step @ step))  # = np.linalg.norm for a vector
        self._last = pos.copy()
        off = pos - self.home_m
        dist = math.sqrt(float(off @ off))
        self._final_error = dist
        vel = np.asarray(velocity_m_s, dtype=np.float64)
        speed = math.sqrt(float(vel @ vel))
        self._max_speed = max(self._max_speed, speed)
        accel_norm = 0.0
        if accel_cmd_m_s2 is not None:
            self.setpoints_sent += 1
            cmd = np.asarray(accel_cmd_m_s2, dtype=np.float64)
            accel_norm = math.sqrt(float(cmd @ cmd))
            self._max_accel = max(self._max_accel, accel_norm)
        if self._t_0p1 is None and dist <= 0.1:
            self._t_0p1 = t_s
        if self.arrival_time_s is None:
            if dist <= self.radius_m and speed < ARRIVAL_SPEED_M_S:
                if self._rest_since is None:
                    self._rest_since = t_s
                if t_s - self._rest_since >= ARRIVAL_HOLD_S:
                    self.arrival_time_s = self._rest_since
            else:
                self._rest_since = None
        if self.keep_trace:
            tr = self.trace
            tr.t_s.append(t_s)
            tr.position_m.append(pos.copy())
            tr.distance_m.append(dist)
            tr.accel_cmd_m_s2.append(accel_norm)

    def frame(self, t_s: float, fov_margin_deg: float, violation: bool) -> None:
        """One camera frame: truth FOV margin and whether a landmark left the cone."""
        self._min_margin = min(self._min_margin, fov_margin_deg)
        if violation:
            self.fov_violations += 1
        if self.keep_trace:
            self.trace.frame_t_s.append(t_s)
            self.trace.fov_margin_deg.append(fov_margin_deg)

    def declare(self, t_s: float, position_m: FloatArray) -> None:
        """The companion declared arrival (bearing-only) at ``t_s``."""
        if self.declared_time_s is None:
            self.declared_time_s = t_s
            self.error_at_declaration_m = float(np.linalg.norm(position_m - self.home_m))

    def finish(self) -> dict[str, Any]:
        """The CONTRACT section 8 metrics (floats rounded for readability)."""
        straight = (
            float(np.linalg.norm(self._start - self.home_m)) if self._start is not None else 0.0
        )
        return {
            "arrived": self.arrived,
            "time_to_arrival_s": _round(self.arrival_time_s),
            "declared_arrived": self.declared_time_s is not None,
            "error_at_declaration_m": _round(self.error_at_declaration_m, 4),
            "time_to_0p1m_s": _round(self._t_0p1),
            "final_error_m": _round(self._final_error, 4),
            "path_length_m": _round(self._path_m),
            "straight_line_m": _round(straight),
            "min_fov_margin_deg": _round(self._min_margin if math.isfinite(self._min_margin) else None),
            "fov_violations": self.fov_violations,
            "max_speed_mps": _round(self._max_speed),
            "max_accel_cmd_mps2": _round(self._max_accel),
            "setpoints_sent": self.setpoints_sent,
            "bearing_msgs_rejected": self.bearing_msgs_rejected,
        }


def _round(x: float | None, digits: int = 3) -> float | None:
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), digits)


def fov_margin_deg(truth_bearings: FloatArray, fov_rad: float) -> float:
    """phi_FOV minus the widest pairwise angle of the true bearings, degrees."""
    b = np.asarray(truth_bearings, dtype=np.float64)
    if b.shape[0] < 2:
        return math.degrees(fov_rad)
    cos = b @ b.T
    widest = math.acos(min(1.0, max(-1.0, float(cos.min()))))
    return math.degrees(fov_rad - widest)
