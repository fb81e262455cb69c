"""HomingLaw.step on hand-made bearings: when there is a field, what the setpoint is, and the
integral action (issue 10) step by step: I advances by f dt inside the zone, frozen outside it
or with a landmark missing, capped, dt clamped, reset without a field.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from companion.core.control import DoubleIntegratorGains
from companion.core.field import navigation_field
from companion.core.homing import (
    MAX_INTEGRAL_STEP_S,
    HomingLaw,
    HomingParams,
    IntegralParams,
)
from companion.core.types import TrackedBearings

IDS = ("A", "B", "C")
HOME = np.array([[0.5, 0.0, 0.866], [-0.25, 0.433, 0.866], [-0.25, -0.433, 0.866]])
HOME /= np.linalg.norm(HOME, axis=1, keepdims=True)
GAINS = DoubleIntegratorGains(accel_gain=3.0, damping_per_s=1.2, max_accel_m_s2=50.0,
                              max_speed_m_s=50.0)


def params(**kw: object) -> HomingParams:
    base = HomingParams(landmark_ids=IDS, home_bearings=HOME, fov_rad=math.radians(100.0),
                        eps=0.05, gains=GAINS, integral=IntegralParams(time_s=0.0))
    return replace(base, **kw)  # type: ignore[arg-type]


def near(scale: float) -> np.ndarray:
    """Bearings a little off home (a small rotation about x, times ``scale``)."""
    a = 0.02 * scale
    rot = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(a), -math.sin(a)],
                    [0.0, math.sin(a), math.cos(a)]])
    u: np.ndarray = HOME @ rot.T
    return u


def tracked(t: float, u: np.ndarray, ids: tuple[str, ...] = IDS) -> TrackedBearings:
    rows = [IDS.index(i) for i in ids]
    return TrackedBearings(stamp_s=t, landmark_ids=ids, bearings_ned=u[rows])


def test_law_setpoint_is_the_damped_double_integrator_on_the_field() -> None:
    law = HomingLaw(params(tangential_gain=0.5))
    u, vel = near(3.0), np.array([0.3, -0.2, 0.1])

    hs = law.step(tracked(1.0, u), vel)

    want = navigation_field(u, HOME, 0.05, "linear", "mean", 0.01, tangential_gain=0.5)
    assert hs.field is not None and hs.accel_ned_m_s2 is not None
    np.testing.assert_allclose(hs.field.f, want.f, atol=1e-15)
    np.testing.assert_allclose(hs.accel_ned_m_s2, 3.0 * want.f - 1.2 * vel, atol=1e-14)
    assert hs.fov_margin_deg == pytest.approx(100.0 - math.degrees(want.max_pair_angle_rad))
    assert hs.all_visible and hs.visible_ids == IDS and hs.integral_accel_m_s2 is None


def test_law_with_two_of_three_landmarks_flies_on_them() -> None:
    hs = HomingLaw(params()).step(tracked(1.0, near(3.0), ("A", "C")), np.zeros(3))
    assert hs.field is not None and hs.accel_ned_m_s2 is not None
    assert hs.visible_ids == ("A", "C") and not hs.all_visible and not hs.arrival_condition


@pytest.mark.parametrize("ids", [("A",), ()])
def test_law_without_two_landmarks_has_no_field_and_says_so(ids: tuple[str, ...]) -> None:
    law = HomingLaw(params())
    for n in range(60):  # past the acquisition window: the gimbal aim is given
        hs = law.step(tracked(n * 0.02, near(1.0), ids), np.zeros(3))
    assert (hs.field, hs.accel_ned_m_s2, hs.fov_margin_deg) == (None, None, None)
    assert hs.all_visible is False and hs.arrival_condition is False
    assert (hs.gimbal_axis_ned is not None) is bool(ids)


def test_law_with_two_landmarks_of_one_home_bearing_has_no_field() -> None:
    home = HOME.copy()
    home[1] = home[0]
    law = HomingLaw(params(home_bearings=home))
    hs = law.step(tracked(0.0, near(1.0), ("A", "B")), np.zeros(3))
    assert hs.field is None and hs.accel_ned_m_s2 is None


def integral_law(**kw: float) -> HomingLaw:
    ip = IntegralParams(**{"time_s": 4.0, "max_accel_m_s2": 0.6, "zone": 0.15, **kw})
    return HomingLaw(params(integral=ip))


def test_integral_advances_by_f_dt_inside_the_zone() -> None:
    law = integral_law()
    u = near(1.0)
    steps = [law.step(tracked(n * 0.02, u), np.zeros(3)) for n in range(11)]
    f = steps[0].field.f if steps[0].field is not None else None
    assert f is not None and float(np.linalg.norm(f)) < 0.15
    # The first step only starts the clock; then 10 steps of 0.02 s: I = 0.2 f.
    np.testing.assert_allclose(steps[0].integral_accel_m_s2, 0.0, atol=1e-15)
    np.testing.assert_allclose(steps[-1].integral_accel_m_s2, 3.0 * 0.2 * f / 4.0, rtol=1e-12)
    np.testing.assert_allclose(steps[-1].accel_ned_m_s2, 3.0 * (f + 0.2 * f / 4.0), rtol=1e-12)


def test_integral_is_frozen_outside_the_zone_and_without_every_landmark() -> None:
    law = integral_law(zone=0.01)
    for n in range(5):
        hs = law.step(tracked(n * 0.02, near(1.0)), np.zeros(3))  # |f| above 0.01
    np.testing.assert_allclose(hs.integral_accel_m_s2, 0.0, atol=1e-15)
    law = integral_law()
    for n in range(5):
        hs = law.step(tracked(n * 0.02, near(1.0), ("A", "B")), np.zeros(3))
    np.testing.assert_allclose(hs.integral_accel_m_s2, 0.0, atol=1e-15)


def test_integral_dt_is_clamped_and_never_negative() -> None:
    law = integral_law()
    u = near(1.0)
    first = law.step(tracked(0.0, u), np.zeros(3))
    gap = law.step(tracked(5.0, u), np.zeros(3))  # a 5 s gap counts as MAX_INTEGRAL_STEP_S
    back = law.step(tracked(4.0, u), np.zeros(3))  # time going back adds nothing
    assert first.field is not None
    f = first.field.f
    np.testing.assert_allclose(gap.integral_accel_m_s2, 3.0 * MAX_INTEGRAL_STEP_S * f / 4.0,
                               rtol=1e-12)
    np.testing.assert_allclose(back.integral_accel_m_s2, gap.integral_accel_m_s2, rtol=1e-12)


def test_integral_is_capped_at_max_accel() -> None:
    law = integral_law(max_accel_m_s2=0.01)
    for n in range(200):
        hs = law.step(tracked(n * 0.02, near(1.0)), np.zeros(3))
    assert hs.integral_accel_m_s2 is not None and hs.field is not None
    assert float(np.linalg.norm(hs.integral_accel_m_s2)) == pytest.approx(0.01, rel=1e-9)
    direction = hs.integral_accel_m_s2 / np.linalg.norm(hs.integral_accel_m_s2)
    np.testing.assert_allclose(direction, hs.field.f / np.linalg.norm(hs.field.f), atol=1e-9)


def test_integral_resets_when_the_field_goes() -> None:
    law = integral_law()
    u = near(1.0)
    for n in range(10):
        law.step(tracked(n * 0.02, u), np.zeros(3))
    law.step(tracked(0.2, u, ("A",)), np.zeros(3))
    after = [law.step(tracked(0.22 + n * 0.02, u), np.zeros(3)) for n in range(2)]
    np.testing.assert_allclose(after[0].integral_accel_m_s2, 0.0, atol=1e-15)
    assert after[1].field is not None
    np.testing.assert_allclose(after[1].integral_accel_m_s2,
                               3.0 * 0.02 * after[1].field.f / 4.0, rtol=1e-9)
    law.reset_integral()
    np.testing.assert_allclose(law.step(tracked(1.0, u), np.zeros(3)).integral_accel_m_s2, 0.0,
                               atol=1e-15)


def test_law_skips_rows_of_ids_outside_the_mission() -> None:
    law, u = HomingLaw(params()), near(3.0)
    mixed = TrackedBearings(stamp_s=1.0, landmark_ids=("A", "X", "B", "C"),
                            bearings_ned=np.vstack([u[0], [0.0, 1.0, 0.0], u[1], u[2]]))
    got = law.step(mixed, np.zeros(3))
    want = HomingLaw(params()).step(tracked(1.0, u), np.zeros(3))
    assert got.field is not None and want.field is not None and got.visible_ids == IDS
    np.testing.assert_array_equal(got.field.f, want.field.f)
