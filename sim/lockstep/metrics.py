"""Episode metrics (docs/interfaces.md), from the truth the simulator knows.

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
- max_fov_excess_deg: the depth of the worst violation: the largest angle by which a
  landmark lay outside the camera cone (its angle from the camera axis minus fov / 2) in
  any frame; 0 if none ever did (extension, issue 13).
- max_tilt_deg: the largest tilt the commanded accelerations ask of a multicopter, the angle
  between the thrust a - g and the vertical, atan(|a_horizontal| / (g - a_down)) (planar
  worlds: atan(|a| / g)); what a faster setting costs the camera (extension, issue 13).
- safety_ticks: control ticks in which the safety filter changed the command (extension).
- speed_at_declaration_m_s: the truth speed when the companion declared arrival (None if it
  did not, or if the caller knew no velocity); a declaration is a promise that the vehicle
  is still (extension, issue 21).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from companion.core.batchops import dot_last, min_last, norm_last
from companion.core.field import pair_indices
from companion.core.types import FloatArray

ARRIVAL_SPEED_M_S = 0.2
ARRIVAL_HOLD_S = 1.0

METRIC_KEYS = (
    "arrived",
    "time_to_arrival_s",
    "declared_arrived",
    "error_at_declaration_m",
    "speed_at_declaration_m_s",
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
    "max_fov_excess_deg",
    "max_tilt_deg",
    "safety_ticks",
)

GRAVITY_M_S2 = 9.80665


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
        self.speed_at_declaration_m_s: float | None = None
        self._final_error = math.nan
        self._max_excess = 0.0
        self._max_tilt = 0.0
        self.safety_ticks = 0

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
            self._path_m += _norm(pos - self._last)
        self._last = pos.copy()
        dist = _norm(pos - self.home_m)
        self._final_error = dist
        vel = np.asarray(velocity_m_s, dtype=np.float64)
        speed = _norm(vel)
        self._max_speed = max(self._max_speed, speed)
        accel_norm = 0.0
        if accel_cmd_m_s2 is not None:
            self.setpoints_sent += 1
            cmd = np.asarray(accel_cmd_m_s2, dtype=np.float64)
            accel_norm = _norm(cmd)
            self._max_accel = max(self._max_accel, accel_norm)
            self._max_tilt = max(self._max_tilt, float(tilt_deg(cmd)))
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

    def frame(self, t_s: float, fov_margin_deg: float, violation: bool,
              excess_deg: float = 0.0) -> None:
        """One camera frame: truth FOV margin, whether a landmark left the cone, and by how
        much the worst one lay outside it (deg, <= 0 inside)."""
        self._min_margin = min(self._min_margin, fov_margin_deg)
        self._max_excess = max(self._max_excess, excess_deg)
        if violation:
            self.fov_violations += 1
        if self.keep_trace:
            self.trace.frame_t_s.append(t_s)
            self.trace.fov_margin_deg.append(fov_margin_deg)

    def safety(self, active: bool) -> None:
        """One control tick: whether the safety filter changed the command."""
        self.safety_ticks += int(active)

    def declare(self, t_s: float, position_m: FloatArray,
                velocity_m_s: FloatArray | None = None) -> None:
        """The companion declared arrival (bearing-only) at ``t_s``; truth position (NED m)
        and, where the caller knows it, truth velocity (NED m/s) then."""
        if self.declared_time_s is None:
            self.declared_time_s = t_s
            self.error_at_declaration_m = float(np.linalg.norm(position_m - self.home_m))
            if velocity_m_s is not None:
                self.speed_at_declaration_m_s = _norm(np.asarray(velocity_m_s, dtype=np.float64))

    def finish(self) -> dict[str, Any]:
        """The docs/interfaces.md metrics (floats rounded for readability)."""
        straight = (
            float(np.linalg.norm(self._start - self.home_m)) if self._start is not None else 0.0
        )
        return {
            "arrived": self.arrived,
            "time_to_arrival_s": _round(self.arrival_time_s),
            "declared_arrived": self.declared_time_s is not None,
            "error_at_declaration_m": _round(self.error_at_declaration_m, 4),
            "speed_at_declaration_m_s": _round(self.speed_at_declaration_m_s, 4),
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
            "max_fov_excess_deg": _round(self._max_excess),
            "max_tilt_deg": _round(self._max_tilt, 2),
            "safety_ticks": self.safety_ticks,
        }


def _norm(x: FloatArray) -> float:
    """|x| as the batched recorder computes it (products summed; a BLAS dot rounds otherwise)."""
    return math.sqrt(float((x * x).sum()))


def _round(x: float | None, digits: int = 3) -> float | None:
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), digits)


def fov_margin_deg(truth_bearings: FloatArray, fov_rad: float) -> float:
    """phi_FOV minus the widest pairwise angle of the true bearings (k, d), degrees."""
    b = np.asarray(truth_bearings, dtype=np.float64)
    if b.shape[0] < 2:
        return math.degrees(fov_rad)
    return float(fov_margin_deg_batch(b, fov_rad))


def fov_excess_deg(truth_bearings: FloatArray, axis: FloatArray, fov_rad: float | FloatArray
                   ) -> FloatArray:
    """The worst landmark's angle from the camera ``axis`` minus fov / 2, degrees (> 0: that
    far outside the cone), over leading batch axes: bearings (..., k, d), axis (..., d).
    Zero rows (no bearing) do not count."""
    b = np.asarray(truth_bearings, dtype=np.float64)
    dots = dot_last(b, np.asarray(axis, dtype=np.float64)[..., None, :])
    dots = np.where(norm_last(b) > 0.0, dots, 1.0)
    worst = np.minimum(1.0, np.maximum(-1.0, min_last(dots)))
    out: FloatArray = np.degrees(np.arccos(worst) - 0.5 * np.asarray(fov_rad))
    return out


def tilt_deg(accel_m_s2: FloatArray) -> FloatArray:
    """The tilt a multicopter needs for the acceleration (..., d), degrees: the angle between
    the thrust a - g and the vertical (NED, d = 3); atan(|a| / g) for planar (d = 2) worlds."""
    a = np.asarray(accel_m_s2, dtype=np.float64)
    if a.shape[-1] == 3:
        horizontal = np.sqrt(a[..., 0] * a[..., 0] + a[..., 1] * a[..., 1])
        out: FloatArray = np.degrees(np.arctan2(horizontal, GRAVITY_M_S2 - a[..., 2]))
        return out
    out = np.degrees(np.arctan2(norm_last(a), GRAVITY_M_S2))
    return out


def fov_margin_deg_batch(truth_bearings: FloatArray, fov_rad: float | FloatArray) -> FloatArray:
    """:func:`fov_margin_deg` over leading batch axes: bearings (..., k, d), k >= 2, fov (...)."""
    b = truth_bearings
    i, j = pair_indices(b.shape[-2])
    cos = min_last(dot_last(b[..., i, :], b[..., j, :]))
    out: FloatArray = np.degrees(fov_rad - np.arccos(np.minimum(1.0, np.maximum(-1.0, cos))))
    return out


class BatchRecorder:
    """:class:`EpisodeRecorder` for N episodes at once (no traces), arrays of shape (N,).

    The same definitions, tick by tick, on the episodes still running; :meth:`take` keeps
    the rows of the episodes that go on, :meth:`finish_rows` gives the metrics of the rows
    that end.

    Parameters
    ----------
    home_m
        Truth home per episode, (N, d).
    arrival_radius_m
        Success radius per episode, (N,).
    """

    _ARRAYS = ("home_m", "radius_m", "start", "last", "path_m", "rest_since", "arrival_time_s",
               "t_0p1", "max_speed", "max_accel", "min_margin", "fov_violations",
               "setpoints_sent", "declared_time_s", "error_at_declaration_m", "speed_at_declaration_m_s",
               "final_error",
               "max_excess", "max_tilt", "safety_ticks")

    def __init__(self, home_m: FloatArray, arrival_radius_m: FloatArray) -> None:
        n, d = home_m.shape
        self.home_m = np.asarray(home_m, dtype=np.float64)
        self.radius_m = np.asarray(arrival_radius_m, dtype=np.float64)
        self.start = np.full((n, d), np.nan)
        self.last = np.full((n, d), np.nan)
        self.path_m = np.zeros(n)
        self.rest_since = np.full(n, np.nan)
        self.arrival_time_s = np.full(n, np.nan)
        self.t_0p1 = np.full(n, np.nan)
        self.max_speed = np.zeros(n)
        self.max_accel = np.zeros(n)
        self.min_margin = np.full(n, np.inf)
        self.fov_violations = np.zeros(n, dtype=np.int64)
        self.setpoints_sent = np.zeros(n, dtype=np.int64)
        self.declared_time_s = np.full(n, np.nan)
        self.error_at_declaration_m = np.full(n, np.nan)
        self.speed_at_declaration_m_s = np.full(n, np.nan)
        self.final_error = np.full(n, np.nan)
        self.max_excess = np.zeros(n)
        self.max_tilt = np.zeros(n)
        self.safety_ticks = np.zeros(n, dtype=np.int64)

    @property
    def arrived(self) -> np.ndarray:
        out: np.ndarray = ~np.isnan(self.arrival_time_s)
        return out

    def sample(self, t_s: float, position_m: FloatArray, velocity_m_s: FloatArray,
               accel_cmd_m_s2: FloatArray, sent: np.ndarray) -> None:
        """One control tick of truth for every episode; ``sent`` (N,) where a setpoint
        ``accel_cmd_m_s2`` (N, d) was sent."""
        first = np.isnan(self.start[:, 0])
        if first.any():
            self.start[first] = position_m[first]
        step = position_m - self.last
        # The first sample has no previous one: its NaN step adds nothing.
        self.path_m += np.where(first, 0.0, norm_last(step))
        self.last = position_m.copy()
        dist = norm_last(position_m - self.home_m)
        self.final_error = dist
        speed = norm_last(velocity_m_s)
        self.max_speed = np.maximum(self.max_speed, speed)
        self.setpoints_sent += sent
        accel_norm = norm_last(accel_cmd_m_s2)
        self.max_accel = np.where(sent, np.maximum(self.max_accel, accel_norm), self.max_accel)
        self.max_tilt = np.where(sent, np.maximum(self.max_tilt, tilt_deg(accel_cmd_m_s2)),
                                 self.max_tilt)
        self.t_0p1 = np.where(np.isnan(self.t_0p1) & (dist <= 0.1), t_s, self.t_0p1)
        waiting = np.isnan(self.arrival_time_s)
        at_rest = dist <= self.radius_m
        at_rest &= speed < ARRIVAL_SPEED_M_S
        self.rest_since = np.where(waiting & at_rest & np.isnan(self.rest_since), t_s,
                                   np.where(waiting & ~at_rest, np.nan, self.rest_since))
        done = waiting & at_rest & (t_s - self.rest_since >= ARRIVAL_HOLD_S)
        self.arrival_time_s = np.where(done, self.rest_since, self.arrival_time_s)

    def frame(self, fov_margin_deg: FloatArray, violation: np.ndarray,
              excess_deg: FloatArray) -> None:
        """One camera frame: truth FOV margin (N,), whether a landmark left the cone (N,), and
        the worst landmark's angle beyond the cone (N,, deg)."""
        self.min_margin = np.minimum(self.min_margin, fov_margin_deg)
        self.fov_violations += violation
        self.max_excess = np.maximum(self.max_excess, excess_deg)

    def safety(self, active: np.ndarray) -> None:
        """One control tick: where the safety filter changed the command (N,)."""
        self.safety_ticks += active

    def declare(self, t_s: float, position_m: FloatArray, velocity_m_s: FloatArray,
                rows: np.ndarray) -> None:
        """The companion of each episode in ``rows`` (bool (N,)) declared arrival at ``t_s``;
        truth positions (N, d, NED m) and velocities (N, d, NED m/s)."""
        rows = rows & np.isnan(self.declared_time_s)
        if rows.any():
            self.declared_time_s[rows] = t_s
            for n in np.flatnonzero(rows):  # as EpisodeRecorder.declare, once per episode
                self.error_at_declaration_m[n] = np.linalg.norm(position_m[n] - self.home_m[n])
                self.speed_at_declaration_m_s[n] = _norm(velocity_m_s[n])

    def take(self, rows: np.ndarray) -> None:
        """Keep the episodes ``rows`` (an index array or a mask), in that order."""
        for name in self._ARRAYS:
            setattr(self, name, getattr(self, name)[rows])

    def finish_rows(self, rows: np.ndarray) -> list[dict[str, Any]]:
        """The metrics (docs/interfaces.md) of the episodes ``rows``, as :meth:`EpisodeRecorder.finish`."""
        out = []
        for n in np.flatnonzero(rows) if rows.dtype == bool else rows:
            start = self.start[n]
            straight = (float(np.linalg.norm(start - self.home_m[n]))
                        if not np.isnan(start[0]) else 0.0)
            margin = float(self.min_margin[n])
            out.append({
                "arrived": bool(not np.isnan(self.arrival_time_s[n])),
                "time_to_arrival_s": _round(_none(self.arrival_time_s[n])),
                "declared_arrived": bool(not np.isnan(self.declared_time_s[n])),
                "error_at_declaration_m": _round(_none(self.error_at_declaration_m[n]), 4),
                "speed_at_declaration_m_s": _round(_none(self.speed_at_declaration_m_s[n]), 4),
                "time_to_0p1m_s": _round(_none(self.t_0p1[n])),
                "final_error_m": _round(float(self.final_error[n]), 4),
                "path_length_m": _round(float(self.path_m[n])),
                "straight_line_m": _round(straight),
                "min_fov_margin_deg": _round(margin if math.isfinite(margin) else None),
                "fov_violations": int(self.fov_violations[n]),
                "max_speed_mps": _round(float(self.max_speed[n])),
                "max_accel_cmd_mps2": _round(float(self.max_accel[n])),
                "setpoints_sent": int(self.setpoints_sent[n]),
                "bearing_msgs_rejected": 0,
                "max_fov_excess_deg": _round(float(self.max_excess[n])),
                "max_tilt_deg": _round(float(self.max_tilt[n]), 2),
                "safety_ticks": int(self.safety_ticks[n]),
            })
        return out


def _none(x: np.floating[Any] | float) -> float | None:
    return None if math.isnan(x) else float(x)
