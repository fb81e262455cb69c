"""Gains that follow the range to the landmarks (mission ``control.gain_schedule: range``).

**Why.** Bearings have no scale: a world scaled by lambda about home has the same bearing
field at the scaled points, f_lambda(x) = f(x / lambda). Near home f ~ -J e with J about
proportional to 1 / r (r the landmarks' range), so the loop x'' = K f - c x' has its
natural frequency sqrt(K J) and damping ratio c / (2 sqrt(K J)): gains K, c tuned with the
landmarks 10-15 m away (PX4's accel_gain 20, damping 4) make a loop sqrt(7) times faster and
sqrt(7) times less damped with them 2 m away, which rings through home and does not arrive
(``bench/px4_fig3_safety.py``). Substituting x = lambda y shows what keeps the behaviour: K
in proportion to the range, c unchanged (the same poles, the same damping ratio, distances
in proportion). So the law flies

    K_eff = K s,    c_eff = c s^q,    s = clamp(r_est / r_ref, min_scale, 1)

with r_ref ``control.schedule_range_m`` (at and beyond it the mission's gains fly: the
schedule never makes the law stiffer than configured), ``min_scale`` the floor (a range
estimate far too short must not stall the vehicle) and q :data:`DAMPING_EXPONENT` (0: the
damping stays, as the scaling argument says; measured in docs/results.md).

**The range, bearing-only.** r_est is 1 / mean_j rho_j over the tracked landmarks, rho_j
an inverse range per landmark estimated from motion parallax exactly as the FOV safety
filter does (:func:`companion.core.safety.range_update_batch` and the tracker-lag
observers :func:`companion.core.safety.lag_update_batch`): the bearing rate is the reported
velocity across the bearing times 1 / range, u_j' = -rho_j P_j w. Its inputs are the
tracker's bearings and rates and the vehicle's velocity; never a position. The velocity is
the autopilot's report, or, with ``control.velocity_source: bearings_inertial``, the inertial
filter's where that runs settled and zero (a hold) where it runs unsettled
(:meth:`companion.core.inertial_velocity.InertialVelocity.schedule_velocity`): near home
PX4's velocity error (0.2-0.5 m/s, correlated over seconds) passes the parallax gate below
while the vehicle hovers, and bearings that do not move then read as landmarks ever farther
(paper_fig3_3d on PX4's errors: 1.6x the true range at arrival, 4-6x after 20-40 s, the gains
too stiff and the vehicle ringing through home; docs/results.md). The
mean of rho is the field's own average: the field's slope is a mean over the landmarks of
terms each proportional to its rho_j.

**What is left: the approach's bias.** A regression of the bearing rates on a velocity with
an error n reads rho times |P w|^2 / (|P w|^2 + |P n|^2) on average (errors in variables):
with PX4's error and an approach mostly along the lines of sight the learnt ranges near home
read 1.13-1.75x the truth on the PX4 flavour of the standard bench's worlds (medians; with the
report exact, paper_fig3_3d read 1.2-1.4x: the last slow metres are held, not predicted). The
inertial filter's range scale k, observed through the commanded accelerations, corrects the
range the gains fly to 0.86-1.16x (``bench/range_schedule.py --cases truth``).

**Still, or slow: hold.** A still vehicle has no parallax, and a vehicle moving slower than
its velocity estimate's error learns its error, not the range: at rest the report is the
estimate's bias, which the parallax update would read as a bearing that does not move, so
a range growing without end (the gains creeping back to the stiff ones), and which the
range prediction r' = -u . w would integrate into a range drifting at the bias (0.1 m/s is
3 m in 30 s at a 2.5 m range). So a landmark's estimate learns only while the velocity
across its bearing is at least :data:`PARALLAX_FACTOR` times ``safety.velocity_error_m_s``
(a velocity error under a third of the parallax speed), and moves with the vehicle (the
prediction) only while the reported speed is above that too; otherwise it keeps its last
value, which is still right: a vehicle that does not move does not change its ranges, and
one that creeps changes them by a creep. The approach is fast (the field's |f| is large
away from home), so the estimate is made then, with the parallax at its largest, and held
through the slow final metres. Before any parallax the estimate is r_ref (s = 1: the
mission's gains until the motion says the landmarks are closer). The scale is always within
[min_scale, 1], so the gains are always within [min_scale K, K] (damping within
[min_scale^q c, c]): finite and bounded whatever the estimate does. A velocity error
larger than ``velocity_error_m_s`` says (PX4 SITL hovering: 0.1-0.3 m/s) passes the gate
and reads as a longer range (measured there: 15 m on the approach, 30-70 m after a minute
about home), which moves s toward 1, the gains as written, never past them.

Everything broadcasts over a leading shape L of vehicles, as the safety filter does:
``homing fly`` and the scalar lockstep engine run one (shape ()), the batched engine N. One
vehicle steps on plain floats (:func:`companion.core.estimator_one.estimate_one`, the safety
filter's float path's estimator too, and :func:`scale_one`), bitwise the batched functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from companion.core.batchops import dot_last, norm_last
from companion.core.control import DoubleIntegratorGains
from companion.core.estimator_one import Vec, as_arrays, estimate_one, sum_numpy, tracked_rows, vec3
from companion.core.safety import (
    SafetyParams,
    lag_update_batch,
    mission_rows,
    range_update_batch,
)
from companion.core.types import FloatArray, TrackedBearings

ScheduleMode = Literal["none", "range"]

PARALLAX_FACTOR = 3.0
"""A landmark's range estimate learns (and follows the motion) only while the reported
velocity across its bearing (and the reported speed) is at least this many times the
velocity estimate's 1-sigma error (module docstring)."""

DAMPING_EXPONENT = 0.0
"""q in c_eff = c s^q: 0 keeps the damping (the same poles and damping ratio at every range,
module docstring)."""


@dataclass(frozen=True, slots=True)
class GainScheduleParams:
    """The schedule's settings (mission ``control.gain_schedule``, ``control.schedule_*``).

    Attributes
    ----------
    mode : ScheduleMode
        ``none`` (the mission's gains always) or ``range`` (module docstring).
    reference_range_m : float
        r_ref, m: the range at and beyond which the mission's gains fly.
    min_scale : float
        The floor of s, in (0, 1].
    min_range_m, max_range_m : float
        Bounds of the range estimates, m (the safety filter's, mission ``safety``).
    velocity_error_m_s : float
        1-sigma error of the reported velocity per axis, m/s (mission ``safety``).
    """

    mode: ScheduleMode = "none"
    reference_range_m: float = 15.0
    min_scale: float = 0.1
    min_range_m: float = 1.0
    max_range_m: float = 1000.0
    velocity_error_m_s: float = 0.1

    @property
    def enabled(self) -> bool:
        return self.mode != "none"

    @property
    def min_parallax_m_s(self) -> float:
        """The speed across a bearing (and the reported speed) below which nothing is learnt, m/s."""
        return PARALLAX_FACTOR * self.velocity_error_m_s

    def range_filter(self) -> SafetyParams:
        """The inverse-range filter's settings: the safety filter's, starting at r_ref."""
        start = min(max(self.reference_range_m, self.min_range_m), self.max_range_m)
        return SafetyParams(min_range_m=self.min_range_m, max_range_m=self.max_range_m,
                            initial_range_m=start, velocity_error_m_s=self.velocity_error_m_s)


def damping_scale(scale: float | FloatArray) -> float | FloatArray:
    """The damping's factor s^q for the gain's factor s (:data:`DAMPING_EXPONENT`)."""
    return scale ** DAMPING_EXPONENT


def scaled_gains(gains: DoubleIntegratorGains, scale: float) -> DoubleIntegratorGains:
    """``gains`` with accel_gain times ``scale`` and damping times :func:`damping_scale`; the
    limits (max_accel, max_speed) unchanged."""
    if scale == 1.0:
        return gains
    return replace(gains, accel_gain=gains.accel_gain * scale,
                   damping_per_s=gains.damping_per_s * float(damping_scale(scale)))


def scale_from_rho(rho: FloatArray, mask: np.ndarray, reference_range_m: float,
                   min_scale: float, previous: FloatArray) -> FloatArray:
    """s = clamp(1 / (mean rho r_ref), min_scale, 1) over the rows of ``mask`` with an
    estimate, (L,); ``previous`` where there is none (no landmark tracked, or none started).

    ``rho`` (L, k) inverse ranges, 1/m (NaN: not started); ``mask`` (L, k).
    """
    have = mask & np.isfinite(rho)
    count = have.sum(axis=-1)
    total = np.where(have, rho, 0.0).sum(axis=-1)
    ratio = total / np.maximum(count, 1) * reference_range_m  # r_ref / r
    # At or beyond r_ref (to rounding: the start, rho = 1 / r_ref) exactly 1, the mission's
    # gains; no division for a ratio near 0 (an infinite range).
    far = ratio <= 1.0 + 1e-12
    scale = np.where(far, 1.0, np.maximum(min_scale, 1.0 / np.where(far, 1.0, ratio)))
    out: FloatArray = np.where(count > 0, scale, previous)
    return out


def scale_one(rho: list[float], tracked: list[int], reference_range_m: float,
              min_scale: float, previous: float) -> float:
    """:func:`scale_from_rho` of one vehicle on floats: ``rho`` (k, 1/m, NaN: not started),
    ``tracked`` the mission rows tracked now; the same sum (numpy's order,
    :func:`companion.core.estimator_one.sum_numpy`) and the same divisions."""
    have = [0.0] * len(rho)
    count = 0
    for n in tracked:
        r = rho[n]
        if math.isfinite(r):
            have[n] = r
            count += 1
    if count == 0:
        return previous
    ratio = sum_numpy(have) / count * reference_range_m
    if ratio <= 1.0 + 1e-12:
        return 1.0
    scale = 1.0 / ratio
    return scale if not scale < min_scale else min_scale  # numpy.maximum's (NaN stays NaN)


class _Synced:
    """A state array of :class:`RangeGainSchedule`: the float path's lists become the arrays
    when it is read or set (``_sync``)."""

    def __set_name__(self, owner: type, name: str) -> None:
        self._attr = "_" + name

    def __get__(self, obj: RangeGainSchedule, owner: type | None = None) -> FloatArray:
        obj._sync()
        out: FloatArray = getattr(obj, self._attr)
        return out

    def __set__(self, obj: RangeGainSchedule, value: FloatArray) -> None:
        obj._sync()
        setattr(obj, self._attr, value)


OneState = tuple[float, list[float], list[float], list[Vec], list[Vec], float]
"""The float path's state: last time (s), rho, var, lag_err, lagged (mission order), scale."""


class RangeGainSchedule:
    """The range estimates and the gain scale of L vehicles (module docstring).

    One vehicle (shape ()) steps on floats (:meth:`step_tracked`,
    :func:`companion.core.estimator_one.estimate_one`, bitwise the batched :meth:`step`:
    tests/unit/core/test_gain_schedule_one.py); its state stays in lists between ticks and
    becomes the arrays below when one is read.

    Parameters
    ----------
    params
        The settings.
    landmark_ids
        The mission's landmarks (rows of the state, mission order).
    dim
        Bearing dimension, 2 or 3.
    shape
        The leading shape L: () one vehicle (:meth:`step_tracked`), (N,) the batched engine
        (:meth:`step` on arrays, :meth:`take` when episodes leave).

    Attributes
    ----------
    rho, var : FloatArray
        1 / range estimates (1/m) and their variances, (L, k) (NaN: not started).
    lag_err, lagged : FloatArray
        The tracker-lag observers' e (m) and lagged velocities (NED m/s), (L, k, d).
    last_t_s : FloatArray
        The last step's time, (L,), s (NaN before the first).
    scale : FloatArray
        The last step's s, (L,).
    """

    rho = _Synced()
    var = _Synced()
    lag_err = _Synced()
    lagged = _Synced()
    last_t_s = _Synced()

    def __init__(self, params: GainScheduleParams, landmark_ids: tuple[str, ...], dim: int,
                 shape: tuple[int, ...] = ()) -> None:
        self.params = params
        self.landmark_ids = landmark_ids
        self._index = {lid: n for n, lid in enumerate(landmark_ids)}
        self._filter = params.range_filter()
        self._one: OneState | None = None
        self._shape = shape
        k = len(landmark_ids)
        self.dim = dim
        self.rho = np.full((*shape, k), np.nan)
        self.var = np.full((*shape, k), np.nan)
        self.lag_err = np.zeros((*shape, k, dim))
        self.lagged = np.zeros((*shape, k, dim))
        self.last_t_s = np.full(shape, np.nan)
        self.scale = np.ones(shape)

    @property
    def scale(self) -> FloatArray:
        """The last step's s, (L,) (read without leaving the float path)."""
        if self._one is not None:
            return np.asarray(self._one[5])
        return self._scale

    @scale.setter
    def scale(self, value: FloatArray) -> None:
        self._sync()
        self._scale = value

    def _sync(self) -> None:
        """The float path's state (if it ran last) as the arrays."""
        state = self._one
        if state is not None:
            self._one = None
            last, rho, var, err, lagged, scale = state
            self._last_t_s, self._scale = np.asarray(last), np.asarray(scale)
            self._rho, self._var, self._lag_err, self._lagged = as_arrays(rho, var, err, lagged,
                                                                          self.dim)

    def take(self, rows: np.ndarray) -> None:
        """Keep the vehicles ``rows`` (shape (N,) only)."""
        for name in ("rho", "var", "lag_err", "lagged", "last_t_s", "scale"):
            setattr(self, name, getattr(self, name)[rows])

    def step(self, t_s: float, u: FloatArray, rates: FloatArray, rate_sigma: FloatArray,
             rate_lag_s: FloatArray, mask: np.ndarray, velocity_m_s: FloatArray) -> FloatArray:
        """Advance the estimates to ``t_s``; the gain scale s, (L,).

        Arrays (L, k, d), (L, k, d), (L, k), (L, k), (L, k), (L, d): the tracker's bearings,
        rates (1/s), rate sigmas (1/s) and lags (s), which landmarks it tracks, the reported
        velocity (NED m/s). Call every control tick, homing or not: the estimates follow
        the motion whatever flies it.
        """
        velocity = np.asarray(velocity_m_s, dtype=np.float64)
        dt = np.where(np.isnan(self.last_t_s), 0.0, t_s - self.last_t_s)
        self.last_t_s = np.full(self.last_t_s.shape, t_s)
        self.lag_err, self.lagged = lag_update_batch(self.lag_err, self.lagged, dt, rate_lag_s,
                                                     mask, velocity)
        gate = self.params.min_parallax_m_s
        wf = self.lagged
        along = dot_last(u, wf)
        across = np.sqrt(np.maximum(dot_last(wf, wf) - along * along, 0.0))
        learn = mask & (across >= gate)
        moving = (norm_last(velocity) >= gate)[..., None]
        # Rows neither moving nor new are left out (held); new rows start at r_ref.
        active = mask & (moving | np.isnan(self.rho))
        sigma = np.where(learn, rate_sigma, np.inf)
        self.rho, self.var = range_update_batch(self.rho, self.var, dt, u, rates, sigma, active,
                                                velocity, self.lagged, rate_lag_s, self._filter)
        p = self.params
        self.scale = scale_from_rho(self.rho, mask, p.reference_range_m, p.min_scale,
                                    self.scale)
        return self.scale

    def step_tracked(self, tracked: TrackedBearings, velocity_m_s: FloatArray) -> float:
        """One vehicle's step (shape ()): the tracker's output in, s out.

        Landmarks not in the mission are ignored; without rates (the hold-last ablation)
        nothing is learnt and s stays where it is. On floats (the class docstring): the
        batched :meth:`step`'s every state and output, bit for bit.
        """
        if self._shape != ():
            u, rates, sigma, lag, mask = mission_rows(tracked, self._index, self.dim)
            return float(self.step(tracked.stamp_s, u, rates, sigma, lag, mask,
                                   np.asarray(velocity_m_s, dtype=np.float64)))
        rows = tracked_rows(tracked, self._index)
        state = self._one
        if state is None:
            state = (float(self._last_t_s), self._rho.tolist(), self._var.tolist(),
                     [vec3(e) for e in self._lag_err.tolist()],
                     [vec3(e) for e in self._lagged.tolist()], float(self._scale))
        last, rho, var, err, lagged, scale = state
        stamp = float(tracked.stamp_s)
        f = self._filter
        estimate_one(rho, var, err, lagged, 0.0 if math.isnan(last) else stamp - last, rows,
                     vec3(np.asarray(velocity_m_s, dtype=np.float64).tolist()), f.min_range_m,
                     f.max_range_m, f.initial_range_m, f.velocity_error_m_s,
                     gate_m_s=self.params.min_parallax_m_s)
        p = self.params
        scale = scale_one(rho, [row[0] for row in rows], p.reference_range_m, p.min_scale, scale)
        self._one = (stamp, rho, var, err, lagged, scale)
        return scale

    def range_m(self) -> float | None:
        """The range the last scale came from, 1 / mean rho over the started landmarks (one
        vehicle), m; None before any estimate."""
        if self._one is not None:
            started = [r for r in self._one[1] if math.isfinite(r)]
            if not started:
                return None
            mean = sum_numpy(started) / len(started)  # numpy.mean's sum and division
        else:
            rho = self._rho[np.isfinite(self._rho)]
            if rho.size == 0:
                return None
            mean = float(rho.mean())
        return 1.0 / mean if mean > 0.0 else math.inf
