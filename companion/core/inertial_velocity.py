"""The vehicle's velocity from the bearings and the companion's own commands (mission
``control.velocity_source: bearings_inertial``), for the law's damping and the arrival test.

**Why.** With acceleration setpoints the autopilot's velocity estimate (its error n: PX4 SITL
hovering, a spread of 0.13-0.37 m/s per axis, correlated over seconds) enters the vehicle's
motion only through the law's damping term a = K f - c v_reported. On PX4's lockstep twin,
damping on the true velocity instead held the vehicle within 0.013 m of home at 0.003 m/s RMS
(camera noise 0) where the reported velocity left it wandering at 0.21 m/s
(bench/accel_oracle.py, docs/results.md). This module estimates that velocity without the
autopilot's estimate and without a position from the autopilot: the bearings give the
displacement from home, the commanded acceleration drives the motion between them.

**The measurement, bearing-only.** Near home a landmark's unit bearing is
u_j ~ u*_j - rho_j P*_j e (e the displacement from home, NED m; u*_j the mission's home
bearing, P*_j = I - u*_j u*_j^T, rho_j the inverse range, the gain schedule's estimate,
:class:`companion.core.gain_schedule.RangeGainSchedule`, learnt from parallax). Over the
tracked landmarks with a learnt range the least squares

    A e_m = b,    A = sum_j rho_j^2 P*_j,    b = -sum_j rho_j P*_j (u_j - u*_j)

gives the measured displacement e_m with covariance sigma^2 A^-1 (sigma the bearings' 1-sigma,
rad, the tracker's ``noise_deg``; the filter takes :data:`MEASUREMENT_INFLATION` times it).
The linearisation holds while every bearing is within ``max_angle_rad`` of its home bearing
(to start) or twice that (to stay); outside, nothing is measured.

**The process.** Per axis the state is [e, v, b]: e' = v, v' = a_c - drag v + b, b' = walk,
with a_c the commanded acceleration through the autopilot's first-order lag (``lag_s``), drag
the vehicle's linear drag (``drag_per_s``; PX4 does not compensate it with acceleration
setpoints: 1 / s measured on SIH) and b an acceleration bias (a thrust or tilt offset: PX4 SIH
sank at 0.3 m/s^2) learnt by the filter. The range estimates are learnt from the reported
velocity, whose error passes the schedule's parallax gate (on PX4's twin they read 1.1-2 times
long at 18 m, 3-4 times at 3 m), so the measured displacement is k e with k unknown: one more
state, k (starting at 1, kept within [:data:`MIN_SCALE`, 1 / :data:`MIN_SCALE`]), which the
commanded accelerations (in true metres) make observable whenever the vehicle accelerates. An
extended Kalman filter on the 3 d + 1 states fuses the two (H = [k I, 0, 0, e]); its velocity is
what the law damps on and the arrival test's speed clause reads. With k (paper_fig3_3d, PX4's
errors, 3 starts, 20-40 s) the estimate's error fell from 0.147 to 0.048 m/s RMS; on px4_sih
it stayed 0.001 / 0.026 m/s at 0 / 0.5 deg.

**Fallback.** The estimate is used only while the filter runs: it starts on a tick whose
bearings are measured (at least ``min_landmarks`` tracked landmarks with a learnt range, the
linearisation's angle held, the displacement seen with a 1-sigma of at most
:data:`MAX_DISPLACEMENT_SIGMA_M`) after a tick that sent an acceleration setpoint, from the
measured displacement and the reported velocity; it predicts through unmeasured ticks and
stops after :data:`MAX_BLIND_S` without a measurement, or when a tick sends no acceleration
(a stop, a hand-over: the vehicle's acceleration is then the autopilot's, not known). Where it
does not run, the reported velocity is used (:attr:`InertialVelocity.usable` says which).

Everything broadcasts over a leading shape L of vehicles: ``homing fly`` and the scalar
lockstep engine run one (shape ()), the batched engine N (:meth:`InertialVelocity.take`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from companion.core import inertial_velocity_one as one
from companion.core.batchops import count_last, dot_last
from companion.core.gain_schedule import GainScheduleParams, RangeGainSchedule
from companion.core.safety import mission_rows
from companion.core.types import FloatArray, TrackedBearings

VelocitySource = Literal["reported", "bearings_inertial"]

MAX_RANGE_REL_SIGMA = 0.5
"""A landmark's inverse range counts as learnt when its 1-sigma is at most this fraction of it
(as :data:`companion.core.velocity_correction.MAX_RANGE_REL_SIGMA`)."""

MAX_DISPLACEMENT_SIGMA_M = 2.0
"""A tick measures only when every direction of e is seen with a 1-sigma of at most this, m."""

MAX_BLIND_S = 1.0
"""The filter stops after this long without a measurement, s."""

MAX_STEP_S = 0.2
"""A gap between ticks longer than this stops the filter (the command's effect is unknown)."""

ACCEL_NOISE = 0.05
"""The process noise on v: white acceleration, m/s^2 per sqrt(Hz) (what the model misses).
On PX4's twin at 0.5 deg (3 starts, 20-40 s, bench/accel_oracle.py --still) 0.2 left the
estimate 0.160 m/s RMS from the truth, 0.05 0.071, 0.02 0.063 (with the inflation 1)."""

MEASUREMENT_INFLATION = 3.0
"""The displacement's covariance is taken as this factor squared times sigma^2 A^-1: the
tracker's bearings are smoothed over several frames, so successive ticks are not the
independent measurements a Kalman filter assumes. Measured as :data:`ACCEL_NOISE`: 1 left
0.071 m/s, 3 0.027 m/s (10 only 10 % of the ticks measured under the 2 m gate)."""

BIAS_WALK = 0.05
"""The process noise on b: a random walk, m/s^2 per sqrt(s)."""

INITIAL_VELOCITY_SIGMA = 0.4
"""1-sigma of the reported velocity the filter starts from, m/s."""

INITIAL_BIAS_SIGMA = 0.5
"""1-sigma of the acceleration bias at the start (it starts at 0), m/s^2."""

INITIAL_SCALE_SIGMA = 0.5
"""1-sigma of the range estimates' scale error k at the start (it starts at 1)."""

SCALE_WALK = 0.02
"""The process noise on k: a random walk, per sqrt(s)."""

SETTLED_SIGMA_M_S = 0.1
"""The arrival test reads the filter's velocity only once its 1-sigma is at most this (m/s);
before, the filter runs but its velocity is the start's guess still converging (on the PX4
standard bench a start 2.2 s before a declaration left the estimate 0.1-0.2 m/s slow, 1-sigma
0.10-0.12 m/s, and the vehicle declared at 0.365 m/s true), and the arrival test reads
:data:`UNSETTLED_VELOCITY_M_S`. Its 1-sigma settles to 0.054-0.091 m/s (the standard bench's
3-D worlds, 0-2 deg) about 3 s after the start; 0.05 was never reached on px4_sih."""

UNSETTLED_VELOCITY_M_S = 1000.0
"""What the arrival test reads while the filter runs unsettled (north, m/s): a speed no
speed clause passes, so a window must lie wholly after the filter settled."""

MIN_SCALE = 0.2
"""k is kept within [MIN_SCALE, 1 / MIN_SCALE]."""


@dataclass(frozen=True, slots=True)
class InertialParams:
    """The estimate's settings (mission ``control.velocity_source``, ``control.inertial_*``).

    Attributes
    ----------
    source : VelocitySource
        ``reported`` (off: the autopilot's velocity) or ``bearings_inertial`` (this module).
    drag_per_s : float
        The vehicle's linear drag under acceleration setpoints, 1/s.
    lag_s : float
        The autopilot's first-order lag from the commanded to the achieved acceleration, s.
    bearing_sigma_rad : float
        The tracked bearings' 1-sigma, rad.
    max_angle_rad : float
        The linearisation's zone: every bearing within this of its home bearing (to start).
    min_landmarks : int
        Tracked landmarks with a learnt range needed to measure.
    """

    source: VelocitySource = "reported"
    drag_per_s: float = 1.0
    lag_s: float = 0.15
    bearing_sigma_rad: float = math.radians(0.5)
    max_angle_rad: float = math.radians(6.0)
    min_landmarks: int = 2

    @property
    def enabled(self) -> bool:
        return self.source != "reported"


def displacement_from_bearings(u: FloatArray, home: FloatArray, mask: np.ndarray,
                               rho: FloatArray, proj: FloatArray | None = None
                               ) -> tuple[FloatArray, FloatArray]:
    """The least-squares displacement from home e_m and its information A (module docstring).

    ``u`` (..., k, d) unit bearings (NED), ``home`` (k, d) or (..., k, d) the home bearings, ``mask`` (..., k)
    the rows to use, ``rho`` (..., k) inverse ranges (1/m). Returns (e_m (..., d) m,
    A (..., d, d) 1/m^2); e_m solves (A + r I) e_m = b with a ridge r = 1e-9 trace(A) + 1e-12
    that only keeps a singular A solvable (the caller gates on A's smallest eigenvalue).
    ``proj``: the projections I - u* u*^T of ``home`` (:func:`home_projections`), if kept.
    """
    d = u.shape[-1]
    r = np.where(mask, np.where(np.isfinite(rho), rho, 0.0), 0.0)
    diff = u - home
    pdiff = diff - dot_last(home, diff)[..., None] * home  # P*_j (u_j - u*_j)
    if proj is None:
        proj = home_projections(home)
    a = np.sum((r * r)[..., None, None] * proj, axis=-3)
    b = -np.sum(r[..., None] * pdiff, axis=-2)
    ridge = 1e-9 * np.trace(a, axis1=-2, axis2=-1) + 1e-12
    e: FloatArray = np.linalg.solve(a + ridge[..., None, None] * np.eye(d), b[..., None])[..., 0]
    return e, a


def home_projections(home: FloatArray) -> FloatArray:
    """P*_j = I - u*_j u*_j^T of the home bearings ``home`` (..., k, d): (..., k, d, d)."""
    d = home.shape[-1]
    out: FloatArray = np.eye(d) - home[..., :, None] * home[..., None, :]
    return out


def transition(dt_s: float, drag_per_s: float) -> tuple[FloatArray, FloatArray]:
    """One axis's [e, v, b] over ``dt_s`` with a constant input a: (F (3, 3), G (3,)), the
    state advancing as F s + G a (exact for e' = v, v' = a + b - drag v, b' = 0)."""
    if drag_per_s > 1e-9:
        phi = math.exp(-drag_per_s * dt_s)
        g1 = (1.0 - phi) / drag_per_s
        g2 = (dt_s - g1) / drag_per_s
    else:
        phi, g1, g2 = 1.0, dt_s, 0.5 * dt_s * dt_s
    f = np.array([[1.0, g1, g2], [0.0, phi, g1], [0.0, 0.0, 1.0]])
    return f, np.array([g2, g1, 0.0])


def process_noise(dt_s: float) -> FloatArray:
    """One axis's discrete process noise over ``dt_s`` (:data:`ACCEL_NOISE` on v,
    :data:`BIAS_WALK` on b), (3, 3)."""
    qa = ACCEL_NOISE * ACCEL_NOISE
    qb = BIAS_WALK * BIAS_WALK
    return np.array([[qa * dt_s ** 3 / 3.0, qa * dt_s ** 2 / 2.0, 0.0],
                     [qa * dt_s ** 2 / 2.0, qa * dt_s, 0.0],
                     [0.0, 0.0, qb * dt_s]])


class InertialVelocity:
    """The filter of L vehicles (module docstring).

    Parameters
    ----------
    params
        The settings.
    home_bearings
        (k, d) the mission's home bearings, mission order, or (N, k, d) one set per vehicle.
    shape
        The leading shape L: () one vehicle, (N,) the batched engine.

    Attributes
    ----------
    x : FloatArray
        (L, 3 d + 1) the state [e (m), v (m/s), b (m/s^2), k], NED.
    p : FloatArray
        (L, 3 d + 1, 3 d + 1) its covariance.
    on : np.ndarray
        (L,) whether the filter runs (its velocity is used).
    measured : np.ndarray
        (L,) whether the last step measured the bearings.
    """

    one_vehicle_path = True
    """One vehicle (shape ()) steps through :mod:`companion.core.inertial_velocity_one` (bitwise
    the batched code's result; False: the batched code, which its test compares)."""

    def __init__(self, params: InertialParams, home_bearings: FloatArray,
                 shape: tuple[int, ...] = (), sigma_rad: FloatArray | None = None) -> None:
        self.params = params
        self.sigma_rad: FloatArray = np.asarray(
            params.bearing_sigma_rad if sigma_rad is None else sigma_rad, dtype=np.float64)
        """The bearings' 1-sigma, rad: ``params``', or one per vehicle (L,)."""
        self.home = np.asarray(home_bearings, dtype=np.float64)
        d = self.dim = self.home.shape[-1]
        self.x = np.zeros((*shape, 3 * d + 1))
        self.p = np.zeros((*shape, 3 * d + 1, 3 * d + 1))
        self.on = np.zeros(shape, dtype=bool)
        self.measured = np.zeros(shape, dtype=bool)
        self.blind_s = np.zeros(shape)
        self.cmd = np.zeros((*shape, d))
        """The last acceleration setpoint sent, NED m/s^2."""
        self.cmd_known = np.zeros(shape, dtype=bool)
        """Whether the last tick sent an acceleration setpoint."""
        self.accel = np.zeros((*shape, d))
        """The achieved acceleration as the lag model has it, NED m/s^2."""
        self.last_t_s = np.full(shape, np.nan)
        self._sigma_of: tuple[FloatArray | None, FloatArray] = (None, np.asarray(np.inf))
        """One vehicle: the covariance whose velocity_sigma was last computed, and it."""
        self._proj = home_projections(self.home) if self.home.ndim == 2 else None
        """The home bearings' projections (one set of home bearings: kept)."""

    def take(self, rows: np.ndarray) -> None:
        """Keep the vehicles ``rows`` (shape (N,) only)."""
        for name in ("x", "p", "on", "measured", "blind_s", "cmd", "cmd_known", "accel",
                     "last_t_s"):
            setattr(self, name, getattr(self, name)[rows])
        if self.sigma_rad.ndim:
            self.sigma_rad = self.sigma_rad[rows]
        if self.home.ndim == 3:
            self.home = self.home[rows]

    def reset(self, rows: np.ndarray | None = None) -> None:
        """Stop the filter and forget the commands (all vehicles, or where ``rows`` is True)."""
        sel = np.ones(self.on.shape, dtype=bool) if rows is None else np.asarray(rows)
        self.on = self.on & ~sel
        self.cmd_known = self.cmd_known & ~sel
        self.accel = np.where(sel[..., None], 0.0, self.accel)
        self.last_t_s = np.where(sel, np.nan, self.last_t_s)

    def command(self, accel_m_s2: FloatArray, sent: np.ndarray | bool) -> None:
        """The tick's setpoint: ``accel_m_s2`` (L, d) where ``sent`` (L,) an acceleration was
        sent; elsewhere none was (a stop, nothing) and the filter stops."""
        if self.x.ndim == 1 and self.one_vehicle_path:
            self._command_one(accel_m_s2, bool(sent))
            return
        sent_b = np.asarray(sent, dtype=bool)
        self.cmd = np.where(sent_b[..., None], np.asarray(accel_m_s2, dtype=np.float64), 0.0)
        self.accel = np.where(self.cmd_known[..., None], self.accel, 0.0)
        self.cmd_known = np.broadcast_to(sent_b, self.on.shape).copy()
        self.on = self.on & self.cmd_known

    def velocity(self, reported_m_s: FloatArray) -> FloatArray:
        """The filter's velocity where it runs, ``reported_m_s`` elsewhere, (L, d) NED m/s."""
        d = self.dim
        out: FloatArray = np.where(self.on[..., None], self.x[..., d:2 * d], reported_m_s)
        return out

    def arrival_velocity(self, reported_m_s: FloatArray) -> FloatArray:
        """The velocity the arrival test reads, (L, d) m/s: the filter's where it runs settled
        (:data:`SETTLED_SIGMA_M_S`), :data:`UNSETTLED_VELOCITY_M_S` where it runs unsettled,
        ``reported_m_s`` where it does not run."""
        d = self.dim
        if self.x.ndim == 1 and self.one_vehicle_path:
            return self._arrival_velocity_one(reported_m_s)
        settled = self.velocity_sigma() <= SETTLED_SIGMA_M_S
        blocked = np.zeros(d)
        blocked[0] = UNSETTLED_VELOCITY_M_S
        out: FloatArray = np.where(settled[..., None], self.x[..., d:2 * d],
                                   np.where(self.on[..., None], blocked, reported_m_s))
        return out

    def schedule_velocity(self, reported_m_s: FloatArray) -> FloatArray:
        """The velocity the gain schedule learns the ranges from, (L, d) NED m/s: the filter's
        (as of its last step) where it runs settled (:data:`SETTLED_SIGMA_M_S`); zero where it
        runs unsettled (near home, neither velocity trusted yet: the schedule holds its ranges
        on a velocity under its gate); ``reported_m_s`` where it does not run. Near home the
        autopilot's error (PX4: 0.2-0.5 m/s, correlated over seconds) passes the schedule's
        parallax gate while the vehicle is still or slow, and bearings that hardly move then
        read as ranges growing without end (paper_fig3_3d with PX4's errors: 1.6x long at
        arrival, 6x after 30 s); the filter's velocity does not carry that error."""
        d = self.dim
        settled = self.velocity_sigma() <= SETTLED_SIGMA_M_S
        out: FloatArray = np.where(settled[..., None], self.x[..., d:2 * d],
                                   np.where(self.on[..., None], 0.0, reported_m_s))
        return out

    def gain_scale(self, scale: FloatArray, rho: FloatArray, mask: np.ndarray,
                   reference_range_m: float, min_scale: float) -> FloatArray:
        """The gain schedule's scale s (L,) with the range corrected by k where the filter runs
        settled: s = clamp(k^-1 r_est / r_ref, min_scale, 1), r_est = 1 / mean rho over the
        rows of ``mask`` (companion.core.gain_schedule); ``scale`` elsewhere."""
        d = self.dim
        if self.x.ndim == 1 and self.one_vehicle_path and np.ndim(scale) == 0:
            return self._gain_scale_one(float(scale), rho, mask, reference_range_m, min_scale)
        have = mask & np.isfinite(rho)
        count = have.sum(axis=-1)
        mean = np.where(have, rho, 0.0).sum(axis=-1) / np.maximum(count, 1)
        k = self.x[..., 3 * d]
        use = (self.velocity_sigma() <= SETTLED_SIGMA_M_S) & (count > 0) & (mean > 0.0)
        r = 1.0 / np.where(use, mean * k, 1.0)
        out: FloatArray = np.where(use, np.clip(r / reference_range_m, min_scale, 1.0), scale)
        return out

    def velocity_sigma(self) -> FloatArray:
        """The filter's velocity 1-sigma along its worst direction, (L,) m/s (inf where it does
        not run)."""
        d = self.dim
        if self.x.ndim == 1 and self.one_vehicle_path:  # not where discarded, once per p
            if not self.on:
                return np.asarray(np.inf)
            if self._sigma_of[0] is self.p:
                return self._sigma_of[1]
        worst = np.linalg.eigvalsh(self.p[..., d:2 * d, d:2 * d])[..., -1]
        out: FloatArray = np.where(self.on, np.sqrt(np.maximum(worst, 0.0)), np.inf)
        if self.x.ndim == 1 and self.one_vehicle_path:
            self._sigma_of = (self.p, out)  # (self.p is replaced, never written, by this class)
        return out

    def step(self, t_s: float, u: FloatArray, mask: np.ndarray, rho: FloatArray,
             rho_var: FloatArray, reported_m_s: FloatArray) -> FloatArray:
        """Advance to ``t_s`` and fold in the bearings; the velocity to use, (L, d) m/s.

        ``u`` (L, k, d) the tracked unit bearings (mission order), ``mask`` (L, k) the tracked
        rows, ``rho``, ``rho_var`` (L, k) the inverse ranges and their variances (NaN: not
        started; the gain schedule's after its step at ``t_s``), ``reported_m_s`` (L, d) the
        autopilot's velocity (the start, and the fallback).
        """
        if self.x.ndim == 1 and self.one_vehicle_path and self.sigma_rad.ndim == 0:
            return self._step_one(t_s, u, mask, rho, rho_var, reported_m_s)
        p = self.params
        d = self.dim
        rep = np.asarray(reported_m_s, dtype=np.float64)
        dt = np.where(np.isnan(self.last_t_s), 0.0, t_s - self.last_t_s)
        self.last_t_s = np.full(self.last_t_s.shape, t_s)
        gap = (dt > MAX_STEP_S) | (dt < 0.0)
        dt = np.where(gap, 0.0, dt)
        self.on = self.on & ~gap
        # The lag model between the last command and now, its mean over the step as the input.
        alpha = 1.0 - np.exp(-dt / p.lag_s) if p.lag_s > 0.0 else np.ones_like(dt)
        new_accel = self.accel + alpha[..., None] * (self.cmd - self.accel)
        a_in = 0.5 * (self.accel + new_accel)
        self.accel = np.where(self.cmd_known[..., None], new_accel, 0.0)
        self._predict(dt, a_in)
        # The measurement.
        learnt = (mask & np.isfinite(rho) & (rho > 0.0) & np.isfinite(rho_var)
                  & (np.sqrt(np.where(np.isfinite(rho_var), np.maximum(rho_var, 0.0), 0.0))
                     <= MAX_RANGE_REL_SIGMA * np.where(np.isfinite(rho), rho, 0.0)))
        cos = np.clip(dot_last(u, self.home), -1.0, 1.0)
        angle = np.where(learnt, np.arccos(cos), 0.0).max(axis=-1)
        zone = np.where(self.on, 2.0 * p.max_angle_rad, p.max_angle_rad)
        e_m, a = displacement_from_bearings(u, self.home, learnt, rho)
        sigma = self.sigma_rad
        min_info = np.linalg.eigvalsh(a)[..., 0] / (sigma * sigma)
        sig2 = (MEASUREMENT_INFLATION * sigma) ** 2
        measured = ((count_last(learnt) >= p.min_landmarks) & (angle <= zone)
                    & (min_info >= 1.0 / (MAX_DISPLACEMENT_SIGMA_M ** 2)))
        r_cov = sig2[..., None, None] * np.linalg.inv(a + (1e-9 * np.trace(a, axis1=-2, axis2=-1)
                                          + 1e-12)[..., None, None] * np.eye(d))
        start = measured & ~self.on & self.cmd_known
        if np.any(start):
            x0 = np.concatenate([e_m, rep, np.zeros_like(rep), np.ones((*rep.shape[:-1], 1))],
                                axis=-1)
            p0 = np.zeros(self.p.shape)
            p0[..., :d, :d] = r_cov
            p0[..., d:2 * d, d:2 * d] = INITIAL_VELOCITY_SIGMA ** 2 * np.eye(d)
            p0[..., 2 * d:3 * d, 2 * d:3 * d] = INITIAL_BIAS_SIGMA ** 2 * np.eye(d)
            p0[..., 3 * d, 3 * d] = INITIAL_SCALE_SIGMA ** 2
            self.x = np.where(start[..., None], x0, self.x)
            self.p = np.where(start[..., None, None], p0, self.p)
        update = measured & self.on
        if np.any(update):
            # z = k e: the range estimates' scale error k is a state (EKF, H = [k I, 0, 0, e]).
            k = self.x[..., 3 * d]
            h = np.zeros((*self.x.shape[:-1], d, 3 * d + 1))
            h[..., :, :d] = k[..., None, None] * np.eye(d)
            h[..., :, 3 * d] = self.x[..., :d]
            ph = self.p @ np.swapaxes(h, -1, -2)  # P H^T
            s = h @ ph + r_cov
            gain = np.swapaxes(np.linalg.solve(s, np.swapaxes(ph, -1, -2)), -1, -2)
            innov = e_m - k[..., None] * self.x[..., :d]
            x = self.x + (gain @ innov[..., None])[..., 0]
            x[..., 3 * d] = np.clip(x[..., 3 * d], MIN_SCALE, 1.0 / MIN_SCALE)
            pp = self.p - gain @ h @ self.p
            pp = 0.5 * (pp + np.swapaxes(pp, -1, -2))
            self.x = np.where(update[..., None], x, self.x)
            self.p = np.where(update[..., None, None], pp, self.p)
        self.blind_s = np.where(measured, 0.0, self.blind_s + dt)
        self.on = (self.on & (self.blind_s <= MAX_BLIND_S)) | start
        self.measured = measured
        return self.velocity(rep)

    def _predict(self, dt: FloatArray, a_in: FloatArray) -> None:
        """The state and covariance advanced by ``dt`` (L,) under the input ``a_in`` (L, d)."""
        d = self.dim
        eye = np.eye(d)
        flat = np.atleast_1d(dt).ravel()
        steps, which = np.unique(flat, return_inverse=True)  # one step for all, or a few
        fs, gs, qs = [], [], []
        for t in steps.tolist():
            f1, g1 = transition(t, self.params.drag_per_s)
            fs.append(np.kron(f1, eye))
            gs.append(np.kron(g1[:, None], eye))  # (3 d, d)
            qs.append(np.kron(process_noise(t), eye))
        shape = np.shape(dt)
        n = 3 * d + 1
        f = np.zeros((len(fs), n, n))
        f[:, :3 * d, :3 * d] = np.array(fs)
        f[:, 3 * d, 3 * d] = 1.0
        g = np.zeros((len(gs), n, d))
        g[:, :3 * d] = np.array(gs)
        q = np.zeros((len(qs), n, n))
        q[:, :3 * d, :3 * d] = np.array(qs)
        q[:, 3 * d, 3 * d] = SCALE_WALK ** 2 * steps
        f = f[which].reshape(*shape, n, n)
        g = g[which].reshape(*shape, n, d)
        q = q[which].reshape(*shape, n, n)
        x = (f @ self.x[..., None])[..., 0] + (g @ a_in[..., None])[..., 0]
        pp = f @ self.p @ np.swapaxes(f, -1, -2) + q
        self.x = np.where(self.on[..., None], x, self.x)
        self.p = np.where(self.on[..., None, None], pp, self.p)

    # One vehicle (shape ()): the batched code's results, bitwise, at a fraction of its calls
    # (companion.core.inertial_velocity_one).

    def _step_one(self, t_s: float, u: FloatArray, mask: np.ndarray, rho: FloatArray,
                  rho_var: FloatArray, reported_m_s: FloatArray) -> FloatArray:
        """:meth:`step` for one vehicle, as the batched code computes it."""
        p = self.params
        d = self.dim
        rep = np.asarray(reported_m_s, dtype=np.float64)
        last = float(self.last_t_s)
        dt = 0.0 if math.isnan(last) else float(t_s - self.last_t_s)
        self.last_t_s = np.asarray(t_s, dtype=np.float64)
        gap = dt > MAX_STEP_S or dt < 0.0
        if gap:
            dt = 0.0
        on = bool(self.on) and not gap
        alpha = 1.0 - float(np.exp(-dt / p.lag_s)) if p.lag_s > 0.0 else 1.0
        accel, cmd = self.accel.tolist(), self.cmd.tolist()
        new_accel = [a + alpha * (c - a) for a, c in zip(accel, cmd, strict=True)]
        a_in = np.array([0.5 * (a + b) for a, b in zip(accel, new_accel, strict=True)])
        self.accel = np.array(new_accel) if bool(self.cmd_known) else np.zeros(d)
        if on:  # the prediction (skipped where the filter does not run: its result is dropped)
            f1, g1 = transition(dt, p.drag_per_s)
            f, g, q = one.predict_matrices_fast(f1, g1, process_noise(dt), SCALE_WALK ** 2 * dt,
                                                d)
            self.x = (f @ self.x[..., None])[..., 0] + (g @ a_in[..., None])[..., 0]
            self.p = f @ self.p @ np.swapaxes(f, -1, -2) + q
        # The measurement.
        learnt_l = one.learnt_rows(mask.tolist(), rho.tolist(), rho_var.tolist(),
                                   MAX_RANGE_REL_SIGMA)
        learnt = np.array(learnt_l, dtype=bool)
        measured = sum(learnt_l) >= p.min_landmarks
        if measured:
            zone = 2.0 * p.max_angle_rad if on else p.max_angle_rad
            # the batched max(0, learnt angles) <= zone (a NaN angle fails, as its max is NaN)
            cos = one.clipped_cosines(u, self.home, learnt_l)
            measured = zone >= 0.0 and all(a <= zone for a in np.arccos(cos).tolist())
        if measured:
            e_m, a = displacement_from_bearings(u, self.home, learnt, rho, proj=self._proj)
            sigma = self.sigma_rad
            min_info = np.linalg.eigvalsh(a)[..., 0] / (sigma * sigma)
            measured = bool(min_info >= 1.0 / (MAX_DISPLACEMENT_SIGMA_M ** 2))
        start = measured and not on and bool(self.cmd_known)
        if measured:
            sig2 = (MEASUREMENT_INFLATION * sigma) ** 2
            r_cov = sig2[..., None, None] * np.linalg.inv(
                a + (1e-9 * np.trace(a, axis1=-2, axis2=-1) + 1e-12)[..., None, None]
                * one.eye(d))
        if start:
            self.x = np.concatenate([e_m, rep, np.zeros_like(rep), np.ones(1)], axis=-1)
            p0 = np.zeros(self.p.shape)
            p0[:d, :d] = r_cov
            p0[d:2 * d, d:2 * d] = INITIAL_VELOCITY_SIGMA ** 2 * np.eye(d)
            p0[2 * d:3 * d, 2 * d:3 * d] = INITIAL_BIAS_SIGMA ** 2 * np.eye(d)
            p0[3 * d, 3 * d] = INITIAL_SCALE_SIGMA ** 2
            self.p = p0
        if measured and on:
            # z = k e (EKF, H = [k I, 0, 0, e]), the batched update's calls on one vehicle.
            k = self.x[..., 3 * d]
            h = np.zeros((d, 3 * d + 1))
            if k > 0.0:  # k I: k on the diagonal, k * 0.0 = +0.0 off it
                h[one.diagonal(d)] = k
            else:
                h[:, :d] = k[..., None, None] * np.eye(d)
            h[:, 3 * d] = self.x[..., :d]
            ph = self.p @ np.swapaxes(h, -1, -2)  # P H^T
            s = h @ ph + r_cov
            gain = np.swapaxes(np.linalg.solve(s, np.swapaxes(ph, -1, -2)), -1, -2)
            innov = e_m - k[..., None] * self.x[..., :d]
            x = self.x + (gain @ innov[..., None])[..., 0]
            x[3 * d] = min(max(float(x[3 * d]), MIN_SCALE), 1.0 / MIN_SCALE)  # np.clip's
            pp = self.p - gain @ h @ self.p
            self.x, self.p = x, 0.5 * (pp + np.swapaxes(pp, -1, -2))
        blind = 0.0 if measured else float(self.blind_s) + dt
        self.blind_s = np.asarray(blind)
        self.on = np.asarray((on and blind <= MAX_BLIND_S) or start)
        self.measured = np.asarray(measured)
        return (self.x[d:2 * d] if self.on else rep).copy()

    def _command_one(self, accel_m_s2: FloatArray, sent: bool) -> None:
        """:meth:`command` for one vehicle."""
        d = self.dim
        self.cmd = np.array(accel_m_s2, dtype=np.float64) if sent else np.zeros(d)
        if not bool(self.cmd_known):
            self.accel = np.zeros(d)
        self.cmd_known = np.asarray(sent)
        self.on = np.asarray(bool(self.on) and sent)

    def _arrival_velocity_one(self, reported_m_s: FloatArray) -> FloatArray:
        """:meth:`arrival_velocity` for one vehicle."""
        d = self.dim
        if self.velocity_sigma() <= SETTLED_SIGMA_M_S:
            return self.x[d:2 * d].copy()
        if self.on:
            out = np.zeros(d)
            out[0] = UNSETTLED_VELOCITY_M_S
            return out
        return np.array(reported_m_s, dtype=np.float64)

    def _gain_scale_one(self, scale: float, rho: FloatArray, mask: np.ndarray,
                        reference_range_m: float, min_scale: float) -> FloatArray:
        """:meth:`gain_scale` for one vehicle."""
        rho_l = rho.tolist()
        have = [bool(m) and math.isfinite(r) for m, r in zip(mask.tolist(), rho_l, strict=True)]
        count, mean = one.mean_rho(have, rho_l)
        if not (count > 0 and mean > 0.0 and self.velocity_sigma() <= SETTLED_SIGMA_M_S):
            return np.asarray(scale)
        r = 1.0 / (mean * float(self.x[3 * self.dim]))
        return np.asarray(min(max(r / reference_range_m, min_scale), 1.0))

    def state(self) -> str:
        """One vehicle's (shape ()) source for the status: ``bearings_inertial`` while the filter
        runs, else ``reported`` with why."""
        if bool(self.on):
            return "bearings_inertial"
        if not bool(self.cmd_known):
            return "reported (no acceleration setpoint sent)"
        return "reported (bearings not measured: ranges not learnt or away from home)"


class TrackedInertial:
    """One vehicle's estimate on the tracker's output (``homing fly``, the scalar engine).

    The range estimates are ``schedule``'s (the gain schedule, stepped by the caller before
    :meth:`step`), or, without one, an own :class:`RangeGainSchedule` in ``range`` mode on
    ``schedule_params`` (stepped here; its scale is not used), as
    :class:`companion.core.velocity_correction.TrackedCorrection` does.
    """

    def __init__(self, params: InertialParams, landmark_ids: tuple[str, ...],
                 home_bearings: FloatArray, schedule: RangeGainSchedule | None,
                 schedule_params: GainScheduleParams, sigma_rad: float | None = None) -> None:
        self.filter = InertialVelocity(params, home_bearings,
                                       sigma_rad=None if sigma_rad is None else np.asarray(sigma_rad))
        self._own = schedule is None
        self.ranges = (schedule if schedule is not None else
                       RangeGainSchedule(replace(schedule_params, mode="range"), landmark_ids,
                                         self.filter.dim))
        self._index = {lid: n for n, lid in enumerate(landmark_ids)}
        self._schedule = schedule_params
        self._last_rows: tuple[TrackedBearings | None, FloatArray, np.ndarray] = (
            None, np.zeros((0, self.filter.dim)), np.zeros(0, dtype=bool))

    def gain_scale(self, scale: float, tracked: TrackedBearings) -> float:
        """The gain schedule's ``scale`` with its range corrected by the filter's k
        (:meth:`InertialVelocity.gain_scale`), after this tick's :meth:`step`."""
        _, mask = self._rows(tracked)
        p = self._schedule
        return float(self.filter.gain_scale(np.asarray(scale), self.ranges.rho, mask,
                                            p.reference_range_m, p.min_scale))

    def step(self, tracked: TrackedBearings, velocity_m_s: FloatArray) -> FloatArray:
        """The velocity to use after this tick, (d,) NED m/s (``velocity_m_s``: the reported
        velocity, the fallback)."""
        if self._own:
            self.ranges.step_tracked(tracked, velocity_m_s)
        u, mask = self._rows(tracked)
        return self.filter.step(tracked.stamp_s, u, mask, self.ranges.rho, self.ranges.var,
                                velocity_m_s)

    def schedule_velocity(self, reported_m_s: FloatArray) -> FloatArray:
        """:meth:`InertialVelocity.schedule_velocity` (before this tick's :meth:`step`)."""
        return self.filter.schedule_velocity(reported_m_s)

    def _rows(self, tracked: TrackedBearings) -> tuple[FloatArray, np.ndarray]:
        """The bearings (k, d) and the mask (k,) of ``tracked`` in mission order
        (:func:`companion.core.safety.mission_rows`), laid out once per tracker output."""
        if self._last_rows[0] is not tracked:
            u, _, _, _, mask = mission_rows(tracked, self._index, self.filter.dim)
            self._last_rows = (tracked, u, mask)
        return self._last_rows[1], self._last_rows[2]

    def arrival_velocity(self, reported_m_s: FloatArray) -> FloatArray:
        """:meth:`InertialVelocity.arrival_velocity` after this tick's :meth:`step`."""
        return self.filter.arrival_velocity(reported_m_s)

    def command(self, accel_m_s2: FloatArray | None) -> None:
        """The tick's acceleration setpoint, or None (none sent)."""
        self.filter.command(np.zeros(self.filter.dim) if accel_m_s2 is None else accel_m_s2,
                            accel_m_s2 is not None)

    def reset(self) -> None:
        self.filter.reset()
