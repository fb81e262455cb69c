"""The FOV safety filter (issue 13): a control barrier function on the commanded acceleration.

The homing law (the navigation field of docs/interfaces.md and the damped double
integrator) knows the camera only through the field's FOV guard, which bounds pairwise
angles, not the gimbal's cone, and knows nothing of momentum. This module is a separate
stage between the law's acceleration a_nom and the setpoint: it returns the acceleration
nearest to a_nom (least squares) that keeps every tracked landmark inside the camera cone
with a margin, within the norm limit ``max_accel``. Bearing-only, like the law: its inputs
are the tracked bearings u_i, their rates u_i' (the tracker's constant-rate state), the
vehicle's reported velocity w and the limits; never a position.

**The constraint.** The gimbal aims the camera at the mean bearing v = s / |s|,
s = sum_i u_i (:func:`companion.core.control.gimbal_axis`), so landmark i is in view while
angle(u_i, v) <= fov / 2. With alpha = fov / 2 - margin,

    h_i = (u_i . v - cos alpha) / sin alpha                       (``constraint: cone``)

which is alpha - angle(u_i, v) to first order at the edge (radians). Every landmark inside
one cone around v is the camera's constraint: pairwise angles below fov do not put three
bearings inside one cone of apex fov (:mod:`sim.lockstep.scenarios`). The paper's model,
eq. (FOV), is the pairwise option: h_ij = (u_i . u_j - cos phi_m) / sin phi_m with
phi_m = fov - margin, one constraint per pair (``constraint: pairwise``).

**Derivatives, bearing-only.** With range r_i, rho_i = 1 / r_i, P_i = I - u_i u_i^T, and
x'' = a (the autopilot tracks the acceleration setpoint):

    u_i'  = -rho_i P_i w                                   (measured: the tracker's rate)
    u_i'' = -rho_i P_i a + 2 rho_i (u_i . w) u_i' - u_i |u_i'|^2

(differentiate u_i' using r_i' = -u_i . w; the last term keeps u_i unit). For the cone,
v' = P_v s' / |s| and

    h_i'  = (u_i' . v + u_i . v') / sin alpha                          (measured)
    h_i'' = (v . u_i'' + q_i . s'' + 2 u_i' . v' - 2 (u_i . v')(v . s') / |s|
             - (u_i . v) |v'|^2) / sin alpha,     q_i = P_v u_i / |s|

so h_i'' = D_i + B_i . a with B_i = -(rho_i P_i v + sum_j rho_j P_j q_i) / sin alpha and D_i
the rest. The first derivative needs no range; the second needs rho_j twice: in the
control gain B (how much a turns the bearings) and in the looming term
2 rho_j (u_j . w) u_j' (approaching a landmark spreads the bearings ever faster).

**The tracker's lag.** The tracker's constant-rate filter reports, while a bearing
accelerates, the rate of some time ago: measured in lockstep (four_10m, braking at
3 m/s^2 2-9 m from the landmarks, 0.5 deg tracker noise) the rate matched the true rate
0.24 s earlier, and the error of the bearing itself reached 0.3-0.4 deg. Seen through the
same filter, the vehicle's velocity w becomes a lagged w_f: per landmark a copy of the
tracker's alpha-beta dynamics, e' = w - w_f - k1 e, w_f' = k2 e, with k1 = 2 / L,
k2 = 2 / L^2 (critically-damped-like, the continuous-time Kalman gains sqrt(2) omega and
omega^2 with the filter's lag L = sqrt(2) / omega, which the tracker reports per landmark:
``TrackedBearings.rate_lag_s``, A / B of its covariance). Then the tracker's rate is about
-rho P w_f and its bearing about the bearing at x - e, so the filter uses

    u_j' = rate_j - rho_j P_j (w - w_f,j),     u_j = unit(bearing_j - rho_j P_j e_j)

(the rate now, and the bearing now, to first order in the correction). While the velocity
is steady the correction vanishes: the rate is the tracker's, measured, range-free.

**1 / range from motion parallax.** u_j' = -rho_j P_j w: the bearing rate is the velocity
across the bearing times 1 / range. Per landmark a scalar Kalman filter on rho_j
(inverse depth, as in monocular SLAM) uses it every control tick:

- predict: rho' = rho^2 (u . w) (from r' = -u . w), variance through the Jacobian
  1 + 2 rho (u . w) dt, plus process noise;
- update: the tracker's rate against -rho_j P_j w_f,j (the velocity it corresponds to,
  above): H = -P_j w_f,j, noise sigma_rate^2 + rho^2 sigma_w^2 per axis (sigma_rate: the
  tracker's rate sigma; sigma_w: ``velocity_error_m_s``, the reported velocity's bias and
  noise, which enter the model through P_j w); information |P_j w_f|^2 / noise per tick;
- rho clipped to [1 / max_range_m, 1 / min_range_m]; a new track starts at
  rho0 = 1 / ``initial_range_m`` with variance rho0^2 (a 1-sigma of rho0 itself: as
  uncertain as the guess).

When the vehicle is still there is no parallax (P_j w = 0): the update adds no
information, and rho keeps its last value, which is still right, because a still vehicle
does not change the ranges either. Moving straight at landmark j gives no parallax for j;
the prediction then carries rho_j along (it grows as 1 / (r0 - |w| t)). Under bearing noise
the tracker's rate sigma weights the update, so a slow vehicle (|P_j w| comparable with
sigma_rate r) learns slowly; a velocity bias b gives a relative error of about
|b| / |P_j w| at speed, and at rest (w = b, true velocity 0, u' = 0) the rho^2 sigma_w^2 noise
term keeps the bias from driving rho to zero. What a wrong rho costs: in the constraint
below, a range estimated too short makes the filter believe in too much authority (it
brakes late); too long, too little (it brakes early); the braking budget
``brake_share`` < 1 is the margin against the first.

**The barrier: reaction time plus braking distance.** The constraint has relative degree
two and a bounded input, so a plain exponential CBF (h'' + k1 h' + k0 h >= 0) is either
slow or asks for more than max_accel when the vehicle starts fast toward the edge. Here,
as the adaptive-cruise-control barrier of Ames, Grizzle and Tabuada (CDC 2014: headway
minus reaction distance minus braking distance), per constraint c

    hb_c = h_c + tau h_c' - m_c^2 / (2 beta_c),     m_c = max(0, -h_c'),
    beta_c = brake_share * max_accel * |B_c|

(tau ``reaction_time_s``; beta the deceleration of h that a share of the acceleration
budget can give). hb_c >= 0 says: the vehicle can still stop h_c before it reaches 0 after
reacting for tau; with beta -> infinity it is the first stage h + tau h' of an exponential
CBF. hb_c >= 0 implies h_c' >= -h_c / tau, so h_c stays >= 0 (h(t) >= h(0) exp(-t / tau)).
hb_c is C^1 in h_c' and its derivative in a is (tau + m_c / beta_c) B_c, never zero: the
filter always has authority (tau > 0), the classic zero-gradient problem of a braking
barrier at h' = 0 does not arise.

The constraints are composed into one by a soft minimum (Lindemann and Dimarogonas, IEEE
L-CSS 2019; Molnar and Ames, L-CSS 2023): H = -(1/kappa) log sum_c exp(-kappa hb_c) <=
min_c hb_c, so H >= 0 implies every hb_c >= 0 (conservative by at most log(n) / kappa, kappa
= 1 / ``smoothing_deg``). Its derivative is sum_c lambda_c hb_c' (lambda the soft-min
weights), affine in a, and the CBF condition H' + gamma H >= 0 (gamma ``gain_per_s``) is one
linear inequality g . a >= b (gamma ``gain_per_s`` where H >= 0; where H < 0, a start the
barrier already calls unsafe, ``recovery_gain_per_s``, large, so that the filter spends what
it has on getting back) with

    g = sum_c lambda_c (tau + m_c / beta_c) B_c,
    b = -gamma H - sum_c lambda_c (h_c' + (tau + m_c / beta_c) D_c).

(beta_c is held constant in the derivative: approaching, beta grows with rho, so this
under-credits the braking; receding it over-credits it where nothing is at stake.)

**The QP, in closed form.** min |a - a_nom|^2 subject to g . a >= b and |a| <= A
(A = ``max_accel``, |a_nom| <= A): one half-space and one ball in d <= 3 dimensions, so the
active set is one of four and each has a closed form (proof in :func:`project`). No
solver library: OSQP, Clarabel or quadprog would each be a call per episode and control
tick (the batched engine runs thousands of episodes per tick, one numpy call here), an
iterative method with a tolerance where the exact answer is a formula, and a dependency
for a 4-case problem. When no acceleration within A satisfies the condition (a state
the barrier says it cannot save), the filter commands A g / |g|: the most the condition's
direction can get.

Everything broadcasts over leading batch axes (shapes (..., k, d)), like
:func:`companion.core.field.navigation_field_batch`: the scalar engine, ``homing fly`` and
the batched lockstep engine (N episodes per call) run this one implementation
(:class:`SafetyFilter`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from companion.core.batchops import (
    argmin_last,
    dot_last,
    min_last,
    norm_last,
    running_sum_last,
    sum_rows,
)
from companion.core.estimator_one import ZERO, Vec, as_arrays, tracked_rows, vec3
from companion.core.field import pair_indices
from companion.core.safety_one import safety_step_one
from companion.core.types import FloatArray, TrackedBearings

Constraint = Literal["cone", "pairwise"]

_BIG = 1e9
"""The barrier value of a constraint that does not apply (a landmark not tracked)."""

_TINY = 1e-12

MAX_STEP_S = 0.2
"""A gap between steps longer than this counts as this long in the range filter's prediction."""


@dataclass(frozen=True, slots=True)
class SafetyParams:
    """The filter's settings (mission ``safety``; see the module docstring).

    Attributes
    ----------
    enabled : bool
        Filter the law's acceleration (False: pass it through).
    margin_rad : float
        Keep every landmark this far inside the cone (or every pair this far below the FOV).
    constraint : Constraint
        ``cone`` (the camera's cone around the gimbal axis) or ``pairwise`` (the paper's).
    reaction_s : float
        tau, the barrier's reaction time, s.
    gain_per_s : float
        gamma of H' + gamma H >= 0 inside the safe set (H >= 0), 1/s.
    recovery_gain_per_s : float
        gamma outside it (H < 0, a harsh start): a state the barrier calls unsafe is left
        as fast as this asks (large: the most the budget can do), 1/s.
    brake_share : float
        Share of ``max_accel`` the braking distance assumes (0, 1].
    smoothing_rad : float
        1 / kappa of the soft minimum, radians of h.
    min_range_m, max_range_m : float
        Bounds of the range estimates, m.
    initial_range_m : float
        A new track's range estimate, m.
    velocity_error_m_s : float
        1-sigma error of the reported velocity (bias and noise) per axis, m/s.
    """

    enabled: bool = True
    margin_rad: float = math.radians(2.0)
    constraint: Constraint = "cone"
    reaction_s: float = 0.3
    gain_per_s: float = 2.0
    recovery_gain_per_s: float = 20.0
    brake_share: float = 0.5
    smoothing_rad: float = math.radians(0.5)
    min_range_m: float = 1.0
    max_range_m: float = 1000.0
    initial_range_m: float = 10.0
    velocity_error_m_s: float = 0.1


@dataclass(frozen=True, slots=True)
class SafetyBatch:
    """One evaluation of the filter over leading shape L (:func:`safety_filter_batch`).

    Attributes
    ----------
    accel_ned_m_s2 : FloatArray
        (L, d) the filtered acceleration (a_nom where the filter does not apply).
    applies : np.ndarray
        (L,) the filter was evaluated (a command, a defined axis, a constraint).
    active : np.ndarray
        (L,) it changed the command.
    infeasible : np.ndarray
        (L,) no acceleration within the limit met the condition (best effort sent).
    correction_m_s2 : FloatArray
        (L,) |a - a_nom|.
    barrier : FloatArray
        (L,) H, the composite barrier (radians of h); inf where it does not apply.
    margin_rad : FloatArray
        (L,) min_c h_c: the worst constraint's margin beyond the filter's own margin
        (radians; negative inside the margin band); inf where it does not apply.
    worst : np.ndarray
        (L,) index of the constraint with the smallest hb (a landmark, or a pair's index
        in :func:`companion.core.field.pair_indices` order); -1 where it does not apply.
    """

    accel_ned_m_s2: FloatArray
    applies: np.ndarray
    active: np.ndarray
    infeasible: np.ndarray
    correction_m_s2: FloatArray
    barrier: FloatArray
    margin_rad: FloatArray
    worst: np.ndarray


MIN_LAG_S = 0.05
MAX_LAG_S = 2.0
"""The tracker lags the observer copies are clipped to (a new track's is infinite)."""


def lag_update_batch(err_m: FloatArray, lagged_m_s: FloatArray, dt_s: FloatArray | float,
                     lag_s: FloatArray, mask: np.ndarray, velocity_m_s: FloatArray
                     ) -> tuple[FloatArray, FloatArray]:
    """One tick of the tracker-lag observers (module docstring): the new (e, w_f).

    ``err_m`` and ``lagged_m_s`` (..., k, d) the observers' states, ``lag_s`` (..., k) the
    tracker's lags, ``velocity_m_s`` (..., d). Rows not in ``mask`` restart (0, 0): a new
    track reports no rate, as if it had seen no motion; a track with no rate yet
    (infinite lag) stays there.
    """
    known = mask & np.isfinite(lag_s)
    lag = np.minimum(np.maximum(np.where(known, lag_s, 1.0), MIN_LAG_S), MAX_LAG_S)
    k1 = (2.0 / lag)[..., None]
    k2 = (2.0 / (lag * lag))[..., None]
    dt = np.minimum(np.maximum(np.asarray(dt_s, dtype=np.float64), 0.0), MAX_STEP_S)[..., None, None]
    lagged = lagged_m_s + k2 * err_m * dt
    err = err_m + (velocity_m_s[..., None, :] - lagged - k1 * err_m) * dt
    keep = known[..., None]
    return np.where(keep, err, 0.0), np.where(keep, lagged, 0.0)


def range_update_batch(
    rho: FloatArray, var: FloatArray, dt_s: FloatArray | float, u: FloatArray,
    rates: FloatArray, rate_sigma: FloatArray, mask: np.ndarray, velocity_m_s: FloatArray,
    lagged_m_s: FloatArray, rate_lag_s: FloatArray, p: SafetyParams,
) -> tuple[FloatArray, FloatArray]:
    """One tick of the inverse-range filters (module docstring): the new (rho, var).

    Parameters
    ----------
    rho, var
        (..., k) the estimates of 1 / range (1/m) and their variances; NaN: not started.
    dt_s
        (...) time since the last tick (0 at the first), s.
    u, rates, rate_sigma
        (..., k, d), (..., k, d), (..., k): tracked bearings, the tracker's rates (1/s) and
        their 1-sigma (1/s); rows not in ``mask`` are ignored.
    mask
        (..., k) the landmarks tracked now.
    velocity_m_s
        (..., d) the reported velocity, NED m/s.
    lagged_m_s
        (..., k, d) the velocity each tracker rate corresponds to (:func:`lag_update_batch`).
    rate_lag_s
        (..., k) the tracker's lags: its rates are correlated over about this long, so a
        tick's rate counts as dt / lag of an independent measurement.
    p
        Range bounds, initial range and the velocity error.
    """
    lo = 1.0 / p.max_range_m
    hi = 1.0 / p.min_range_m
    var_max = (hi - lo) ** 2
    start = mask & np.isnan(rho)
    rho0 = 1.0 / p.initial_range_m
    rho = np.where(start, rho0, rho)
    var = np.where(start, rho0 * rho0, var)
    dt = np.minimum(np.maximum(np.asarray(dt_s, dtype=np.float64), 0.0), MAX_STEP_S)[..., None]
    closing = dot_last(u, velocity_m_s[..., None, :])  # u_j . w, m/s
    # Predict (tracked rows): rho' = rho^2 (u . w); its Jacobian; process noise for the
    # velocity error in the prediction (rho^2 sigma_w) and a slow drift of the model.
    grow = 1.0 + 2.0 * rho * closing * dt
    pred = rho + rho * rho * closing * dt
    q = ((rho * rho * p.velocity_error_m_s) ** 2 + (0.05 * rho) ** 2) * dt
    live = mask & ~start
    rho = np.where(live, pred, rho)
    var = np.where(live, var * grow * grow + q, var)
    # Update on the rate: rate = -rho P w_f + noise; H = -P w_f, |H|^2 = |w_f|^2 - (u . w_f)^2.
    wf = lagged_m_s
    along = dot_last(u, wf)
    across2 = np.maximum(dot_last(wf, wf) - along * along, 0.0)
    hy = -dot_last(wf, rates)  # H . rate (the rate is tangent, so P rate = rate)
    noise = rate_sigma * rate_sigma + rho * rho * p.velocity_error_m_s**2
    noise = np.maximum(noise, _TINY)
    lag = np.where(np.isfinite(rate_lag_s), np.maximum(rate_lag_s, MIN_LAG_S), np.inf)
    # The tick's rate is dt / lag of an independent measurement (noise inflated by lag / dt),
    # in the mean's update as in the variance's: the gain var+ H^T R^-1 with that R.
    share = np.minimum(1.0, dt / lag)
    info = across2 / noise * share
    new_var = 1.0 / (1.0 / np.maximum(var, _TINY) + info)
    new_rho = rho + new_var * share * (hy - across2 * rho) / noise
    ok = mask & np.isfinite(rate_sigma)
    rho = np.where(ok, new_rho, rho)
    var = np.where(ok, new_var, var)
    rho = np.where(np.isnan(rho), rho, np.minimum(np.maximum(rho, lo), hi))
    var = np.where(np.isnan(var), var, np.minimum(var, var_max))
    return rho, var


def compensate_batch(u: FloatArray, rates: FloatArray, rate_sigma: FloatArray, mask: np.ndarray,
                     rho: FloatArray, var: FloatArray, velocity_m_s: FloatArray, err_m: FloatArray,
                     lagged_m_s: FloatArray, velocity_error_m_s: float
                     ) -> tuple[FloatArray, FloatArray]:
    """The bearings and rates now (module docstring): the bearing unit(u - rho P e); the
    rate the tracker's, corrected for its lag (rate - rho P (w - w_f)), averaged with the
    kinematic one, -rho P w, by their inverse variances (sigma_rate^2 and
    var(rho) |P w|^2 + rho^2 sigma_w^2). Rows not in ``mask`` unchanged."""
    r = np.where(mask, np.nan_to_num(rho), 0.0)[..., None]
    dv = velocity_m_s[..., None, :] - lagged_m_s
    measured = rates - r * (dv - u * dot_last(u, dv)[..., None])
    w = velocity_m_s[..., None, :]
    across = w - u * dot_last(u, w)[..., None]
    model = -r * across
    var_meas = np.where(np.isfinite(rate_sigma), rate_sigma * rate_sigma, np.inf)
    var_model = (np.nan_to_num(var) * dot_last(across, across)
                 + np.nan_to_num(rho) ** 2 * velocity_error_m_s**2)
    weight = (var_model / np.maximum(var_model + var_meas, _TINY))[..., None]
    weight = np.where(np.isfinite(var_meas)[..., None], weight, 0.0)  # no rate: the model's
    rate_now = model + weight * (measured - model)
    shifted = u - r * (err_m - u * dot_last(u, err_m)[..., None])
    n = norm_last(shifted)
    ok = mask & (n > _TINY)
    u_now = np.where(ok[..., None], shifted / np.where(ok, n, 1.0)[..., None], u)
    # Keep the rate tangent to the corrected bearing.
    rate_now = rate_now - u_now * dot_last(u_now, rate_now)[..., None]
    return u_now, np.where(mask[..., None], rate_now, rates)


def _cone_terms(u: FloatArray, rates: FloatArray, mask: np.ndarray, rho: FloatArray,
                velocity_m_s: FloatArray, cos_limit: FloatArray, sin_limit: FloatArray
                ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, np.ndarray, np.ndarray]:
    """h, h', D, B (..., k[, d]) of the cone constraints, which rows apply, where v is defined."""
    m3 = mask[..., None]
    u = np.where(m3, u, 0.0)
    ud = np.where(m3, rates, 0.0)
    r = np.where(mask, rho, 0.0)
    s = sum_rows(u)
    n = norm_last(s)
    defined = n > 1e-9
    n_safe = np.where(defined, n, 1.0)
    v = s / n_safe[..., None]
    sd = sum_rows(ud)
    vs = dot_last(v, sd)
    vd = (sd - v * vs[..., None]) / n_safe[..., None]
    v_ = v[..., None, :]
    vd_ = vd[..., None, :]
    cu = dot_last(u, v_)
    w_ = velocity_m_s[..., None, :]
    closing = dot_last(u, w_)
    ud2 = dot_last(ud, ud)
    # u_j'' = -rho_j P_j a + U0_j; U0_j = 2 rho_j (u_j . w) u_j' - u_j |u_j'|^2.
    u0 = (2.0 * r * closing)[..., None] * ud - u * ud2[..., None]
    s0 = sum_rows(u0)
    q = (u - v_ * cu[..., None]) / n_safe[..., None, None]
    sin_ = sin_limit[..., None]
    d_term = (dot_last(v_, u0) + dot_last(q, s0[..., None, :]) + 2.0 * dot_last(ud, vd_)
              - 2.0 * dot_last(u, vd_) * (vs / n_safe)[..., None] - cu * dot_last(vd, vd)[..., None])
    # B_i = -(rho_i P_i v + sum_j rho_j P_j q_i) = -(rho_i (v - u_i (u_i . v)) + R q_i - M q_i),
    # R = sum_j rho_j, M = sum_j rho_j u_j u_j^T (d x d, summed row after row: O(k), not
    # the O(k^2) of sum_j rho_j (u_j . q_i) u_j; companion.core.safety_one sums alike).
    big_r = running_sum_last(r)
    ru = r[..., None] * u
    d = u.shape[-1]
    outer = (ru[..., :, :, None] * u[..., :, None, :]).reshape(*u.shape[:-1], d * d)
    big_m = sum_rows(outer).reshape(*u.shape[:-2], d, d)  # M[a, b] = sum_j (rho_j u_ja) u_jb
    mq = dot_last(big_m[..., None, :, :], q[..., :, None, :])  # (M q_i)_a = sum_b M[a, b] q_ib
    b_term = -(r[..., None] * (v_ - u * cu[..., None]) + big_r[..., None, None] * q - mq)
    h = (cu - cos_limit[..., None]) / sin_
    hd = (dot_last(ud, v_) + dot_last(u, vd_)) / sin_
    return h, hd, d_term / sin_, b_term / sin_[..., None], mask & defined[..., None], defined


def _pair_terms(u: FloatArray, rates: FloatArray, mask: np.ndarray, rho: FloatArray,
                velocity_m_s: FloatArray, cos_limit: FloatArray, sin_limit: FloatArray
                ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, np.ndarray, np.ndarray]:
    """h, h', D, B (..., pairs[, d]) of the pairwise constraints (module docstring)."""
    k = u.shape[-2]
    i, j = pair_indices(k)
    m3 = mask[..., None]
    u = np.where(m3, u, 0.0)
    ud = np.where(m3, rates, 0.0)
    r = np.where(mask, rho, 0.0)
    closing = dot_last(u, velocity_m_s[..., None, :])
    u0 = (2.0 * r * closing)[..., None] * ud - u * dot_last(ud, ud)[..., None]
    ui, uj, udi, udj = u[..., i, :], u[..., j, :], ud[..., i, :], ud[..., j, :]
    ri, rj = r[..., i, None], r[..., j, None]
    cij = dot_last(ui, uj)
    sin_ = sin_limit[..., None]
    h = (cij - cos_limit[..., None]) / sin_
    hd = (dot_last(udi, uj) + dot_last(ui, udj)) / sin_
    d_term = (dot_last(u0[..., i, :], uj) + 2.0 * dot_last(udi, udj) + dot_last(ui, u0[..., j, :]))
    # B_ij = -(rho_i P_i u_j + rho_j P_j u_i).
    b_term = -(ri * (uj - ui * cij[..., None]) + rj * (ui - uj * cij[..., None]))
    valid = mask[..., i] & mask[..., j]
    defined = np.ones(mask.shape[:-1], dtype=bool)
    return h, hd, d_term / sin_, b_term / sin_[..., None], valid, defined


def constraint_terms(u: FloatArray, rates: FloatArray, mask: np.ndarray, rho: FloatArray,
                     velocity_m_s: FloatArray, fov_rad: FloatArray | float, p: SafetyParams
                     ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, np.ndarray,
                                np.ndarray]:
    """The constraints and their derivatives (module docstring), over leading shape L.

    Parameters
    ----------
    u, rates
        (L, k, d) bearings and their rates (1/s); rows not in ``mask`` are ignored.
    mask
        (L, k) the landmarks tracked now.
    rho
        (L, k) 1 / range, 1/m (NaN counts as 0: no authority, no looming).
    velocity_m_s
        (L, d) the vehicle's velocity, NED m/s.
    fov_rad
        The camera's full FOV angle, (L,) or scalar, rad.
    p
        ``margin_rad`` and ``constraint`` are read.

    Returns
    -------
    tuple
        h (L, c), h' (L, c) (1/s), D (L, c) and B (L, c, d) with h'' = D + B . a
        (1/s^2; a in m/s^2), where each constraint applies (L, c), where the gimbal's axis
        is defined (L,); c = k (``cone``) or the pairs of
        :func:`companion.core.field.pair_indices` (``pairwise``). h is in the units of
        the module docstring: (cos angle - cos limit) / sin limit.
    """
    fov = np.asarray(fov_rad, dtype=np.float64)
    limit = 0.5 * fov - p.margin_rad if p.constraint == "cone" else fov - p.margin_rad
    terms = _cone_terms if p.constraint == "cone" else _pair_terms
    return terms(u, rates, mask, np.nan_to_num(rho), velocity_m_s, np.cos(limit), np.sin(limit))


def project(a_nom: FloatArray, g: FloatArray, b: FloatArray, max_accel: FloatArray
            ) -> tuple[FloatArray, np.ndarray]:
    """argmin |a - a_nom|^2 subject to g . a >= b and |a| <= A, in closed form, batched.

    ``a_nom`` (..., d) with |a_nom| <= A, ``g`` (..., d), ``b`` and ``max_accel`` A (...).
    Returns (a, infeasible).

    Proof. If a_nom satisfies g . a >= b it is the answer. Otherwise the answer p lies on
    the plane g . a = b: were g . p > b, the half-space would not bind near p, so p would be
    a local, hence (convexity) the global, minimiser of |a - a_nom| over the ball alone, which
    is a_nom itself, infeasible: a contradiction. On the plane, |a - a_nom|^2 = |a - a_1|^2 +
    const with a_1 = a_nom + (b - g . a_nom) g / |g|^2 the projection onto the plane, so p is
    the point of the disk {g . a = b, |a| <= A} nearest a_1: a_1 itself if |a_1| <= A, else
    the disk's rim point c_0 + rho (a_1 - c_0) / |a_1 - c_0|, c_0 = b g / |g|^2 the disk's
    centre, rho^2 = A^2 - b^2 / |g|^2 (the nearest point of a circle to a point of its plane
    is along the radius). The disk is empty when b / |g| > A: no acceleration meets the
    condition, and A g / |g| (the maximum of g . a over the ball) is returned, flagged. g = 0
    with b > 0 is infeasible too (a_nom returned, flagged).
    """
    ga = dot_last(g, a_nom)
    gg = dot_last(g, g)
    has_g = gg > _TINY
    gg_safe = np.where(has_g, gg, 1.0)
    viol = ga < b
    a1 = a_nom + ((b - ga) / gg_safe)[..., None] * g
    a2 = max_accel * max_accel
    inside = dot_last(a1, a1) <= a2
    r2 = a2 - b * b / gg_safe
    empty = (b > 0.0) & (r2 <= 0.0)
    c0 = (b / gg_safe)[..., None] * g
    e = a1 - c0
    ne = norm_last(e)
    rim = np.where((ne > _TINY)[..., None],
                   c0 + (np.sqrt(np.maximum(r2, 0.0)) / np.where(ne > _TINY, ne, 1.0))[..., None] * e,
                   c0)
    best = (max_accel / np.sqrt(gg_safe))[..., None] * g
    out = np.where((viol & has_g & inside)[..., None], a1, a_nom)
    out = np.where((viol & has_g & ~inside & ~empty)[..., None], rim, out)
    out = np.where((viol & has_g & empty)[..., None], best, out)
    infeasible = viol & (empty | ~has_g)
    return out, infeasible


def safety_filter_batch(
    accel_nom: FloatArray, u: FloatArray, rates: FloatArray, mask: np.ndarray, rho: FloatArray,
    velocity_m_s: FloatArray, apply: np.ndarray, fov_rad: FloatArray, max_accel: FloatArray,
    p: SafetyParams,
) -> SafetyBatch:
    """The filtered acceleration over leading shape L (module docstring).

    Parameters
    ----------
    accel_nom
        (L, d) the law's acceleration, NED m/s^2, norm <= ``max_accel``.
    u, rates
        (L, k, d) tracked bearings and their rates (1/s), mission order; rows not in
        ``mask`` ignored.
    mask
        (L, k) the landmarks tracked now.
    rho
        (L, k) 1 / range estimates (:func:`range_update_batch`), 1/m.
    velocity_m_s
        (L, d) the reported velocity, NED m/s.
    apply
        (L,) where there is a command to filter.
    fov_rad, max_accel
        (L,) the camera's full FOV angle and the acceleration limit A.
    p
        The settings (common to the batch).
    """
    fov = np.asarray(fov_rad, dtype=np.float64)
    a_max = np.asarray(max_accel, dtype=np.float64)
    lead = np.shape(accel_nom)[:-1]
    n_constraints = u.shape[-2] if p.constraint == "cone" else len(pair_indices(u.shape[-2])[0])
    if n_constraints == 0:
        none = np.zeros(lead, dtype=bool)
        return SafetyBatch(np.asarray(accel_nom, dtype=np.float64), none, none, none,
                           np.zeros(lead), np.full(lead, np.inf), np.full(lead, np.inf),
                           np.full(lead, -1))
    h, hd, d_term, b_term, valid, defined = constraint_terms(u, rates, mask, rho, velocity_m_s,
                                                             fov, p)
    bn = norm_last(b_term)
    beta = np.maximum(p.brake_share * a_max[..., None] * bn, _TINY)
    m = np.maximum(-hd, 0.0)
    hb = h + p.reaction_s * hd - m * m / (2.0 * beta)
    coef = p.reaction_s + m / beta
    hb = np.where(valid, hb, _BIG)
    kappa = 1.0 / p.smoothing_rad
    hmin = min_last(hb)
    e = np.where(valid, np.exp(-kappa * (hb - hmin[..., None])), 0.0)
    z = running_sum_last(e)
    any_valid = z > 0.0
    z_safe = np.where(any_valid, z, 1.0)
    barrier = hmin - np.log(z_safe) / kappa
    lam = e / z_safe[..., None]
    g = sum_rows((lam * coef)[..., None] * b_term)
    gamma = np.where(barrier >= 0.0, p.gain_per_s, p.recovery_gain_per_s)
    b = -gamma * barrier - running_sum_last(lam * (hd + coef * d_term))
    applies = np.asarray(apply, dtype=bool) & any_valid & defined
    filtered, infeasible = project(accel_nom, g, b, a_max)
    out = np.where(applies[..., None], filtered, accel_nom)
    diff = out - accel_nom
    correction = norm_last(diff)
    h_valid = np.where(valid, h, np.inf)
    return SafetyBatch(
        accel_ned_m_s2=out, applies=applies, active=applies & (correction > 0.0),
        infeasible=applies & infeasible, correction_m_s2=np.where(applies, correction, 0.0),
        barrier=np.where(applies, barrier, np.inf),
        margin_rad=np.where(applies, min_last(h_valid), np.inf),
        worst=np.where(applies, argmin_last(hb), -1),
    )


@dataclass(frozen=True, slots=True)
class SafetyStep:
    """One filter step of one vehicle (``homing fly``, the scalar lockstep engine).

    Attributes
    ----------
    accel_ned_m_s2 : FloatArray | None
        The filtered acceleration (None when there was no command).
    active : bool
        The filter changed the command.
    infeasible : bool
        No acceleration within the limit met the condition (best effort sent).
    correction_m_s2 : float
        |filtered - nominal|, m/s^2.
    barrier_deg : float | None
        The composite barrier H in degrees of h (None where the filter did not apply).
    margin_deg : float | None
        The worst landmark's (pair's) margin beyond the filter's margin, degrees.
    worst : str | None
        The landmark (``A``) or pair (``A-B``) with the smallest barrier value.
    """

    accel_ned_m_s2: FloatArray | None
    active: bool = False
    infeasible: bool = False
    correction_m_s2: float = 0.0
    barrier_deg: float | None = None
    margin_deg: float | None = None
    worst: str | None = None


class SafetyFilter:
    """The filter with its range estimates, for a leading shape L of vehicles.

    ``shape`` () is one vehicle (``homing fly``, the scalar lockstep engine: use
    :meth:`step_tracked`); (N,) is N lockstep episodes (the batched engine: :meth:`step` on
    arrays, :meth:`take` when episodes leave). Both run :func:`range_update_batch` and
    :func:`safety_filter_batch`.

    Parameters
    ----------
    params
        The settings.
    landmark_ids
        The mission's landmarks (rows of the state, mission order).
    dim
        Bearing dimension, 2 or 3.
    fov_rad, max_accel_m_s2
        The camera's full FOV and the acceleration limit, scalars or (N,).
    shape
        The leading shape L.
    """

    def __init__(self, params: SafetyParams, landmark_ids: tuple[str, ...], dim: int,
                 fov_rad: float | FloatArray, max_accel_m_s2: float | FloatArray,
                 shape: tuple[int, ...] = ()) -> None:
        self.params = params
        self.landmark_ids = landmark_ids
        self._index = {lid: n for n, lid in enumerate(landmark_ids)}
        k = len(landmark_ids)
        self.dim = dim
        self.fov_rad = np.broadcast_to(np.asarray(fov_rad, dtype=np.float64), shape).copy()
        self.max_accel = np.broadcast_to(np.asarray(max_accel_m_s2, dtype=np.float64),
                                         shape).copy()
        self._one: tuple[float, list[float], list[float], list[Vec], list[Vec]] | None = None
        self.rho = np.full((*shape, k), np.nan)
        self.var = np.full((*shape, k), np.nan)
        self.last_t_s = np.full(shape, np.nan)
        self.lag_err = np.zeros((*shape, k, dim))
        self.lagged = np.zeros((*shape, k, dim))
        if params.constraint == "pairwise":
            i, j = pair_indices(k)
            self._names = [f"{landmark_ids[a]}-{landmark_ids[b]}" for a, b in zip(i, j, strict=True)]
        else:
            self._names = list(landmark_ids)
        self._limits: tuple[float, float, float, float] | None = None

    def take(self, rows: np.ndarray) -> None:
        """Keep the vehicles ``rows`` (shape (N,) only)."""
        for name in ("fov_rad", "max_accel", "rho", "var", "last_t_s", "lag_err", "lagged"):
            setattr(self, name, getattr(self, name)[rows])

    def step(self, t_s: float, u: FloatArray, rates: FloatArray, rate_sigma: FloatArray,
             rate_lag_s: FloatArray, mask: np.ndarray, velocity_m_s: FloatArray,
             accel_nom: FloatArray, apply: np.ndarray) -> SafetyBatch:
        """Advance the lag observers and range estimates to ``t_s`` and filter ``accel_nom``
        where ``apply``.

        Arrays of shape (L, k, d), (L, k, d), (L, k), (L, k), (L, k), (L, d), (L, d), (L,):
        the tracker's bearings, rates, rate sigmas and lags, which landmarks it tracks, the
        reported velocity, the law's acceleration and where it has one. Call every control
        tick (the estimates follow the motion between ticks even when there is no command).
        """
        dt = np.where(np.isnan(self.last_t_s), 0.0, t_s - self.last_t_s)
        self.last_t_s = np.full(self.last_t_s.shape, t_s)
        self.lag_err, self.lagged = lag_update_batch(self.lag_err, self.lagged, dt, rate_lag_s,
                                                     mask, velocity_m_s)
        self.rho, self.var = range_update_batch(self.rho, self.var, dt, u, rates, rate_sigma,
                                                mask, velocity_m_s, self.lagged, rate_lag_s,
                                                self.params)
        u_now, rates_now = compensate_batch(u, rates, rate_sigma, mask, self.rho, self.var,
                                            velocity_m_s, self.lag_err, self.lagged,
                                            self.params.velocity_error_m_s)
        return safety_filter_batch(accel_nom, u_now, rates_now, mask, self.rho, velocity_m_s,
                                   apply, self.fov_rad, self.max_accel, self.params)

    def step_tracked(self, tracked: TrackedBearings, velocity_m_s: FloatArray,
                     accel_nom: FloatArray | None) -> SafetyStep:
        """One vehicle's step (shape ()): the tracker's output in, the filtered command out.

        Landmarks not in the mission are ignored; without rates (the hold-last ablation)
        the rates count as 0 with an infinite sigma (the range estimates learn nothing).
        """
        if self.fov_rad.shape == () and self.params.constraint == "cone":
            return self._step_one(tracked, velocity_m_s, accel_nom)
        d = self.dim
        u, rates, sigma, lag, mask = mission_rows(tracked, self._index, d)
        apply = np.asarray(accel_nom is not None and self.params.enabled)
        nominal = np.zeros(d) if accel_nom is None else np.asarray(accel_nom, dtype=np.float64)
        sb = self.step(tracked.stamp_s, u, rates, sigma, lag, mask,
                       np.asarray(velocity_m_s, dtype=np.float64), nominal, apply)
        if accel_nom is None:
            return SafetyStep(None)
        if not bool(sb.applies):
            return SafetyStep(nominal)
        worst = int(sb.worst)
        return SafetyStep(
            accel_ned_m_s2=np.asarray(sb.accel_ned_m_s2, dtype=np.float64),
            active=bool(sb.active), infeasible=bool(sb.infeasible),
            correction_m_s2=float(sb.correction_m_s2),
            barrier_deg=math.degrees(float(sb.barrier)),
            margin_deg=math.degrees(float(sb.margin_rad)),
            worst=self._names[worst] if worst >= 0 else None)

    def _step_one(self, tracked: TrackedBearings, velocity_m_s: FloatArray,
                  accel_nom: FloatArray | None) -> SafetyStep:
        """:meth:`step_tracked` on floats (:func:`companion.core.safety_one.safety_step_one`):
        the same step as the batched path, without numpy's per-call overhead. The state stays
        in lists between ticks (:attr:`rho` and the others become arrays when read)."""
        p = self.params
        d = self.dim
        limits = self._limits
        fov = float(self.fov_rad)
        if limits is None or limits[0] != fov:
            limit = np.asarray(0.5 * self.fov_rad - p.margin_rad)
            limits = self._limits = (fov, float(np.cos(limit)), float(np.sin(limit)),
                                     float(self.max_accel))
        rows = tracked_rows(tracked, self._index)
        state = self._one
        if state is None:
            state = (float(self._last_t_s), self._rho.tolist(), self._var.tolist(),
                     [vec3(e) for e in self._lag_err.tolist()],
                     [vec3(e) for e in self._lagged.tolist()])
        last, rho, var, err, lagged = state
        stamp = float(tracked.stamp_s)
        dt = 0.0 if math.isnan(last) else stamp - last
        nominal = ZERO if accel_nom is None else vec3(np.asarray(accel_nom,
                                                                 dtype=np.float64).tolist())
        res = safety_step_one(
            rho, var, err, lagged, dt, rows, vec3(np.asarray(velocity_m_s).tolist()), nominal,
            accel_nom is not None and p.enabled, limits[1], limits[2], limits[3],
            p.reaction_s, p.gain_per_s, p.recovery_gain_per_s, p.brake_share, p.smoothing_rad,
            p.min_range_m, p.max_range_m, p.initial_range_m, p.velocity_error_m_s)
        self._one = (stamp, rho, var, err, lagged)
        if accel_nom is None:
            return SafetyStep(None)
        if not res.applies:
            return SafetyStep(np.asarray(accel_nom, dtype=np.float64))
        return SafetyStep(
            accel_ned_m_s2=np.array(res.accel[:d]), active=res.active,
            infeasible=res.infeasible, correction_m_s2=res.correction,
            barrier_deg=math.degrees(res.barrier), margin_deg=math.degrees(res.margin),
            worst=self._names[res.worst] if res.worst >= 0 else None)

    def _sync(self) -> None:
        """The float path's state (if it ran last) as the arrays."""
        state = self._one
        if state is not None:
            self._one = None
            last, rho, var, err, lagged = state
            d = self.dim
            self._last_t_s = np.asarray(last)
            self._rho, self._var, self._lag_err, self._lagged = as_arrays(rho, var, err, lagged,
                                                                          d)

    @property
    def rho(self) -> FloatArray:
        """1 / range estimates, (L, k), 1/m (NaN: not started)."""
        self._sync()
        return self._rho

    @rho.setter
    def rho(self, value: FloatArray) -> None:
        self._sync()
        self._rho = value

    @property
    def var(self) -> FloatArray:
        """Their variances, (L, k)."""
        self._sync()
        return self._var

    @var.setter
    def var(self, value: FloatArray) -> None:
        self._sync()
        self._var = value

    @property
    def lag_err(self) -> FloatArray:
        """The tracker-lag observers' e, (L, k, d), m."""
        self._sync()
        return self._lag_err

    @lag_err.setter
    def lag_err(self, value: FloatArray) -> None:
        self._sync()
        self._lag_err = value

    @property
    def lagged(self) -> FloatArray:
        """The observers' lagged velocities w_f, (L, k, d), m/s."""
        self._sync()
        return self._lagged

    @lagged.setter
    def lagged(self, value: FloatArray) -> None:
        self._sync()
        self._lagged = value

    @property
    def last_t_s(self) -> FloatArray:
        """The last step's time, (L), s (NaN before the first)."""
        self._sync()
        return self._last_t_s

    @last_t_s.setter
    def last_t_s(self, value: FloatArray) -> None:
        self._sync()
        self._last_t_s = value


def mission_rows(tracked: TrackedBearings, index: dict[str, int], dim: int
                 ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, np.ndarray]:
    """The tracker's output laid out by the mission's landmark order (``index``: id -> row):
    unit bearings (k, dim), rates (k, dim), rate sigmas (k,), rate lags (k,) and the mask of
    rows present. Landmarks not in the mission are ignored; a row without rates keeps rate 0
    and an infinite sigma and lag (a range estimate learns nothing from it)."""
    k = len(index)
    u = np.zeros((k, dim))
    rates = np.zeros((k, dim))
    sigma = np.full(k, np.inf)
    lag = np.full(k, np.inf)
    mask = np.zeros(k, dtype=bool)
    for r, lid in enumerate(tracked.landmark_ids):
        n = index.get(lid)
        if n is None:
            continue
        mask[n] = True
        u[n] = tracked.bearings_ned[r]
        if tracked.rates_ned is not None and tracked.rate_sigma is not None:
            rates[n] = tracked.rates_ned[r]
            sigma[n] = tracked.rate_sigma[r]
        if tracked.rate_lag_s is not None:
            lag[n] = tracked.rate_lag_s[r]
    return u, rates, sigma, lag, mask
