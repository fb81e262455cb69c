"""The inertial velocity estimate (companion.core.inertial_velocity): the bearings'
displacement from home, the process model, the filter against a vehicle flown here, and its
fallbacks. The geometry and the motion are computed in the test (landmark positions, a
vehicle integrated on a fine grid), never by the code under test."""

from __future__ import annotations

import math

import numpy as np

from companion.core.inertial_velocity import (
    InertialParams,
    InertialVelocity,
    displacement_from_bearings,
    transition,
)

LANDMARKS = np.array([[5.0, -8.0, 15.0], [4.0, 9.0, 15.0], [-10.0, 1.0, 15.0], [2.0, 2.0, 16.0]])
"""Landmarks relative to home, NED m (below and around it, as px4_sih's)."""
HOME = LANDMARKS / np.linalg.norm(LANDMARKS, axis=1)[:, None]
RHO_HOME = 1.0 / np.linalg.norm(LANDMARKS, axis=1)


def bearings_at(e: np.ndarray) -> np.ndarray:
    """The unit bearings from home + e (the test's own geometry)."""
    rel = LANDMARKS - e
    out: np.ndarray = rel / np.linalg.norm(rel, axis=1)[:, None]
    return out


def test_the_displacement_from_the_bearings() -> None:
    e = np.array([0.2, -0.15, 0.1])
    got, a = displacement_from_bearings(bearings_at(e), HOME, np.ones(4, dtype=bool), RHO_HOME)
    # The linearisation's error is second order: |e|^2 / range, about 0.003 m here.
    assert np.linalg.norm(got - e) < 0.01
    assert np.linalg.eigvalsh(a)[0] > 0.0
    # A landmark left out changes the fit, not the answer.
    mask = np.array([True, True, True, False])
    got3, _ = displacement_from_bearings(bearings_at(e), HOME, mask, RHO_HOME)
    assert np.linalg.norm(got3 - e) < 0.01
    # Batched: two vehicles, each its own displacement.
    e2 = np.array([-0.1, 0.05, -0.2])
    u = np.stack([bearings_at(e), bearings_at(e2)])
    got2, _ = displacement_from_bearings(u, HOME, np.ones((2, 4), dtype=bool),
                                         np.stack([RHO_HOME, RHO_HOME]))
    assert np.linalg.norm(got2[1] - e2) < 0.01


def test_the_transition_integrates_the_model() -> None:
    dt, drag, a, b = 0.4, 1.3, 0.7, -0.2
    f, g = transition(dt, drag)
    s0 = np.array([0.3, -0.5, b])
    # Fine Euler on e' = v, v' = a + b - drag v.
    e, v, n = s0[0], s0[1], 40000
    h = dt / n
    for _ in range(n):
        e, v = e + h * v, v + h * (a + b - drag * v)
    got = f @ s0 + g * a
    np.testing.assert_allclose(got[:2], [e, v], atol=1e-4)
    assert got[2] == b
    # No drag: the double integrator.
    f0, g0 = transition(dt, 0.0)
    np.testing.assert_allclose(f0 @ s0 + g0 * a, [0.3 - 0.5 * dt + 0.5 * (a + b) * dt * dt,
                                                  -0.5 + (a + b) * dt, b], atol=1e-12)


class Vehicle:
    """The test's vehicle: the commanded acceleration plus an offset through a first-order lag,
    linear drag, integrated on a fine grid."""

    def __init__(self, drag: float, lag: float, offset: np.ndarray) -> None:
        self.e = np.array([0.4, -0.3, 0.2])
        self.v = np.array([0.1, 0.2, -0.1])
        self.acc = np.zeros(3)
        self.drag, self.lag, self.offset = drag, lag, offset

    def fly(self, cmd: np.ndarray, dt: float, sub: int = 4) -> None:
        h = dt / sub
        for _ in range(sub):
            self.acc = self.acc + (cmd + self.offset - self.acc) * (1.0 - math.exp(-h / self.lag))
            v = self.v + h * (self.acc - self.drag * self.v)
            self.e = self.e + 0.5 * h * (self.v + v)
            self.v = v


def fly_filter(params: InertialParams, use_input: bool = True, seconds: float = 8.0,
               noise_rad: float = 0.0, rho_factor: float = 1.0
               ) -> tuple[list[float], list[float], InertialVelocity]:
    """A vehicle flown on a wandering command, the filter on its bearings and commands; the
    filter's and the report's velocity errors after 4 s (m/s)."""
    rng = np.random.default_rng(3)
    veh = Vehicle(drag=1.0, lag=0.15, offset=np.array([0.0, 0.0, 0.3]))
    filt = InertialVelocity(params, HOME)
    bias = np.array([0.25, -0.2, 0.15])  # the autopilot's estimate: off by 0.36 m/s
    dt = 0.02
    errs: list[float] = []
    rep_errs: list[float] = []
    for n in range(int(seconds / dt)):
        t = n * dt
        u = bearings_at(veh.e) + noise_rad * rng.normal(size=(4, 3))
        u /= np.linalg.norm(u, axis=1)[:, None]
        reported = veh.v + bias
        rho = rho_factor * RHO_HOME  # the range estimates, off by 1 / rho_factor
        v_hat = filt.step(t, u, np.ones(4, dtype=bool), rho, (0.05 * rho) ** 2, reported)
        if t >= 4.0:
            errs.append(float(np.linalg.norm(v_hat - veh.v)))
            rep_errs.append(float(np.linalg.norm(reported - veh.v)))
        # A command that damps on the filter's velocity and wanders (the test's own law).
        cmd = (-2.0 * veh.e * 0.0 - 1.5 * v_hat
               + 0.8 * np.array([math.sin(1.3 * t), math.cos(0.9 * t), 0.5 * math.sin(2.1 * t)]))
        filt.command(cmd if use_input else np.zeros(3), True)
        veh.fly(cmd, dt)
    return errs, rep_errs, filt


def test_the_filter_sees_the_true_velocity_where_the_report_is_biased() -> None:
    p = InertialParams(source="bearings_inertial", bearing_sigma_rad=math.radians(0.5))
    errs, rep_errs, filt = fly_filter(p)
    assert bool(filt.on)
    assert min(rep_errs) > 0.3  # the autopilot's report is 0.36 m/s off
    assert max(errs) < 0.03, max(errs)
    # The thrust offset is learnt as the acceleration bias.
    assert abs(float(filt.x[8]) - 0.3) < 0.05
    # With 0.5 deg of bearing noise the estimate stays within 0.1 m/s.
    noisy, _, _ = fly_filter(p, noise_rad=math.radians(0.5))
    assert float(np.sqrt(np.mean(np.square(noisy)))) < 0.1


def test_ranges_off_by_a_factor_are_learnt_as_the_scale() -> None:
    # The gain schedule's ranges read 2-3 times long on PX4's twin: the bearings' displacement
    # is then that factor too large, and the commanded accelerations (in true metres) tell.
    p = InertialParams(source="bearings_inertial", bearing_sigma_rad=math.radians(0.5))
    errs, _, filt = fly_filter(p, rho_factor=0.5, seconds=12.0)
    assert abs(float(filt.x[9]) - 2.0) < 0.25  # z = k e: k = 2
    # Measured 0.048 m/s RMS over the last 4 s (0.235 without the scale state).
    assert float(np.sqrt(np.mean(np.square(errs[-200:])))) < 0.1


def test_without_the_commanded_input_the_estimate_lags() -> None:
    p = InertialParams(source="bearings_inertial", bearing_sigma_rad=math.radians(0.5))
    errs, _, _ = fly_filter(p, use_input=False)
    assert max(errs) > 0.1  # the input is what makes the estimate (the test above: < 0.03)


def test_wrong_drag_in_the_model_costs_accuracy() -> None:
    right, _, _ = fly_filter(InertialParams(source="bearings_inertial", drag_per_s=1.0),
                             seconds=5.0)
    wrong, _, _ = fly_filter(InertialParams(source="bearings_inertial", drag_per_s=0.0),
                             seconds=5.0)
    assert max(wrong) > 2.0 * max(right)


def test_falls_back_to_the_reported_velocity() -> None:
    p = InertialParams(source="bearings_inertial")
    reported = np.array([0.3, -0.1, 0.05])
    u = bearings_at(np.array([0.1, 0.0, 0.0]))
    mask = np.ones(4, dtype=bool)
    # No acceleration sent yet: the reported velocity.
    f = InertialVelocity(p, HOME)
    np.testing.assert_array_equal(f.step(0.0, u, mask, RHO_HOME, (0.05 * RHO_HOME) ** 2,
                                         reported), reported)
    assert not bool(f.on) and f.state().startswith("reported (no acceleration")
    # Ranges not learnt (not started, or a 1-sigma as large as the estimate): reported.
    f.command(np.zeros(3), True)
    for var in (np.full(4, np.nan), RHO_HOME ** 2):
        g = InertialVelocity(p, HOME)
        g.command(np.zeros(3), True)
        np.testing.assert_array_equal(g.step(0.02, u, mask, RHO_HOME, var, reported), reported)
        assert not bool(g.on) and g.state().startswith("reported (bearings not measured")
    # One landmark only: not measured.
    g = InertialVelocity(p, HOME)
    g.command(np.zeros(3), True)
    one = np.array([True, False, False, False])
    np.testing.assert_array_equal(g.step(0.02, u, one, RHO_HOME, (0.05 * RHO_HOME) ** 2,
                                         reported), reported)
    # Far from home (a bearing 10 deg off its home one): not measured.
    far = bearings_at(np.array([3.0, 0.0, 0.0]))
    assert math.degrees(max(math.acos(min(1.0, float(x @ y))) for x, y in zip(far, HOME, strict=True))) > 6.0
    np.testing.assert_array_equal(g.step(0.04, far, mask, RHO_HOME, (0.05 * RHO_HOME) ** 2,
                                         reported), reported)
    # Measured: the filter runs and starts from the reported velocity, then a stop (no
    # acceleration sent) ends it.
    v = f.step(0.02, u, mask, RHO_HOME, (0.05 * RHO_HOME) ** 2, reported)
    assert bool(f.on) and f.state() == "bearings_inertial"
    np.testing.assert_allclose(v, reported)
    f.command(np.zeros(3), False)
    assert not bool(f.on)
    np.testing.assert_array_equal(f.velocity(reported), reported)


def test_it_stops_after_a_second_without_a_measurement() -> None:
    p = InertialParams(source="bearings_inertial")
    f = InertialVelocity(p, HOME)
    reported = np.array([0.1, 0.0, 0.0])
    mask = np.ones(4, dtype=bool)
    var = (0.05 * RHO_HOME) ** 2
    f.command(np.zeros(3), True)
    f.step(0.0, bearings_at(np.zeros(3)), mask, RHO_HOME, var, reported)
    assert bool(f.on)
    none = np.zeros(4, dtype=bool)
    t = 0.0
    while t < 0.98:
        t += 0.02
        f.command(np.zeros(3), True)
        f.step(t, bearings_at(np.zeros(3)), none, RHO_HOME, var, reported)
        assert bool(f.on)  # predicting through the gap
    for _ in range(3):
        t += 0.02
        f.command(np.zeros(3), True)
        f.step(t, bearings_at(np.zeros(3)), none, RHO_HOME, var, reported)
    assert not bool(f.on)


def test_the_gain_scale_follows_the_range_corrected_by_k() -> None:
    p = InertialParams(source="bearings_inertial")
    f = InertialVelocity(p, HOME)
    rho = np.full(4, 1.0 / 7.5)  # the schedule's ranges: 7.5 m
    mask = np.ones(4, dtype=bool)
    # Not running: the schedule's scale as it is.
    assert float(f.gain_scale(np.asarray(0.5), rho, mask, 15.0, 0.1)) == 0.5
    # Running settled with k = 2 (the ranges read twice long): 3.75 m of 15 m.
    f.on = np.asarray(True)
    f.x = np.zeros(10)
    f.x[9] = 2.0
    f.p = np.eye(10) * 0.05 ** 2
    assert float(f.gain_scale(np.asarray(0.5), rho, mask, 15.0, 0.1)) == 0.25
    assert float(f.gain_scale(np.asarray(0.5), rho, mask, 15.0, 0.3)) == 0.3  # the floor
    f.x[9] = 0.25  # the ranges read short: never above 1
    assert float(f.gain_scale(np.asarray(0.5), rho, mask, 15.0, 0.1)) == 1.0
    # Unsettled (1-sigma 0.3 m/s): as it is.
    f.p = np.eye(10) * 0.3 ** 2
    assert float(f.gain_scale(np.asarray(0.5), rho, mask, 15.0, 0.1)) == 0.5
