"""The vehicle model: lag, clamp, drag, wind, ground, reported-velocity noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.lockstep.vehicle import (
    VehicleParams,
    VehicleState,
    gust_step,
    reported_velocity,
    step,
    step_unicycle,
    velocity_hold_accel,
)


def fly(state: VehicleState, cmd: np.ndarray, seconds: float, params: VehicleParams,
        wind: np.ndarray | None = None, dt: float = 0.01) -> VehicleState:
    for _ in range(round(seconds / dt)):
        state = step(state, cmd, dt, params, wind)
    return state


def test_vehicle_acceleration_lags_with_tau() -> None:
    p = VehicleParams(accel_tau_s=0.2, drag_per_s=0.0)
    s = fly(VehicleState.at_rest(np.array([0.0, 0, -10])), np.array([1.0, 0, 0]), 0.2, p, dt=0.001)
    assert s.accel_m_s2[0] == pytest.approx(1 - math.exp(-1), rel=1e-3)


def test_vehicle_accel_is_clamped() -> None:
    p = VehicleParams(accel_tau_s=0.0, max_accel_m_s2=2.0, drag_per_s=0.0)
    s = fly(VehicleState.at_rest(np.array([0.0, 0, -10])), np.array([10.0, 0, 0]), 1.0, p)
    assert s.velocity_m_s[0] == pytest.approx(2.0)


def test_vehicle_drag_and_wind_set_terminal_velocity() -> None:
    p = VehicleParams(accel_tau_s=0.0, drag_per_s=0.5)
    s = fly(VehicleState.at_rest(np.array([0.0, 0, -10])), np.zeros(3), 30.0, p,
            wind=np.array([0.0, 2.0, 0.0]))
    assert s.velocity_m_s[1] == pytest.approx(2.0, abs=1e-3)


def test_vehicle_cannot_go_through_the_ground() -> None:
    p = VehicleParams(accel_tau_s=0.0)
    s = fly(VehicleState.at_rest(np.array([0.0, 0, -1])), np.array([0.5, 0, 3.0]), 3.0, p)
    assert s.position_m[2] == 0.0 and s.velocity_m_s[2] == 0.0


def test_vehicle_reported_velocity_has_the_configured_noise() -> None:
    p = VehicleParams(velocity_noise_m_s=0.1)
    s = VehicleState.at_rest(np.zeros(3), np.array([1.0, 0, 0]))
    rng = np.random.default_rng(0)
    draws = np.array([reported_velocity(s, p, rng) for _ in range(4000)])
    assert draws.mean(0) == pytest.approx([1.0, 0, 0], abs=0.01)
    assert draws.std(0) == pytest.approx([0.1] * 3, rel=0.1)


def test_velocity_hold_brakes_toward_zero() -> None:
    a = velocity_hold_accel(np.array([2.0, 0, 0]), 3.0)
    assert a[0] < 0 and abs(a[0]) <= 3.0


def test_gust_is_stationary_with_given_sigma() -> None:
    rng = np.random.default_rng(1)
    g = np.zeros(3)
    samples = []
    for _ in range(40000):
        g = gust_step(g, 0.5, 0.05, rng)
        samples.append(g[0])
    assert np.std(samples[2000:]) == pytest.approx(0.5, rel=0.15)


def test_unicycle_moves_along_heading() -> None:
    s = VehicleState(np.zeros(2), np.zeros(2), np.zeros(2), heading_rad=math.pi / 2)
    s = step_unicycle(s, 1.0, 0.0, 2.0)
    np.testing.assert_allclose(s.position_m, [0.0, 2.0], atol=1e-12)
