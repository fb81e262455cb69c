"""The velocity correction (companion.core.velocity_correction): the reported velocity's error
from bearings, its low-pass, its gates, its clamp.

Geometry is computed here: bearings from known landmark and vehicle positions, their rates by
finite differences of those bearings along a known true velocity, inverse ranges from the
distances. The code under test receives only the bearings, the rates, the inverse ranges and
the reported velocity.
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

from companion.core.velocity_correction import (
    VelocityCorrection,
    VelocityCorrectionParams,
    bearing_velocity_error,
)

LANDMARKS = np.array([[5.0, -8.0, 0.0], [4.0, 9.0, 0.0], [-10.0, 1.0, 0.0]])
HOME = np.array([0.5, -0.3, -15.0])
RATE_SIGMA = 0.01  # 1/s


def geometry(x: np.ndarray, w: np.ndarray, h: float = 1e-6
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bearings at x, their rates moving at w (central difference), inverse ranges."""
    def bearings(p: np.ndarray) -> np.ndarray:
        d = LANDMARKS - p
        out: np.ndarray = d / np.linalg.norm(d, axis=1, keepdims=True)
        return out

    u = bearings(x)
    rates = (bearings(x + w * h) - bearings(x - w * h)) / (2 * h)
    rho = 1.0 / np.linalg.norm(LANDMARKS - x, axis=1)
    return u, rates, rho


def lagged(v: np.ndarray) -> np.ndarray:
    """The reported velocity as every row sees it (no lag in these tests)."""
    return np.tile(v, (len(LANDMARKS), 1))


def test_a_known_motion_gives_the_reported_velocitys_error() -> None:
    w = np.array([0.3, -0.2, 0.1])  # true velocity, m/s
    n = np.array([0.15, 0.1, -0.05])  # the report's error
    u, rates, rho = geometry(HOME, w)
    mask = np.ones(3, dtype=bool)
    sigma = np.full(3, RATE_SIGMA)
    n_b, a = bearing_velocity_error(u, rates, sigma, mask, rho, lagged(w + n))
    np.testing.assert_allclose(n_b, n, atol=1e-6)
    # So the bearings' velocity v - n_b is the truth.
    np.testing.assert_allclose((w + n) - n_b, w, atol=1e-6)
    # The information matrix is sum (rho / sigma)^2 (I - u u^T), computed here.
    expect = sum((r / RATE_SIGMA) ** 2 * (np.eye(3) - np.outer(b, b)) for r, b in zip(rho, u, strict=True))
    np.testing.assert_allclose(a, expect, rtol=1e-9)


def test_a_still_vehicle_reporting_a_bias_reads_the_bias() -> None:
    bias = np.array([0.08, -0.05, 0.02])
    u, rates, rho = geometry(HOME, np.zeros(3))
    n_b, _ = bearing_velocity_error(u, rates, np.full(3, RATE_SIGMA), np.ones(3, dtype=bool),
                                    rho, lagged(bias))
    np.testing.assert_allclose(n_b, bias, atol=1e-9)


def params(**kw: float) -> VelocityCorrectionParams:
    base = dict(mode="bearings", time_constant_s=2.0, max_correction_m_s=0.5,
                max_sigma_m_s=1.0, min_landmarks=2)
    base.update(kw)
    return VelocityCorrectionParams(**base)  # type: ignore[arg-type]


def run(corr: VelocityCorrection, seconds: float, w: np.ndarray, n: np.ndarray,
        rho_rel_sigma: float = 0.1, mask: np.ndarray | None = None, dt: float = 0.02,
        t0: float = 0.0) -> float:
    """Step ``corr`` at 50 Hz for ``seconds`` with the vehicle at HOME moving at w and a
    report of w + n; the end time."""
    u, rates, rho = geometry(HOME, w)
    m = np.ones(3, dtype=bool) if mask is None else mask
    var = (rho_rel_sigma * rho) ** 2
    t = t0
    for _ in range(round(seconds / dt) + 1):
        corr.step(t, u, rates, np.full(3, RATE_SIGMA), m, rho, var, lagged(w + n))
        t += dt
    return t - dt


def test_a_constant_bias_is_learnt_through_the_low_pass() -> None:
    n = np.array([0.1, -0.06, 0.03])
    w = np.array([0.05, 0.02, 0.0])
    corr = VelocityCorrection(params(time_constant_s=2.0), 3)
    run(corr, 0.02, w, n)  # two ticks: 0 and 0.02 s
    # After one step of 0.02 s the estimate has moved (1 - exp(-0.02 / 2)) of the way.
    np.testing.assert_allclose(corr.n_hat, n * (1 - math.exp(-0.01)), rtol=1e-4)
    corr = VelocityCorrection(params(time_constant_s=2.0), 3)
    run(corr, 2.0, w, n)
    np.testing.assert_allclose(corr.n_hat, n * (1 - math.exp(-1.0)), rtol=1e-3)
    run(corr, 20.0, w, n, t0=2.02)
    np.testing.assert_allclose(corr.n_hat, n, atol=1e-5)
    # Removed: the reported velocity minus the estimate is the truth.
    np.testing.assert_allclose((w + n) - corr.n_hat, w, atol=1e-5)


def test_nothing_is_learnt_without_learnt_ranges() -> None:
    corr = VelocityCorrection(params(), 3)
    # The range estimates' 1-sigma as large as the estimates (the start: nothing learnt).
    run(corr, 5.0, np.zeros(3), np.array([0.1, 0.1, 0.0]), rho_rel_sigma=1.0)
    np.testing.assert_array_equal(corr.n_hat, np.zeros(3))
    assert not corr.learning


def test_nothing_is_learnt_with_one_landmark() -> None:
    corr = VelocityCorrection(params(min_landmarks=2), 3)
    run(corr, 5.0, np.zeros(3), np.array([0.1, 0.1, 0.0]),
        mask=np.array([True, False, False]))
    np.testing.assert_array_equal(corr.n_hat, np.zeros(3))


def test_a_poorly_seen_direction_does_not_learn() -> None:
    # Rate sigma 0.01 / s at 17-18 m: about 0.1 m/s per landmark and direction, but along
    # the bearings (mostly down) much worse; asking for 0.01 m/s everywhere refuses.
    corr = VelocityCorrection(params(max_sigma_m_s=0.01), 3)
    run(corr, 5.0, np.zeros(3), np.array([0.1, 0.1, 0.0]))
    np.testing.assert_array_equal(corr.n_hat, np.zeros(3))


def test_the_estimate_decays_when_the_evidence_stops_and_resets() -> None:
    n = np.array([0.2, 0.0, 0.0])
    corr = VelocityCorrection(params(time_constant_s=1.0), 3)
    end = run(corr, 10.0, np.zeros(3), n)
    learnt = corr.n_hat.copy()
    np.testing.assert_allclose(learnt, n, atol=1e-4)
    run(corr, 1.0, np.zeros(3), n, rho_rel_sigma=1.0, t0=end + 0.02)  # ranges no longer learnt
    np.testing.assert_allclose(corr.n_hat, learnt * math.exp(-51 * 0.02), rtol=1e-3)
    corr.reset()
    np.testing.assert_array_equal(corr.n_hat, np.zeros(3))


def test_the_estimate_is_clamped() -> None:
    corr = VelocityCorrection(params(max_correction_m_s=0.3), 3)
    run(corr, 20.0, np.zeros(3), np.array([0.6, -0.6, 0.0]))
    assert float(np.linalg.norm(corr.n_hat)) == pytest.approx(0.3, rel=1e-9)
    # In the error's direction.
    assert float(corr.n_hat @ np.array([1.0, -1.0, 0.0])) > 0.0


def test_one_vehicle_and_a_batch_compute_alike() -> None:
    n = np.array([0.1, -0.06, 0.03])
    one = VelocityCorrection(params(), 3)
    run(one, 1.0, np.zeros(3), n)
    many = VelocityCorrection(params(), 3, shape=(4,))
    u, rates, rho = geometry(HOME, np.zeros(3))
    t = 0.0
    for _ in range(51):
        many.step(t, np.tile(u, (4, 1, 1)), np.tile(rates, (4, 1, 1)), np.full((4, 3), RATE_SIGMA),
                  np.ones((4, 3), dtype=bool), np.tile(rho, (4, 1)), np.tile((0.1 * rho) ** 2,
                                                                          (4, 1)),
                  np.tile(lagged(n), (4, 1, 1)))
        t += 0.02
    for row in many.n_hat:
        np.testing.assert_array_equal(row, one.n_hat)


def test_bearing_only() -> None:
    """Neither function receives a position: bearings, rates, inverse ranges, velocities."""
    for fn in (bearing_velocity_error, VelocityCorrection.step):
        names = set(inspect.signature(fn).parameters)
        assert not any("pos" in name or name in ("x", "home") for name in names), names
