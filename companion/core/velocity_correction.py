"""The reported velocity's error, estimated from the bearings (mission
``control.velocity_correction: bearings``).

**Why.** With velocity setpoints (PX4's default, ``mavlink.setpoint: velocity``) the
autopilot's velocity loop drives its *estimate* to the companion's reference v_ref, so the
vehicle truly moves at w = v_ref - n, n the estimate's error (PX4 SITL hovering: a spread of
0.13-0.37 m/s per axis, correlated over seconds, a bias near 0.08 m/s). Only the loop through
the bearings takes n out, below its bandwidth: near home the vehicle wanders at 0.1-0.3 m/s
and the arrival test catches some of it moving.

**The estimate, bearing-only.** A landmark's bearing u_j moves with the true velocity:
u_j' = -rho_j P_j w, P_j = I - u_j u_j^T, rho_j = 1 / range_j. The reported velocity is
v = w + n, so each tracked landmark gives

    rho_j P_j v_j + P_j u_j' = rho_j P_j n_j

with v_j the reported velocity delayed as the tracker's rate is
(:func:`companion.core.safety.lag_update_batch`). The weighted least squares over the
tracked landmarks (weights 1 / sigma_j^2, sigma_j the tracker's rate sigma) gives the
instantaneous n_b; its information matrix A = sum_j (rho_j / sigma_j)^2 P_j says how well
each direction is seen. The inverse ranges are the gain schedule's
(:class:`companion.core.gain_schedule.RangeGainSchedule`), learnt from parallax during the
fast approach and held near home; the inputs are bearings, their rates and the reported
velocity, never a position. Near home w is small, so an error in rho scales a small
velocity: it barely moves n_b.

**The filter.** n_hat follows n_b through a first-order low-pass of time constant
``time_constant_s`` (the tracker's rates are noisy tick to tick; n is correlated over
seconds), its norm clamped at ``max_correction_m_s``. A tick learns only when it is well
posed: at least ``min_landmarks`` tracked landmarks whose range estimate is learnt (relative
1-sigma at most :data:`MAX_RANGE_REL_SIGMA`) and every direction of n seen with a 1-sigma at
most ``max_sigma_m_s`` (the smallest eigenvalue of A at least 1 / max_sigma^2). A tick that
is not well posed decays n_hat toward 0 with the same time constant: no stale correction
outlives the evidence. :meth:`VelocityCorrection.reset` forgets it (the vehicle left HOMING).

**What flies it.** In velocity-setpoint mode the companion sends v_ref + n_hat, so the
autopilot's estimate goes to v_ref + n_hat and the vehicle to v_ref - (n - n_hat); in
acceleration mode the law damps on v - n_hat. The bearings' own loop is unchanged.

Everything broadcasts over a leading shape L of vehicles, as the gain schedule does:
``homing fly`` and the scalar lockstep engine run one (shape ()), the batched engine N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal, Protocol

import numpy as np

from companion.core.batchops import count_last, dot_last, norm_last
from companion.core.gain_schedule import GainScheduleParams, RangeGainSchedule
from companion.core.safety import mission_rows
from companion.core.types import FloatArray, TrackedBearings

CorrectionMode = Literal["none", "bearings"]

MAX_RANGE_REL_SIGMA = 0.5
"""A landmark's inverse-range estimate counts as learnt when its 1-sigma is at most this
fraction of it (it starts at 1: the reference range, nothing learnt)."""

MAX_STEP_S = 0.2
"""A gap between ticks longer than this counts as this long in the low-pass."""


@dataclass(frozen=True, slots=True)
class VelocityCorrectionParams:
    """The correction's settings (mission ``control.velocity_correction*``).

    Attributes
    ----------
    mode : CorrectionMode
        ``none`` (off) or ``bearings`` (module docstring).
    time_constant_s : float
        Of the low-pass on the instantaneous estimate, s.
    max_correction_m_s : float
        The clamp on |n_hat|, m/s.
    max_sigma_m_s : float
        A tick learns only while every direction of n is seen this well (1 sigma), m/s.
    min_landmarks : int
        A tick learns only with this many tracked landmarks with a learnt range.
    """

    mode: CorrectionMode = "none"
    time_constant_s: float = 1.0
    max_correction_m_s: float = 0.5
    max_sigma_m_s: float = 1.0
    min_landmarks: int = 2

    @property
    def enabled(self) -> bool:
        return self.mode != "none"


def bearing_velocity_error(u: FloatArray, rates: FloatArray, rate_sigma: FloatArray,
                           mask: np.ndarray, rho: FloatArray, lagged_m_s: FloatArray
                           ) -> tuple[FloatArray, FloatArray]:
    """The instantaneous least-squares estimate of the reported velocity's error (module
    docstring) and its information matrix.

    Parameters
    ----------
    u, rates
        (..., k, d) unit bearings (NED) and the tracker's bearing rates (1/s).
    rate_sigma
        (..., k) the rates' 1-sigma (1/s); rows with an infinite or zero sigma are left out.
    mask
        (..., k) the rows to use (tracked, range learnt).
    rho
        (..., k) inverse ranges, 1/m.
    lagged_m_s
        (..., k, d) the reported velocity as each row's tracker rate sees it (delayed by
        its lag), NED m/s.

    Returns
    -------
    (n_b (..., d) m/s, A (..., d, d) in (s/m)^2)
        n_b solves (A + r I) n_b = b with r = 1e-9 trace(A) + 1e-12 (a ridge that only keeps
        a singular A solvable; the caller gates on A's smallest eigenvalue).
    """
    d = u.shape[-1]
    ok = mask & np.isfinite(rate_sigma) & (rate_sigma > 0.0) & np.isfinite(rho)
    sig = np.where(ok, rate_sigma, 1.0)
    weight = np.where(ok, 1.0 / (sig * sig), 0.0)  # (..., k)
    r = np.where(ok, rho, 0.0)
    pv = lagged_m_s - dot_last(u, lagged_m_s)[..., None] * u  # P_j v_j
    pr = rates - dot_last(u, rates)[..., None] * u  # P_j u_j'
    resid = r[..., None] * pv + pr  # rho_j P_j n_j, 1/s
    proj = np.eye(d) - u[..., :, None] * u[..., None, :]  # (..., k, d, d)
    a = np.sum((weight * r * r)[..., None, None] * proj, axis=-3)
    b = np.sum((weight * r)[..., None] * resid, axis=-2)
    ridge = 1e-9 * np.trace(a, axis1=-2, axis2=-1) + 1e-12
    n_b: FloatArray = np.linalg.solve(a + ridge[..., None, None] * np.eye(d), b[..., None])[..., 0]
    return n_b, a


class VelocityCorrection:
    """The low-passed estimate n_hat of the reported velocity's error for L vehicles.

    Parameters
    ----------
    params
        The settings.
    dim
        Bearing dimension, 2 or 3.
    shape
        The leading shape L: () one vehicle, (N,) the batched engine (:meth:`take`).
    """

    def __init__(self, params: VelocityCorrectionParams, dim: int,
                 shape: tuple[int, ...] = ()) -> None:
        self.params = params
        self.dim = dim
        self.n_hat = np.zeros((*shape, dim))
        """The estimate of the reported velocity's error, (L, d), NED m/s."""
        self.last_t_s = np.full(shape, np.nan)
        self.learning = np.zeros(shape, dtype=bool)
        """Whether the last step was well posed (learnt), (L,)."""

    def take(self, rows: np.ndarray) -> None:
        """Keep the vehicles ``rows`` (shape (N,) only)."""
        self.n_hat = self.n_hat[rows]
        self.last_t_s = self.last_t_s[rows]
        self.learning = self.learning[rows]

    def reset(self, rows: np.ndarray | None = None) -> None:
        """Forget the estimate (all vehicles, or where ``rows`` (L,) bool is True)."""
        if rows is None:
            self.n_hat = np.zeros_like(self.n_hat)
            self.last_t_s = np.full(self.last_t_s.shape, np.nan)
            self.learning = np.zeros_like(self.learning)
            return
        self.n_hat = np.where(rows[..., None], 0.0, self.n_hat)
        self.last_t_s = np.where(rows, np.nan, self.last_t_s)
        self.learning = np.where(rows, False, self.learning)

    def step(self, t_s: float, u: FloatArray, rates: FloatArray, rate_sigma: FloatArray,
             mask: np.ndarray, rho: FloatArray, rho_var: FloatArray,
             lagged_m_s: FloatArray) -> FloatArray:
        """Advance n_hat to ``t_s``; the new n_hat, (L, d) m/s.

        ``u``, ``rates``, ``rate_sigma``, ``mask`` as :func:`bearing_velocity_error` (mask:
        the tracked rows); ``rho``, ``rho_var`` (L, k) the inverse ranges and their
        variances (NaN: not started), ``lagged_m_s`` (L, k, d) the lagged reported
        velocities (both the gain schedule's state after its step at ``t_s``).
        """
        p = self.params
        learnt = (mask & np.isfinite(rho) & (rho > 0.0) & np.isfinite(rho_var)
                  & (np.sqrt(np.where(np.isfinite(rho_var), np.maximum(rho_var, 0.0), 0.0))
                     <= MAX_RANGE_REL_SIGMA * np.where(np.isfinite(rho), rho, 0.0))
                  & np.isfinite(rate_sigma))
        n_b, a = bearing_velocity_error(u, rates, rate_sigma, learnt, rho, lagged_m_s)
        min_info = np.linalg.eigvalsh(a)[..., 0]
        posed = ((count_last(learnt) >= p.min_landmarks)
                 & (min_info >= 1.0 / (p.max_sigma_m_s * p.max_sigma_m_s)))
        dt = np.where(np.isnan(self.last_t_s), 0.0,
                      np.minimum(np.maximum(t_s - self.last_t_s, 0.0), MAX_STEP_S))
        self.last_t_s = np.full(self.last_t_s.shape, t_s)
        alpha = (1.0 - np.exp(-dt / p.time_constant_s))[..., None]
        target = np.where(posed[..., None], n_b, 0.0)
        n_hat = self.n_hat + alpha * (target - self.n_hat)
        norm = norm_last(n_hat)
        cap = p.max_correction_m_s
        over = norm > cap
        self.n_hat = np.where(over[..., None], n_hat * (cap / np.where(over, norm, 1.0))[..., None],
                              n_hat)
        self.learning = posed
        return self.n_hat

    def correction_m_s(self) -> float:
        """|n_hat| of one vehicle (shape ()), m/s, for the status."""
        return math.sqrt(float(self.n_hat @ self.n_hat))


class RangeSource(Protocol):
    """What the correction reads from the gain schedule after its step (its state arrays)."""

    rho: FloatArray
    var: FloatArray
    lagged: FloatArray


def correction_step(correction: VelocityCorrection, ranges: RangeSource, t_s: float,
                    u: FloatArray, rates: FloatArray, rate_sigma: FloatArray,
                    mask: np.ndarray) -> FloatArray:
    """:meth:`VelocityCorrection.step` on the range estimates of ``ranges`` (a
    :class:`companion.core.gain_schedule.RangeGainSchedule` stepped at ``t_s``)."""
    return correction.step(t_s, u, rates, rate_sigma, mask, ranges.rho, ranges.var,
                           ranges.lagged)


def correction_step_tracked(correction: VelocityCorrection, ranges: RangeSource,
                            tracked: TrackedBearings, index: dict[str, int]) -> FloatArray:
    """One vehicle's :func:`correction_step` on the tracker's output (``index``: landmark id ->
    mission row, as the schedule's)."""
    u, rates, sigma, _, mask = mission_rows(tracked, index, correction.dim)
    return correction_step(correction, ranges, tracked.stamp_s, u, rates, sigma, mask)


class TrackedCorrection:
    """One vehicle's correction on the tracker's output (``homing fly``, the scalar engine).

    The range estimates are ``schedule``'s (the gain schedule, stepped by the caller before
    :meth:`step`), or, without one, an own :class:`RangeGainSchedule` in ``range`` mode on
    ``schedule_params`` (stepped here; its scale is not used).
    """

    def __init__(self, params: VelocityCorrectionParams, landmark_ids: tuple[str, ...],
                 dim: int, schedule: RangeGainSchedule | None,
                 schedule_params: GainScheduleParams) -> None:
        self.correction = VelocityCorrection(params, dim)
        self._own = schedule is None
        self.ranges = (schedule if schedule is not None else
                       RangeGainSchedule(replace(schedule_params, mode="range"), landmark_ids,
                                         dim))
        self._index = {lid: n for n, lid in enumerate(landmark_ids)}

    def step(self, tracked: TrackedBearings, velocity_m_s: FloatArray) -> FloatArray:
        """n_hat after this tick, (d,) NED m/s (``velocity_m_s``: the reported velocity)."""
        if self._own:
            self.ranges.step_tracked(tracked, velocity_m_s)
        return correction_step_tracked(self.correction, self.ranges, tracked, self._index)

    def reset(self) -> None:
        """Forget n_hat (the range estimates stay: they follow the motion)."""
        self.correction.reset()
