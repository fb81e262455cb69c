"""The tracker's rate outputs, both engines (found by a mutation run, docs/testing.md): the
bearing rate, its 1-sigma and the lag that ``estimate`` returns beside the bearings
(``rates_ned``, ``rate_sigma``, ``rate_lag_s``; the safety filter reads them), which no unit
test checked. Expected values by hand: the Kalman step written out (as in test_tracker.py),
the rate as P(u_hat) w / |u_p|, and a block's tangent mean as the mean of t^T M t over an
orthonormal tangent basis built here (not the trace formula the code uses)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.stacked_tracker import StackedBearingTracker
from companion.core.tracker import BearingTracker
from companion.core.types import BearingFrame, Detection, TrackedBearings

SIGMA = math.radians(0.5)

Tracker = type[BearingTracker] | type[StackedBearingTracker]


@pytest.fixture(params=[BearingTracker, StackedBearingTracker], ids=["filterpy", "stacked"])
def engine(request: pytest.FixtureRequest) -> Tracker:
    cls: Tracker = request.param
    return cls


def unit(*v: float) -> np.ndarray:
    a = np.array(v, dtype=float)
    out: np.ndarray = a / np.linalg.norm(a)
    return out


def frame(t: float, **bearings: np.ndarray) -> BearingFrame:
    return BearingFrame(t, tuple(Detection(k, v) for k, v in bearings.items()))


def hand_r(u: np.ndarray) -> np.ndarray:
    """sigma^2 (I - u u^T) plus the 1 % radial floor, written out."""
    u = u / np.linalg.norm(u)
    d = u.shape[0]
    return SIGMA**2 * (np.eye(d) - np.outer(u, u)) + 0.01 * SIGMA**2 * np.outer(u, u)


def rate_outputs(tb: TrackedBearings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rates_ned, rate_sigma, rate_lag_s), which both engines always fill."""
    assert tb.rates_ned is not None and tb.rate_sigma is not None and tb.rate_lag_s is not None
    return tb.rates_ned, tb.rate_sigma, tb.rate_lag_s


def tangent_mean(m: np.ndarray, u: np.ndarray) -> float:
    """Mean of t^T m t over an orthonormal basis of the plane orthogonal to unit u (Gram-Schmidt)."""
    d = int(u.shape[0])
    basis: list[np.ndarray] = []
    for e in np.eye(d):
        t = e - u * float(u @ e) - sum((float(b @ e) * b for b in basis), np.zeros(d))
        if np.linalg.norm(t) > 1e-6 and len(basis) < d - 1:
            basis.append(t / np.linalg.norm(t))
    return float(sum(float(t @ m @ t) for t in basis)) / (d - 1)


def test_a_new_track_knows_no_rate(engine: Tracker) -> None:
    # One detection, confirmed at once: x = [z, 0], P = diag(R(z), rate_std^2 I), B = 0.
    psd, rate_std = 0.02, 0.4
    tracker = engine(["A"], confirm_frames=1, rate_psd=psd, init_rate_std=rate_std)
    tracker.update(frame(1.0, A=unit(1.0, 2.0, 2.0)))

    rates, sigma, lag = rate_outputs(tracker.estimate(1.25))

    np.testing.assert_array_equal(rates, [[0.0, 0.0, 0.0]])
    # C = rate_std^2 I has tangent mean rate_std^2; plus rate_psd dt.
    np.testing.assert_allclose(sigma, np.array([math.sqrt(rate_std**2 + psd * 0.25)]), rtol=1e-12)
    np.testing.assert_array_equal(lag, [math.inf])


def test_a_new_planar_track_knows_no_rate(engine: Tracker) -> None:
    psd, rate_std = 0.02, 0.4
    tracker = engine(["A"], confirm_frames=1, rate_psd=psd, init_rate_std=rate_std)
    tracker.update(frame(0.0, A=unit(0.6, -0.8)))

    rates, sigma, lag = rate_outputs(tracker.estimate(0.25))

    np.testing.assert_array_equal(rates, [[0.0, 0.0]])
    np.testing.assert_allclose(sigma, np.array([math.sqrt(rate_std**2 + psd * 0.25)]), rtol=1e-12)
    np.testing.assert_array_equal(lag, [math.inf])


@pytest.mark.parametrize("d", [2, 3])
def test_rates_after_a_hand_computed_kalman_step(engine: Tracker, d: int) -> None:
    # dt = 1/32 s: the tracker rounds dt to 1e-9 s (its F and Q caches), exact for 1/32.
    psd, rate_std, dt, lead = 0.02, 0.5, 1.0 / 32.0, 0.05
    tracker = engine(["A"], noise_deg=0.5, confirm_frames=2, rate_psd=psd,
                     init_rate_std=rate_std)
    z0 = unit(1.0, 0.2, 0.5)[:d] / np.linalg.norm(unit(1.0, 0.2, 0.5)[:d])
    z1 = unit(1.0, 0.23, 0.46)[:d] / np.linalg.norm(unit(1.0, 0.23, 0.46)[:d])
    tracker.update(frame(0.0, A=z0))
    tracker.update(frame(dt, A=z1))

    got = tracker.estimate(dt + lead)

    eye, zero = np.eye(d), np.zeros((d, d))
    x = np.concatenate([z0, np.zeros(d)])
    P = np.block([[hand_r(z0), zero], [zero, rate_std**2 * eye]])
    F = np.block([[eye, dt * eye], [zero, eye]])
    Q = psd * np.block([[dt**3 / 3 * eye, dt**2 / 2 * eye], [dt**2 / 2 * eye, dt * eye]])
    H = np.hstack([eye, zero])
    x = F @ x
    P = F @ P @ F.T + Q
    R = hand_r(x[:d])
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    x = x + K @ (z1 - H @ x)
    IKH = np.eye(2 * d) - K @ H
    P = IKH @ P @ IKH.T + K @ R @ K.T  # Joseph form, as filterpy's update
    up = x[:d] + lead * x[d:]
    n = float(np.linalg.norm(up))
    u_hat = up / n
    w = x[d:]
    rate = (w - u_hat * float(u_hat @ w)) / n
    sigma = math.sqrt(tangent_mean(P[d:, d:], u_hat) + psd * lead)
    lag = tangent_mean(P[:d, :d], u_hat) / tangent_mean(P[:d, d:], u_hat)

    got_rates, got_sigma, got_lag = rate_outputs(got)
    assert got.landmark_ids == ("A",)
    assert float(np.linalg.norm(rate)) > 0.1  # the step moved the bearing: a rate to check
    np.testing.assert_allclose(got_rates[0], rate, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(got_sigma[0], sigma, rtol=1e-9)
    np.testing.assert_allclose(got_lag[0], lag, rtol=1e-9)
    assert 0.0 < lag < 1.0


def test_rate_of_a_bearing_turning_at_a_steady_rate(engine: Tracker) -> None:
    # A bearing turning about z at 0.3 rad/s, noise free for 3 s: the rate is omega x u,
    # magnitude 0.3, and its sigma has shrunk well below the initial 0.5.
    omega = 0.3
    tracker = engine(["A", "B"])
    for k in range(91):
        t = k / 30
        a = np.array([math.cos(omega * t), math.sin(omega * t), 0.0])
        tracker.update(frame(t, A=a, B=unit(0.0, 0.0, 1.0)))
    t_ctl = 3.0 + 0.1

    got = tracker.estimate(t_ctl)
    rates, sigma, lag = rate_outputs(got)

    assert got.landmark_ids == ("A", "B")
    want = omega * np.array([-math.sin(omega * t_ctl), math.cos(omega * t_ctl), 0.0])
    np.testing.assert_allclose(rates[0], want, atol=0.01 * omega)
    np.testing.assert_allclose(rates[1], np.zeros(3), atol=1e-9)
    assert np.all(sigma > 0.0) and np.all(sigma < 0.1)
    assert np.all(np.isfinite(lag)) and np.all(lag > 0.0)


def test_no_usable_track_gives_empty_rate_rows_of_the_last_dimension(engine: Tracker) -> None:
    tracker = engine(["A"], confirm_frames=3)
    tracker.update(frame(0.0, A=unit(1.0, 1.0)))  # tentative: not usable

    got = tracker.estimate(0.0)

    assert got.landmark_ids == ()
    assert got.rates_ned is not None and got.rates_ned.shape == (0, 2)
    assert got.rate_sigma is not None and got.rate_sigma.shape == (0,)
    assert got.rate_lag_s is not None and got.rate_lag_s.shape == (0,)
