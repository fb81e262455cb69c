"""The safety filter's estimators (companion.core.safety): the inverse-range Kalman filters,
the tracker-lag observers and the compensated bearings and rates.

Expected values are worked out from the module docstring's models, not from its code: the
range filter's update against a textbook vector Kalman update (K = P H^T (H P H^T + R)^-1)
on the model rate = -rho P w_f + noise with the noise inflated by lag / dt (a tick's rate
counts as dt / lag of an independent measurement), its prediction against rho' = rho^2 (u . w)
and its Jacobian worked by hand, the observers against one Euler step of
e' = w - w_f - k1 e, w_f' = k2 e (k1 = 2 / L, k2 = 2 / L^2) written out, and the
compensation against unit(u - rho P e) and the inverse-variance mean of two rates.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.safety import (
    MAX_LAG_S,
    MAX_STEP_S,
    MIN_LAG_S,
    SafetyParams,
    compensate_batch,
    lag_update_batch,
    range_update_batch,
)
from companion.core.types import FloatArray

P = SafetyParams()


def _unit(v: FloatArray) -> FloatArray:
    return np.asarray(v / np.linalg.norm(v), dtype=np.float64)


def _proj(u: np.ndarray) -> np.ndarray:
    return np.eye(len(u)) - np.outer(u, u)


def _kalman(rho: float, var: float, z: np.ndarray, h: np.ndarray, r_scalar: float
            ) -> tuple[float, float]:
    """A textbook Kalman update of a scalar state with a vector measurement z = h rho + v,
    v ~ N(0, r_scalar I)."""
    s = var * np.outer(h, h) + r_scalar * np.eye(len(h))
    k = var * np.linalg.solve(s, h)  # S symmetric: P H^T S^-1 = (S^-1 H P)^T
    return rho + float(k @ (z - h * rho)), (1.0 - float(k @ h)) * var


def _predict(rho: float, var: float, closing: float, dt: float, sigma_w: float
             ) -> tuple[float, float]:
    """rho' = rho^2 c by one Euler step; the variance through d(rho + rho^2 c dt)/d rho =
    1 + 2 rho c dt, plus the process noise ((rho^2 sigma_w)^2 + (0.05 rho)^2) dt."""
    pred = rho + rho * rho * closing * dt
    q = ((rho * rho * sigma_w) ** 2 + (0.05 * rho) ** 2) * dt
    return pred, var * (1.0 + 2.0 * rho * closing * dt) ** 2 + q


def _one(rho: float, var: float, dt: float, u: np.ndarray, rate: np.ndarray, sigma: float,
         w: np.ndarray, wf: np.ndarray, lag: float, p: SafetyParams = P) -> tuple[float, float]:
    r, v = range_update_batch(np.array([rho]), np.array([var]), dt, u[None], rate[None],
                              np.array([sigma]), np.array([True]), w, wf[None], np.array([lag]), p)
    return float(r[0]), float(v[0])


# A landmark 5 m away to the north-east and a little below, the vehicle moving obliquely
# (closing and across), the tracker's rate 0.3 s behind: its velocity w_f not yet w.
U = _unit(np.array([3.0, 4.0, 1.0]))
RANGE = 5.0
W = np.array([1.2, -0.4, 0.5])
WF = np.array([0.9, -0.1, 0.3])


def _rate(rho: float, wf: np.ndarray = WF, noise: np.ndarray | None = None) -> np.ndarray:
    rate = -rho * _proj(U) @ wf
    if noise is not None:
        rate = rate + _proj(U) @ noise
    return np.asarray(rate, dtype=np.float64)


@pytest.mark.parametrize(("dt", "lag", "share"), [
    (0.02, 0.3, 0.02 / 0.3),       # a tick is a fifteenth of an independent measurement
    (0.02, 0.01, 0.02 / MIN_LAG_S),  # a lag below the floor counts as the floor
    (0.1, 0.05, 1.0),               # a tick longer than the lag: one whole measurement
])
def test_range_update_is_the_kalman_update_of_the_rate_model(dt: float, lag: float,
                                                             share: float) -> None:
    rho, var, sigma = 0.12, 0.004, 0.02
    rate = _rate(1.0 / RANGE, noise=np.array([0.01, -0.02, 0.015]))
    rho_p, var_p = _predict(rho, var, float(U @ W), dt, P.velocity_error_m_s)
    noise = sigma**2 + rho_p**2 * P.velocity_error_m_s**2
    want = _kalman(rho_p, var_p, rate, -_proj(U) @ WF, noise / share)
    got = _one(rho, var, dt, U, rate, sigma, W, WF, lag)
    np.testing.assert_allclose(got, want, rtol=1e-9)


def test_first_parallax_update_stays_between_the_prior_and_the_measurement() -> None:
    # A scalar Kalman update moves the estimate toward the measurement, never past it. A new
    # track (1 / 10 m, sigma 0.1) of a landmark 5 m away, seen across at 2 m/s with an exact
    # rate and the tracker's lag 0.5 s: the estimate must land between 1/10 and 1/5. (Before
    # the fix the mean update missed the dt / lag factor of the information and the first
    # tick jumped to the 1 m clip: the landmark believed 5 times nearer than it is.)
    u = np.array([1.0, 0.0, 0.0])
    w = np.array([0.0, 2.0, 0.0])
    rate = -(w - u * (u @ w)) / RANGE
    for lag in (0.05, 0.1, 0.5, 1.5):
        rho, _ = _one(0.1, 0.01, 0.02, u, rate, 0.005, w, w, lag)
        assert 0.1 < rho <= 0.2 + 1e-12, (lag, rho)


def test_prediction_alone_follows_the_closing_range() -> None:
    # Straight at the landmark: no parallax (the rate is 0, nothing to update on); rho
    # follows 1 / (r0 - |w| t) through the prediction. One tick by hand, then 1 s.
    u = np.array([0.0, 1.0, 0.0])
    w = 2.0 * u
    zero = np.zeros(3)
    got = _one(0.2, 0.01, 0.1, u, zero, 0.01, w, w, 0.2)
    np.testing.assert_allclose(got, _predict(0.2, 0.01, 2.0, 0.1, P.velocity_error_m_s), rtol=1e-12)
    np.testing.assert_allclose(got, (0.208, 0.01 * 1.08**2 + (0.004**2 + 0.01**2) * 0.1),
                               rtol=1e-12)
    rho, var = 0.1, 0.0
    for _ in range(50):
        rho, var = _one(rho, var, 0.02, u, zero, 0.01, w, w, 0.2)
    np.testing.assert_allclose(rho, 1.0 / 8.0, rtol=2e-3)  # 10 m closed by 2 m in 1 s


def test_range_update_reads_its_settings() -> None:
    # sigma_w in the prediction's noise and in the update's noise; the rate sigma; a zero
    # sigma_w (the noise then the rate's alone).
    rho, var, dt, lag, sigma = 0.12, 0.004, 0.05, 0.1, 0.01
    rate = _rate(1.0 / RANGE, noise=np.array([0.004, 0.002, -0.003]))
    for sigma_w in (0.0, 0.1, 0.4):
        p = SafetyParams(velocity_error_m_s=sigma_w)
        rho_p, var_p = _predict(rho, var, float(U @ W), dt, sigma_w)
        noise = sigma**2 + rho_p**2 * sigma_w**2
        want = _kalman(rho_p, var_p, rate, -_proj(U) @ WF, noise * lag / dt)
        np.testing.assert_allclose(_one(rho, var, dt, U, rate, sigma, W, WF, lag, p), want,
                                   rtol=1e-9)


def test_range_update_clips_the_step_and_skips_what_it_cannot_use() -> None:
    rho, var, sigma = 0.12, 0.004, 0.02
    rate = _rate(1.0 / RANGE)
    # A long gap counts as MAX_STEP_S, a negative one as 0 (no prediction, no information).
    np.testing.assert_allclose(_one(rho, var, 3.0, U, rate, sigma, W, WF, 0.3),
                               _one(rho, var, MAX_STEP_S, U, rate, sigma, W, WF, 0.3), rtol=1e-12)
    assert _one(rho, var, -1.0, U, rate, sigma, W, WF, 0.3) == (rho, var)
    assert _one(rho, var, 0.0, U, rate, sigma, W, WF, 0.3) == (rho, var)
    # No rate sigma (no rates): the prediction only. An infinite lag (no rate yet): the same.
    pred = _predict(rho, var, float(U @ W), 0.05, P.velocity_error_m_s)
    np.testing.assert_allclose(_one(rho, var, 0.05, U, rate, math.inf, W, WF, 0.3), pred, rtol=1e-12)
    np.testing.assert_allclose(_one(rho, var, 0.05, U, rate, sigma, W, WF, math.inf), pred,
                               rtol=1e-12)
    # A lagged velocity along the bearing: no parallax, the prediction only.
    np.testing.assert_allclose(_one(rho, var, 0.05, U, np.zeros(3), sigma, W, 1.5 * U, 0.3), pred,
                               rtol=1e-12)


def test_range_update_starts_clips_and_keeps_untracked_rows() -> None:
    p = SafetyParams(min_range_m=2.0, max_range_m=50.0, initial_range_m=8.0)
    u = np.array([U, U, U, U, U])
    rates = np.zeros((5, 3))
    mask = np.array([True, True, True, False, False])
    rho = np.array([np.nan, 0.9, 0.001, 0.3, np.nan])
    var = np.array([np.nan, 5.0, 1e-6, 0.02, np.nan])
    new_rho, new_var = range_update_batch(rho, var, 0.0, u, rates, np.full(5, 0.01), mask,
                                          np.zeros(3), np.zeros((5, 3)), np.full(5, 0.2), p)
    # Row 0 starts at 1 / initial_range with sigma 1 / initial_range (100 %); rows 1 and 2
    # are clipped to [1 / max_range, 1 / min_range] and their variance to (1/2 - 1/50)^2;
    # untracked rows keep their values, NaN included.
    np.testing.assert_allclose(new_rho[:3], [1 / 8, 1 / 2, 1 / 50], rtol=1e-12)
    np.testing.assert_allclose(new_var[:3], [1 / 64, (1 / 2 - 1 / 50) ** 2, 1e-6], rtol=1e-12)
    np.testing.assert_array_equal(new_rho[3], 0.3)
    np.testing.assert_array_equal(new_var[3], 0.02)
    assert np.isnan(new_rho[4]) and np.isnan(new_var[4])
    # A tracked row that has started is not restarted; an untracked one is not predicted.
    w = np.array([0.0, 0.0, 1.0])
    r2, v2 = range_update_batch(np.array([0.3, 0.3]), np.array([0.01, 0.01]), 0.1,
                                np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]), np.zeros((2, 3)),
                                np.full(2, 0.01), np.array([True, False]), w, np.zeros((2, 3)),
                                np.full(2, 0.2), P)
    np.testing.assert_allclose((r2[0], v2[0]), _predict(0.3, 0.01, 1.0, 0.1, P.velocity_error_m_s),
                               rtol=1e-12)
    assert (r2[1], v2[1]) == (0.3, 0.01)
    # An untracked row is not updated either, though its rate (sigma finite) has parallax.
    r3, v3 = range_update_batch(np.array([0.3]), np.array([0.01]), 0.1, U[None],
                                _rate(0.2)[None], np.array([0.01]), np.array([False]), W, WF[None],
                                np.array([0.1]), P)
    assert (r3[0], v3[0]) == (0.3, 0.01)


def test_range_update_with_exact_rates_and_no_noise_is_still_defined() -> None:
    # Zero sigmas (rate and velocity): the noise floor keeps the update finite, and with an
    # exact rate the answer is the true 1 / range.
    p = SafetyParams(velocity_error_m_s=0.0)
    rho, var = _one(0.1, 0.01, 0.1, U, _rate(0.2, wf=W), 0.0, W, W, 0.05, p)
    assert math.isfinite(rho) and math.isfinite(var)
    np.testing.assert_allclose(rho, 0.2, rtol=1e-6)


# --- the tracker-lag observers -------------------------------------------------------------

def _observer_step(e: np.ndarray, wf: np.ndarray, w: np.ndarray, lag: float, dt: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """One step of e' = w - w_f - k1 e, w_f' = k2 e: w_f first, then e with the new w_f."""
    k1, k2 = 2.0 / lag, 2.0 / lag**2
    wf_new = wf + k2 * e * dt
    return e + (w - wf_new - k1 * e) * dt, wf_new


def test_lag_observer_step_by_hand() -> None:
    e = np.array([[0.1, -0.2, 0.05], [0.0, 0.3, 0.0], [0.2, 0.2, 0.2], [0.1, 0.0, 0.0]])
    wf = np.array([[1.0, 0.0, 0.0], [0.5, 0.5, 0.0], [0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    w = np.array([1.5, -0.5, 0.25])
    lag = np.array([0.3, 0.01, 5.0, 0.7])
    got_e, got_wf = lag_update_batch(e, wf, 0.04, lag, np.ones(4, dtype=bool), w)
    for n, eff in enumerate((0.3, MIN_LAG_S, MAX_LAG_S, 0.7)):  # lags clipped to [0.05, 2]
        want_e, want_wf = _observer_step(e[n], wf[n], w, eff, 0.04)
        np.testing.assert_allclose(got_e[n], want_e, rtol=1e-12)
        np.testing.assert_allclose(got_wf[n], want_wf, rtol=1e-12)
    # By hand, row 0: w_f = 1 + 0.1 * (2 / 0.09) * 0.04 = 1.0888..., and so on.
    np.testing.assert_allclose(got_wf[0, 0], 1.0 + 0.1 * 2 / 0.09 * 0.04, rtol=1e-12)


def test_lag_observer_clips_the_step_and_restarts_rows() -> None:
    e = np.array([[0.1, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.0, 0.0]])
    wf = np.array([[0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 0.0, 0.0]])
    w = np.array([1.0, 0.0, 0.0])
    lag = np.array([0.4, math.inf, 0.4])
    mask = np.array([True, True, False])
    got_e, got_wf = lag_update_batch(e, wf, 5.0, lag, mask, w)
    want_e, want_wf = _observer_step(e[0], wf[0], w, 0.4, MAX_STEP_S)
    np.testing.assert_allclose(got_e[0], want_e, rtol=1e-12)
    np.testing.assert_allclose(got_wf[0], want_wf, rtol=1e-12)
    # A track with no rate yet (infinite lag) and one not tracked restart at (0, 0).
    np.testing.assert_array_equal(got_e[1:], 0.0)
    np.testing.assert_array_equal(got_wf[1:], 0.0)
    # A negative step changes nothing.
    neg_e, neg_wf = lag_update_batch(e, wf, -1.0, lag, np.ones(3, dtype=bool), w)
    np.testing.assert_array_equal(neg_e[0], e[0])
    np.testing.assert_array_equal(neg_wf[0], wf[0])


def test_lag_observer_settles_on_a_steady_velocity() -> None:
    # The lagged velocity reaches a steady w, the offset e goes to 0.
    e = np.zeros((1, 3))
    wf = np.zeros((1, 3))
    w = np.array([1.0, -2.0, 0.5])
    for _ in range(500):
        e, wf = lag_update_batch(e, wf, 0.02, np.array([0.2]), np.array([True]), w)
    np.testing.assert_allclose(wf[0], w, atol=1e-6)
    np.testing.assert_allclose(e[0], 0.0, atol=1e-6)


# --- the compensated bearings and rates ---------------------------------------------------

def _compensate(u: np.ndarray, rate: np.ndarray, sigma: float, rho: float, var: float,
                w: np.ndarray, e: np.ndarray, wf: np.ndarray, sigma_w: float = 0.1
                ) -> tuple[np.ndarray, np.ndarray]:
    got_u, got_r = compensate_batch(u[None], rate[None], np.array([sigma]), np.array([True]),
                                    np.array([rho]), np.array([var]), w, e[None], wf[None],
                                    sigma_w)
    return got_u[0], got_r[0]


def test_compensation_by_hand() -> None:
    rho, var, sigma, sigma_w = 0.2, 0.003, 0.02, 0.15
    e = np.array([0.3, -0.1, 0.2])
    rate = _rate(0.19, noise=np.array([0.02, 0.0, -0.01]))
    got_u, got_rate = _compensate(U, rate, sigma, rho, var, W, e, WF, sigma_w)
    # The bearing now: unit(u - rho P e).
    u_now = _unit(U - rho * _proj(U) @ e)
    np.testing.assert_allclose(got_u, u_now, rtol=1e-12)
    # The rate now: the tracker's corrected for its lag, rate - rho P (w - w_f), and the
    # kinematic -rho P w, weighted by the inverse of their variances sigma^2 and
    # var(rho) |P w|^2 + rho^2 sigma_w^2; then made tangent to the corrected bearing.
    measured = rate - rho * _proj(U) @ (W - WF)
    model = -rho * _proj(U) @ W
    v_meas = sigma**2
    v_model = var * float(np.sum((_proj(U) @ W) ** 2)) + rho**2 * sigma_w**2
    mean = (measured / v_meas + model / v_model) / (1 / v_meas + 1 / v_model)
    np.testing.assert_allclose(got_rate, _proj(u_now) @ mean, rtol=1e-10)
    assert abs(float(got_rate @ got_u)) < 1e-15


def test_compensation_without_a_rate_and_untracked_rows() -> None:
    # No rate (infinite sigma): the kinematic rate -rho P w alone.
    rho, var = 0.2, 0.003
    e = np.zeros(3)
    got_u, got_rate = _compensate(U, np.array([9.0, 9.0, 9.0]), math.inf, rho, var, W, e, WF)
    np.testing.assert_allclose(got_u, U, rtol=1e-15)
    np.testing.assert_allclose(got_rate, -rho * _proj(U) @ W, rtol=1e-12)
    # A steady velocity (w_f = w, no offset), the exact range and rate: both rates agree.
    rate = -rho * _proj(U) @ W
    got_u, got_rate = _compensate(U, rate, 0.01, rho, var, W, e, W)
    np.testing.assert_allclose(got_u, U, rtol=1e-15)
    np.testing.assert_allclose(got_rate, rate, atol=1e-15)
    # Rows not in the mask come back as they went in.
    u = np.array([U, U])
    rates = np.array([[0.0, 0.1, 0.0], rate])
    mask = np.array([False, True])
    got_u, got_rates = compensate_batch(u, rates, np.full(2, 0.01), mask, np.array([0.2, 0.2]),
                                        np.array([0.01, var]), W, np.tile(e + 0.1, (2, 1)),
                                        np.tile(WF, (2, 1)), 0.1)
    np.testing.assert_array_equal(got_u[0], u[0])
    np.testing.assert_array_equal(got_rates[0], rates[0])
    assert not np.allclose(got_u[1], u[1])
    # Even a row that is not a unit vector (the state's placeholder): not normalised.
    got_u, _ = compensate_batch(np.array([[0.0, 2.0, 0.0]]), np.zeros((1, 3)), np.full(1, 0.01),
                                np.array([False]), np.array([0.2]), np.array([0.01]), W,
                                np.zeros((1, 3)), np.zeros((1, 3)), 0.1)
    np.testing.assert_array_equal(got_u[0], [0.0, 2.0, 0.0])
