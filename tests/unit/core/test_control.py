"""Control laws: the damped double integrator's limits, the unicycle law, the gimbal rule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.control import (
    DoubleIntegratorGains,
    VelocityReference,
    axis_to_pitch_yaw,
    double_integrator_accel,
    double_integrator_accel_batch,
    gimbal_axis,
    gimbal_axis_batch,
    pitch_yaw_to_axis,
    unicycle_command,
    unicycle_command_batch,
    unicycle_from_field,
    wrap_angle,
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


# --- The batched forms (the batched engine's one implementation), the velocity reference and
# eq. (unicycle) from the field's terms: what the mutation run (tests/mutation) found reached
# by no unit test once the 140 s engine-equality test left its selection.


def test_double_integrator_batch_with_per_episode_gains_equals_each_episode() -> None:
    rng = np.random.default_rng(0)
    for n in (5, 40):  # both batchops paths
        f = rng.normal(size=(n, 3))
        v = rng.normal(size=(n, 3)) * 4.0
        gains = [DoubleIntegratorGains(*rng.uniform([1, 0.5, 0.5, 1], [4, 2, 3, 5]))
                 for _ in range(n)]
        col = {name: np.array([getattr(g, name) for g in gains])
               for name in ("accel_gain", "damping_per_s", "max_accel_m_s2", "max_speed_m_s")}

        got = double_integrator_accel_batch(f, v, col["accel_gain"], col["damping_per_s"],
                                            col["max_accel_m_s2"], col["max_speed_m_s"])

        for e, g in enumerate(gains):
            raw = g.accel_gain * f[e] - g.damping_per_s * v[e]
            speed = float(np.linalg.norm(v[e]))
            if speed > g.max_speed_m_s:  # only the braking component along -v (section IV-D)
                raw = min(float(raw @ v[e]) / speed, 0.0) * v[e] / speed
            norm = float(np.linalg.norm(raw))
            want = raw * g.max_accel_m_s2 / norm if norm > g.max_accel_m_s2 else raw
            np.testing.assert_allclose(got[e], want, rtol=0, atol=1e-12)
            np.testing.assert_array_equal(got[e], double_integrator_accel(f[e], v[e], g))


def test_double_integrator_batch_in_the_plane() -> None:
    got = double_integrator_accel_batch(np.array([[1.0, 0.0], [0.0, 0.1]]),
                                        np.array([[0.0, 0.0], [0.0, 0.0]]), 3.0, 1.0, 2.0, 5.0)

    np.testing.assert_allclose(got, [[2.0, 0.0], [0.0, 0.3]])


def test_velocity_reference_starts_from_the_reported_velocity_and_integrates() -> None:
    ref = VelocityReference()
    assert ref.velocity_m_s is None

    start = ref.start(np.array([1, 2, 3]))
    again = ref.start(np.array([9.0, 9.0, 9.0]))  # only the first call after reset counts
    after = ref.advance(np.array([1.0, -1.0, 0.5]), 0.1)

    assert start.dtype == np.float64 and start.tolist() == [1.0, 2.0, 3.0]
    assert again.tolist() == [1.0, 2.0, 3.0]
    np.testing.assert_allclose(after, [1.1, 1.9, 3.05])
    np.testing.assert_allclose(ref.velocity_m_s, [1.1, 1.9, 3.05])


def test_velocity_reference_step_is_clipped_to_0_to_0_2_s() -> None:
    ref = VelocityReference()
    ref.start(np.zeros(3))

    np.testing.assert_allclose(ref.advance(np.array([1.0, 0.0, 0.0]), 5.0), [0.2, 0.0, 0.0])
    np.testing.assert_allclose(ref.advance(np.array([1.0, 0.0, 0.0]), -1.0), [0.2, 0.0, 0.0])
    np.testing.assert_allclose(ref.advance(np.array([1.0, 0.0, 0.0]), 0.2), [0.4, 0.0, 0.0])


def test_velocity_reference_reset_and_advance_before_start() -> None:
    ref = VelocityReference()
    ref.start(np.ones(3))
    ref.reset()

    assert ref.velocity_m_s is None
    with pytest.raises(ValueError, match=r"^VelocityReference\.advance before start$"):
        ref.advance(np.ones(3), 0.1)
    assert ref.start(np.array([0.0, 0.5, 0.0])).tolist() == [0.0, 0.5, 0.0]


def test_wrap_angle_to_minus_pi_pi() -> None:
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-3 * math.pi / 2) == pytest.approx(math.pi / 2)
    assert wrap_angle(0.5) == pytest.approx(0.5)
    assert wrap_angle(math.pi) == pytest.approx(math.pi)


def test_unicycle_batch_equals_the_paper_per_episode() -> None:
    rng = np.random.default_rng(1)
    for n in (5, 40):
        f = rng.normal(size=(n, 2))
        f[0] = 0.0  # no field: psi keeps the last value
        f_unit = f / np.where(np.linalg.norm(f, axis=1, keepdims=True) > 0,
                              np.linalg.norm(f, axis=1, keepdims=True), 1.0)
        heading = rng.uniform(-math.pi, math.pi, n)
        cos_vv = rng.uniform(0.5, 1.0, n)
        delta = rng.normal(size=n) * 0.1
        prev = rng.uniform(-math.pi, math.pi, n)
        prev[1] = math.nan  # the start
        k_v, k_w = rng.uniform(0.5, 2.0, n), rng.uniform(1.0, 3.0, n)

        speed, omega, psi = unicycle_command_batch(f_unit, heading, cos_vv, delta, prev, 0.1,
                                                   k_v, k_w)

        for e in range(n):
            # eq. (unicycle): psi the heading of f°, dpsi by finite difference
            want_psi = (math.atan2(f_unit[e, 1], f_unit[e, 0]) if np.any(f_unit[e])
                        else heading[e] if math.isnan(prev[e]) else prev[e])
            d_psi = 0.0 if math.isnan(prev[e]) else wrap_angle(want_psi - prev[e]) / 0.1
            assert psi[e] == pytest.approx(want_psi, abs=1e-12)
            assert speed[e] == pytest.approx(k_v[e] * (math.sqrt(1 - cos_vv[e]) + abs(delta[e])),
                                             abs=1e-12)
            assert omega[e] == pytest.approx(-k_w[e] * wrap_angle(heading[e] - want_psi) + d_psi,
                                             abs=1e-9)


def test_unicycle_from_field_normalises_f_and_takes_the_field_terms() -> None:
    f = np.array([[0.0, 2.0], [1e-13, 0.0], [3.0, 4.0]])
    v = np.array([[1.0, 0.0], [0.6, 0.8], [0.0, 1.0]])
    v_star = np.array([[0.6, 0.8], [0.6, 0.8], [0.0, 1.0]])
    delta = np.array([-0.1, 0.2, 0.0])
    heading = np.array([0.0, 0.5, 1.0])
    prev = np.array([math.nan, 0.25, math.nan])

    speed, omega, psi = unicycle_from_field(f, v, v_star, delta, heading, prev, 0.1, 1.5, 2.0)

    # f° is (0, 1); a field of 1e-13 counts as zero (psi keeps 0.25); (3, 4) -> (0.6, 0.8).
    np.testing.assert_allclose(psi, [math.pi / 2, 0.25, math.atan2(4, 3)], atol=1e-12)
    np.testing.assert_allclose(speed, [1.5 * (math.sqrt(1 - 0.6) + 0.1),
                                       1.5 * (math.sqrt(1 - 1.0) + 0.2), 0.0], atol=1e-7)
    np.testing.assert_allclose(omega, [-2.0 * (0.0 - math.pi / 2), -2.0 * (0.5 - 0.25),
                                       -2.0 * (1.0 - math.atan2(4, 3))], atol=1e-12)


def test_gimbal_axis_batch_with_a_mask() -> None:
    b = np.array([[[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]],
                  [[1.0, 0, 0], [-1.0, 0, 0], [0, 0, 1.0]],
                  [[0, 0, 1.0], [0, 1.0, 0], [1.0, 0, 0]]])
    mask = np.array([[True, True, False], [True, True, False], [False, False, False]])

    axis, ok = gimbal_axis_batch(b, mask)
    all_axis, all_ok = gimbal_axis_batch(b)

    np.testing.assert_allclose(axis[0], np.array([1.0, 1.0, 0.0]) / math.sqrt(2))
    assert ok.tolist() == [True, False, False]
    np.testing.assert_array_equal(axis[1:], 0.0)
    np.testing.assert_allclose(all_axis, [np.ones(3) / math.sqrt(3), [0.0, 0.0, 1.0],
                                          np.ones(3) / math.sqrt(3)])
    assert all_ok.tolist() == [True, True, True]


def test_gimbal_axis_batch_many_episodes_and_a_sum_below_1e_9() -> None:
    rng = np.random.default_rng(2)
    b = rng.normal(size=(40, 3, 3))
    b[5, 1] = -b[5, 0] + 1e-10  # rows 0 and 1 cancel to 1e-10 with the mask below
    mask = np.ones((40, 3), dtype=bool)
    mask[5, 2] = False

    axis, ok = gimbal_axis_batch(b, mask)

    assert not ok[5] and ok.sum() == 39
    for e in range(40):
        if e != 5:
            s = b[e][mask[e]].sum(axis=0)
            np.testing.assert_allclose(axis[e], s / np.linalg.norm(s), atol=1e-12)


# --- Survivors of the mutmut 3 run of 2026-12-16 (tests/mutation/equivalent.md lists the rest).


def test_double_integrator_at_exactly_max_speed_still_accelerates() -> None:
    """"Above max_speed only braking": at exactly 5 m/s (|(3, 4, 0)| = 5 in floats) the
    command is the plain law, a = 3 f - 1.2 v, forward component included."""
    loose = DoubleIntegratorGains(accel_gain=3.0, damping_per_s=1.2, max_accel_m_s2=50.0,
                                  max_speed_m_s=5.0)
    a = double_integrator_accel(np.array([1.0, 1.0, 0.0]), np.array([3.0, 4.0, 0.0]), loose)
    # 3 (1, 1, 0) - 1.2 (3, 4, 0) = (-0.6, -1.8, 0); braking only would give (-1.08, -1.44, 0)
    np.testing.assert_allclose(a, [-0.6, -1.8, 0.0], atol=1e-12)


def test_double_integrator_above_max_speed_in_double_for_a_float32_velocity() -> None:
    """The speed and the braking projection are computed in double from a float32 velocity:
    the same command, bit for bit, as for that velocity converted to float64."""
    v32 = np.array([[4.9, 1.3, -0.7], [-3.1, 4.1, 0.9], [3.2, -3.9, 0.3]], dtype=np.float32)
    f = np.array([[-0.4, 0.1, 0.2], [0.3, -0.5, 0.1], [0.2, 0.2, 0.2]])
    got = double_integrator_accel_batch(f, v32, 3.0, 1.2, 50.0, 5.0)
    want = double_integrator_accel_batch(f, v32.astype(np.float64), 3.0, 1.2, 50.0, 5.0)
    assert np.all(np.linalg.norm(v32.astype(np.float64), axis=1) > 5.0)  # all braking-only
    np.testing.assert_array_equal(got, want)


def test_gimbal_axis_batch_computes_in_double_for_float32_bearings() -> None:
    b32 = np.array([[[0.6, 0.0, 0.8], [0.0, 0.6, 0.8]], [[0.3, 0.9, 0.1], [0.7, 0.1, 0.7]]],
                   dtype=np.float32)
    for mask in (None, np.array([[True, True], [True, False]])):
        axis, ok = gimbal_axis_batch(b32, mask)
        want, want_ok = gimbal_axis_batch(b32.astype(np.float64), mask)
        assert axis.dtype == np.float64 and ok.tolist() == want_ok.tolist() == [True, True]
        np.testing.assert_array_equal(axis, want)
    s = b32[0].astype(np.float64).sum(axis=0)  # the mean bearing, by hand
    np.testing.assert_allclose(gimbal_axis_batch(b32)[0][0], s / np.linalg.norm(s), atol=1e-15)


def test_unicycle_command_passes_its_turn_gain_and_computes_psi_in_double() -> None:
    f32 = np.array([0.6, 0.8], dtype=np.float32)  # 0.6 and 0.8 are not floats of 24 bits
    cmd = unicycle_command(f32, heading_rad=0.5, cos_v_vstar=0.91, delta=0.2, psi_prev_rad=None,
                           dt_s=0.1, k_v=2.0, k_w=3.0)
    psi = math.atan2(float(f32[1]), float(f32[0]))  # the heading of f° in double
    assert cmd.psi_rad == pytest.approx(psi, abs=1e-15)
    assert cmd.turn_rate_rad_s == pytest.approx(-3.0 * (0.5 - psi), abs=1e-14)  # no dpsi at start
    assert cmd.speed_m_s == pytest.approx(2.0 * (0.3 + 0.2))


def test_unicycle_command_batch_defaults_are_k_v_1_and_k_w_2() -> None:
    speed, omega, psi = unicycle_command_batch(np.array([[0.0, 1.0]]), np.array([0.0]),
                                               np.array([0.75]), np.array([-0.1]),
                                               np.array([math.pi / 2 - 0.01]), 0.1)
    assert psi.tolist() == pytest.approx([math.pi / 2])
    assert speed.tolist() == pytest.approx([1.0 * (0.5 + 0.1)])
    assert omega.tolist() == pytest.approx([-2.0 * (0.0 - math.pi / 2) + 0.01 / 0.1])


def test_unicycle_from_field_of_norm_below_one_and_its_turn_gain() -> None:
    """A field of norm 0.5 (the field's norm is about 1.4 at most, often below 1) has a
    heading; k_w = 3 reaches the law."""
    speed, omega, psi = unicycle_from_field(np.array([[0.3, 0.4]]), np.array([[1.0, 0.0]]),
                                            np.array([[1.0, 0.0]]), np.array([0.0]),
                                            np.array([0.2]), np.array([math.nan]), 0.1, 1.0, 3.0)
    assert psi.tolist() == pytest.approx([math.atan2(4.0, 3.0)], abs=1e-15)
    assert omega.tolist() == pytest.approx([-3.0 * (0.2 - math.atan2(4.0, 3.0))], abs=1e-14)
    assert speed.tolist() == [0.0]  # v = v*, delta 0
