"""Control laws: the damped double integrator's limits, the unicycle law, the gimbal rule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.control import (
    DoubleIntegratorGains,
    axis_to_pitch_yaw,
    double_integrator_accel,
    gimbal_axis,
    pitch_yaw_to_axis,
    unicycle_command,
)

GAINS = DoubleIntegratorGains(accel_gain=3.0, damping_per_s=1.2, max_accel_m_s2=3.0,
                              max_speed_m_s=5.0)


def test_double_integrator_is_gain_times_field_minus_damping() -> None:
    f = np.array([0.2, -0.1, 0.05])
    v = np.array([0.5, 0.0, -0.2])
    np.testing.assert_allclose(double_integrator_accel(f, v, GAINS), 3.0 * f - 1.2 * v)


def test_double_integrator_clamps_the_norm() -> None:
    a = double_integrator_accel(np.array([1.0, 1.0, 0.0]), np.zeros(3), GAINS)
    assert np.linalg.norm(a) == pytest.approx(3.0)
    np.testing.assert_allclose(a / np.linalg.norm(a), np.array([1, 1, 0]) / math.sqrt(2))


def test_double_integrator_only_brakes_above_max_speed() -> None:
    v = np.array([6.0, 0.0, 0.0])
    a = double_integrator_accel(np.array([1.0, 1.0, 0.0]), v, GAINS)
    # The field pushes forward and sideways; above max speed only braking along -v remains.
    assert a[1] == pytest.approx(0.0) and a[2] == pytest.approx(0.0)
    assert a[0] <= 0.0
    a = double_integrator_accel(np.array([-1.0, 0.3, 0.0]), v, GAINS)
    assert a[0] < 0.0 and a[1] == pytest.approx(0.0)


def test_unicycle_speed_and_turn_rate_follow_the_paper() -> None:
    cmd = unicycle_command(np.array([0.0, 1.0]), heading_rad=0.0, cos_v_vstar=0.75, delta=-0.1,
                           psi_prev_rad=math.pi / 2 - 0.01, dt_s=0.1, k_v=1.0, k_w=2.0)
    assert cmd.speed_m_s == pytest.approx(math.sqrt(0.25) + 0.1)
    assert cmd.psi_rad == pytest.approx(math.pi / 2)
    assert cmd.turn_rate_rad_s == pytest.approx(-2.0 * (0.0 - math.pi / 2) + 0.01 / 0.1)


def test_gimbal_axis_is_the_mean_bearing() -> None:
    b = np.array([[1.0, 0, 0], [0, 1.0, 0]])
    np.testing.assert_allclose(gimbal_axis(b), np.array([1, 1, 0]) / math.sqrt(2))
    assert gimbal_axis(np.zeros((0, 3))) is None
    assert gimbal_axis(np.array([[1.0, 0, 0], [-1.0, 0, 0]])) is None


@pytest.mark.parametrize(("pitch", "yaw"), [(-0.5, 0.3), (-1.2, -2.5), (0.1, 3.0)])
def test_pitch_yaw_round_trip(pitch: float, yaw: float) -> None:
    axis = pitch_yaw_to_axis(pitch, yaw)
    assert np.linalg.norm(axis) == pytest.approx(1.0)
    p, y = axis_to_pitch_yaw(axis)
    assert (p, y) == pytest.approx((pitch, yaw))


def test_looking_down_is_negative_pitch() -> None:
    pitch, _ = axis_to_pitch_yaw(np.array([0.0, 0.0, 1.0]))
    assert pitch == pytest.approx(-math.pi / 2)


# Edges found by mutants that survived the tests above.


def test_double_integrator_above_max_speed_keeps_exactly_the_braking_component() -> None:
    v = np.array([4.0, 3.0, 0.0])  # 5.0001 m/s after the scaling below: just above the limit
    v = v * (5.0001 / 5.0)
    f = np.array([-0.4, 0.1, 0.2])
    raw = 3.0 * f - 1.2 * v
    along = float(raw @ v) / float(np.linalg.norm(v))
    loose = DoubleIntegratorGains(accel_gain=3.0, damping_per_s=1.2, max_accel_m_s2=50.0,
                                  max_speed_m_s=5.0)  # no norm clamp in the way
    np.testing.assert_allclose(double_integrator_accel(f, v, loose),
                               along * v / np.linalg.norm(v), atol=1e-12)
    assert along < 0.0


def test_double_integrator_computes_in_double_precision() -> None:
    f32 = np.array([0.1, -0.2, 0.3], dtype=np.float32)
    v32 = np.array([0.3, 0.1, -0.2], dtype=np.float32)
    got = double_integrator_accel(f32, v32, GAINS)
    want = double_integrator_accel(f32.astype(np.float64), v32.astype(np.float64), GAINS)
    np.testing.assert_array_equal(got, want)


def test_unicycle_defaults_and_a_zero_field() -> None:
    """Defaults k_v = 1, k_w = 2 (the paper's Fig. 3b); where f° is zero psi keeps its last
    value (or the heading at the start), and dpsi is zero at the start or for dt <= 0."""
    zero = np.zeros(2)
    cmd = unicycle_command(zero, heading_rad=0.3, cos_v_vstar=0.75, delta=0.1,
                           psi_prev_rad=None, dt_s=0.1)
    assert cmd.psi_rad == 0.3 and cmd.turn_rate_rad_s == 0.0
    assert cmd.speed_m_s == pytest.approx(0.5 + 0.1)
    held = unicycle_command(zero, heading_rad=0.3, cos_v_vstar=1.0, delta=0.0,
                            psi_prev_rad=1.0, dt_s=0.1)
    assert held.psi_rad == 1.0
    assert held.turn_rate_rad_s == pytest.approx(-2.0 * (0.3 - 1.0))
    no_dt = unicycle_command(np.array([0.0, 1.0]), heading_rad=0.0, cos_v_vstar=1.0, delta=0.0,
                             psi_prev_rad=1.0, dt_s=0.0)
    assert no_dt.turn_rate_rad_s == pytest.approx(-2.0 * (0.0 - math.pi / 2))


def test_gimbal_axis_of_one_bearing_is_that_bearing_in_double() -> None:
    one = np.array([[0.6, 0.0, 0.8]], dtype=np.float32)
    axis = gimbal_axis(one)
    assert axis is not None and axis.dtype == np.float64
    np.testing.assert_allclose(axis, one[0].astype(np.float64) / np.linalg.norm(one[0]))


def test_double_integrator_above_max_speed_never_accelerates_along_v() -> None:
    v = np.array([5.0001, 0.0, 0.0])
    f = np.array([2.5, 0.0, 0.0])  # 3 f - 1.2 v = 1.5 along v: forward, so nothing is kept
    np.testing.assert_array_equal(double_integrator_accel(f, v, GAINS), 0.0)
