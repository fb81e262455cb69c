"""The gain schedule (companion.core.gain_schedule): range from parallax, the scale, the hold.

The bearings, their rates and the ranges are computed here from landmark positions and a
straight-line motion (u = (L - x) / |L - x|, u' = -(w - u (u . w)) / r), independently of
the code under test, which sees only the bearings, the rates and the reported velocity.

Tolerances: with exact rates (sigma 1e-4 rad/s, a 0.05 s lag so the lag observers settle in
a few ticks) the inverse-range filter converges to the true 1 / r but lags a range that
changes while it moves (it predicts along the motion, and the first ticks' observers were
not settled); 3 % of the range covers that at 1.5 m/s over 3 s of flight (measured 0.2-1 %).
The still tests compare exact values: the hold changes nothing, not even the last bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.control import DoubleIntegratorGains
from companion.core.gain_schedule import (
    GainScheduleParams,
    RangeGainSchedule,
    scale_from_rho,
    scaled_gains,
)
from companion.core.tracking import Tracker, make_tracker
from companion.core.types import BearingFrame, Detection, TrackedBearings

IDS = ("A", "B", "C")
LANDMARKS = np.array([[3.0, -2.0, 0.0], [2.5, 2.5, 0.0], [-1.0, 0.5, 0.0]])
RATE_HZ = 50.0


def tracked_at(t: float, position: np.ndarray, velocity: np.ndarray) -> TrackedBearings:
    """The exact bearings and rates at ``position`` moving at ``velocity`` (module docstring)."""
    d = LANDMARKS - position
    r = np.linalg.norm(d, axis=1)
    u = d / r[:, None]
    rates = -(velocity[None, :] - u * (u @ velocity)[:, None]) / r[:, None]
    return TrackedBearings(stamp_s=t, landmark_ids=IDS, bearings_ned=u, rates_ned=rates,
                           rate_sigma=np.full(3, 1e-4), rate_lag_s=np.full(3, 0.05))


def harmonic_range(position: np.ndarray) -> float:
    """1 / mean(1 / r): the range the field's slope goes with (the schedule's r)."""
    r = np.linalg.norm(LANDMARKS - position, axis=1)
    return float(1.0 / np.mean(1.0 / r))


def fly(schedule: RangeGainSchedule, start: np.ndarray, velocity: np.ndarray, seconds: float,
        t0: float = 0.0, reported: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """Move in a straight line, stepping the schedule at 50 Hz; (end position, end time).
    ``reported``: the velocity the autopilot reports (default: the true one)."""
    n = round(seconds * RATE_HZ)
    x = start.copy()
    t = t0
    for _ in range(n):
        schedule.step_tracked(tracked_at(t, x, velocity),
                              velocity if reported is None else reported)
        x = x + velocity / RATE_HZ
        t += 1.0 / RATE_HZ
    return x, t


def params(**kw: float) -> GainScheduleParams:
    return GainScheduleParams(mode="range", **kw)  # type: ignore[arg-type]


def test_the_range_from_parallax_is_the_geometry_s() -> None:
    schedule = RangeGainSchedule(params(reference_range_m=10.0), IDS, 3)
    start = np.array([-6.0, -4.0, -7.0])
    w = np.array([1.2, 0.9, 0.3])
    end, _ = fly(schedule, start, w, 3.0)
    # The last step's position (fly advances after stepping).
    last = end - w / RATE_HZ
    truth = harmonic_range(last)
    assert schedule.range_m() == pytest.approx(truth, rel=0.03)
    expect = min(1.0, max(0.1, truth / 10.0))
    assert float(schedule.scale) == pytest.approx(expect, rel=0.03)
    assert expect < 0.9  # the geometry is close enough for the schedule to act


def test_landmarks_beyond_the_reference_fly_the_mission_s_gains() -> None:
    schedule = RangeGainSchedule(params(reference_range_m=2.0), IDS, 3)
    fly(schedule, np.array([-9.0, -8.0, -9.0]), np.array([1.0, 0.8, 0.2]), 2.0)
    assert harmonic_range(np.array([-7.0, -6.4, -8.6])) > 4.0
    assert float(schedule.scale) == 1.0


def test_the_floor_holds_when_the_landmarks_are_very_close() -> None:
    schedule = RangeGainSchedule(params(reference_range_m=50.0, min_scale=0.4), IDS, 3)
    fly(schedule, np.array([-6.0, -4.0, -7.0]), np.array([1.2, 0.9, 0.3]), 3.0)
    assert float(schedule.scale) == 0.4  # r about 5 m, r / r_ref about 0.1 < the floor


def test_before_any_parallax_the_gains_are_the_mission_s() -> None:
    schedule = RangeGainSchedule(params(reference_range_m=10.0), IDS, 3)
    # Hovering still 4 m from the landmarks: nothing to learn the range from.
    fly(schedule, np.array([0.5, 0.5, -4.0]), np.zeros(3), 10.0)
    assert float(schedule.scale) == 1.0
    assert schedule.range_m() == pytest.approx(10.0)


@pytest.mark.parametrize("bias", [np.zeros(3), np.array([0.1, -0.05, 0.08]),
                                  np.array([0.25, 0.0, 0.0])])
def test_a_still_vehicle_holds_its_last_estimate(bias: np.ndarray) -> None:
    """Learn the range on the approach, then hover 20 s with the report at the velocity
    estimate's bias (true velocity 0, so the bearings do not move): the estimate and the
    scale stay exactly where the approach left them, finite and inside [floor, 1]."""
    schedule = RangeGainSchedule(params(reference_range_m=10.0), IDS, 3)
    end, t = fly(schedule, np.array([-6.0, -4.0, -7.0]), np.array([1.2, 0.9, 0.3]), 3.0)
    rho, scale = schedule.rho.copy(), float(schedule.scale)
    fly(schedule, end, np.zeros(3), 20.0, t0=t, reported=bias)
    assert np.array_equal(schedule.rho, rho)
    assert float(schedule.scale) == scale
    assert 0.1 <= scale <= 1.0 and math.isfinite(scale)


def test_a_lost_landmark_keeps_the_scale_and_no_landmark_holds_it() -> None:
    schedule = RangeGainSchedule(params(reference_range_m=10.0), IDS, 3)
    end, t = fly(schedule, np.array([-6.0, -4.0, -7.0]), np.array([1.2, 0.9, 0.3]), 3.0)
    scale = float(schedule.scale)
    out = schedule.step_tracked(TrackedBearings(stamp_s=t, landmark_ids=()), np.zeros(3))
    assert out == scale
    seen = tracked_at(t + 0.02, end, np.zeros(3))
    one = TrackedBearings(stamp_s=t + 0.02, landmark_ids=("B",),
                          bearings_ned=seen.bearings_ned[1:2], rates_ned=seen.rates_ned[1:2],
                          rate_sigma=seen.rate_sigma[1:2], rate_lag_s=seen.rate_lag_s[1:2])
    r_b = float(np.linalg.norm(LANDMARKS[1] - end))
    assert schedule.step_tracked(one, np.zeros(3)) == pytest.approx(min(1.0, r_b / 10.0),
                                                                    rel=0.05)


def test_scale_from_rho_is_the_clamped_ratio() -> None:
    rho = np.array([[0.5, 0.25, np.nan], [0.01, 0.02, 0.03], [np.nan, np.nan, np.nan]])
    mask = np.array([[True, True, True], [True, True, False], [True, True, True]])
    prev = np.array([0.7, 0.7, 0.7])
    out = scale_from_rho(rho, mask, 10.0, 0.2, prev)
    # Row 0: mean rho 0.375 -> r 2.67 m -> 0.267; row 1: mean 0.015 -> 66.7 m -> capped at 1;
    # row 2: nothing started -> the previous scale.
    assert out == pytest.approx([1.0 / 0.375 / 10.0, 1.0, 0.7])
    assert scale_from_rho(np.array([[1.0]]), np.array([[True]]), 10.0, 0.2,
                          np.ones(1))[0] == 0.2  # 1 m away: below the floor
    zero = scale_from_rho(np.array([[0.0]]), np.array([[True]]), 10.0, 0.2, np.ones(1))[0]
    assert zero == 1.0  # an infinite range: the mission's gains, no division by zero


def test_scaled_gains_scale_the_gain_and_keep_the_damping_and_limits() -> None:
    g = DoubleIntegratorGains(accel_gain=20.0, damping_per_s=4.0, max_accel_m_s2=3.0,
                              max_speed_m_s=5.0)
    s = scaled_gains(g, 0.25)
    assert (s.accel_gain, s.damping_per_s, s.max_accel_m_s2, s.max_speed_m_s) == (
        5.0, 4.0, 3.0, 5.0)
    assert scaled_gains(g, 1.0) is g


def test_the_batched_schedule_is_each_vehicle_s() -> None:
    """Two vehicles in one (2,) schedule give the scales of two one-vehicle schedules, and
    ``take`` keeps a vehicle's state."""
    starts = [np.array([-6.0, -4.0, -7.0]), np.array([8.0, 6.0, -12.0])]
    ws = [np.array([1.2, 0.9, 0.3]), np.array([-0.8, -0.4, 0.6])]
    singles = [RangeGainSchedule(params(reference_range_m=12.0), IDS, 3) for _ in starts]
    both = RangeGainSchedule(params(reference_range_m=12.0), IDS, 3, shape=(2,))
    xs = [s.copy() for s in starts]
    for n in range(100):
        t = n / RATE_HZ
        tr = [tracked_at(t, x, w) for x, w in zip(xs, ws, strict=True)]
        expect = [one.step_tracked(a, w) for one, a, w in zip(singles, tr, ws, strict=True)]
        got = both.step(t, np.stack([a.bearings_ned for a in tr]),
                        np.stack([a.rates_ned for a in tr]),  # type: ignore[misc]
                        np.stack([a.rate_sigma for a in tr]),  # type: ignore[misc]
                        np.stack([a.rate_lag_s for a in tr]),  # type: ignore[misc]
                        np.ones((2, 3), dtype=bool), np.stack(ws))
        assert got == pytest.approx(expect, rel=1e-12)
        xs = [x + w / RATE_HZ for x, w in zip(xs, ws, strict=True)]
    assert 0.1 < expect[0] < 1.0 and expect[0] != expect[1]
    both.take(np.array([1]))
    assert both.scale == pytest.approx([expect[1]], rel=1e-12)


def test_the_law_flies_the_scaled_gain_on_the_same_field() -> None:
    """HomingLaw.step(gain_scale=s): a = s K (f + I / T_i) - c v, the field and the damping as
    without; the integral's cap on s K (|s K I / T_i| <= its max_accel)."""
    from companion.core.field import navigation_field  # noqa: PLC0415
    from companion.core.homing import HomingLaw, HomingParams, IntegralParams  # noqa: PLC0415

    home = LANDMARKS / np.linalg.norm(LANDMARKS, axis=1)[:, None]  # from the origin
    gains = DoubleIntegratorGains(accel_gain=20.0, damping_per_s=4.0, max_accel_m_s2=50.0)
    p = HomingParams(landmark_ids=IDS, home_bearings=home, fov_rad=math.radians(170.0),
                     eps=0.05, gains=gains, integral=IntegralParams(time_s=0.0))
    x = np.array([0.3, -0.2, -0.4])
    tr = tracked_at(0.0, x, np.zeros(3))
    v = np.array([0.2, -0.1, 0.05])
    f = navigation_field(tr.bearings_ned, home, p.eps, p.terminal, p.range_proxy,
                         p.guard_margin, tangential_gain=p.tangential_gain).f
    a = HomingLaw(p).step(tr, v, gain_scale=0.25).accel_ned_m_s2
    assert a == pytest.approx(0.25 * 20.0 * f - 4.0 * v, rel=1e-12, abs=1e-12)
    assert not np.allclose(a, 20.0 * f - 4.0 * v)
    # The integral's cap follows the scaled gain: wound to its cap, s K I / T_i = max_accel.
    ip = IntegralParams(time_s=2.0, max_accel_m_s2=0.5, zone=10.0)
    law = HomingLaw(HomingParams(landmark_ids=IDS, home_bearings=home,
                                 fov_rad=math.radians(170.0), eps=0.05, gains=gains,
                                 integral=ip))
    for n in range(400):
        hs = law.step(tracked_at(n * 0.1, x, np.zeros(3)), np.zeros(3), gain_scale=0.25)
    assert hs.integral_accel_m_s2 is not None
    assert float(np.linalg.norm(hs.integral_accel_m_s2)) == pytest.approx(0.5, rel=1e-9)


def fly_tracked(schedule: RangeGainSchedule, tracker: Tracker, start: np.ndarray,
                velocity: np.ndarray, seconds: float, t0: float = 0.0,
                reported: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """:func:`fly` with the rates the companion's tracker estimates from the exact bearings
    (a frame per tick): rates that lag a change of velocity as the lag observers expect."""
    n = round(seconds * RATE_HZ)
    x = start.copy()
    t = t0
    for _ in range(n):
        d = LANDMARKS - x
        u = d / np.linalg.norm(d, axis=1)[:, None]
        tracker.update(BearingFrame(t, tuple(Detection(i, u[j]) for j, i in enumerate(IDS))))
        schedule.step_tracked(tracker.estimate(t), velocity if reported is None else reported)
        x = x + velocity / RATE_HZ
        t += 1.0 / RATE_HZ
    return x, t


def test_a_bearing_along_the_motion_is_predicted_not_learnt_from_the_velocity_error() -> None:
    """Flying straight at landmark A its bearing does not move, so there is no parallax for A;
    a reported velocity with a sideways error (0.25 m/s, under 3 x 0.1) would read as a range
    growing without end. Below the gate A's estimate is only carried along the motion (r' =
    -u . w), which the error does not enter: it stays the true range (within 4 %: the
    estimate after the first leg is 1-2 % long, the tracker's rates lagging the start)."""
    schedule = RangeGainSchedule(params(reference_range_m=10.0), IDS, 3)
    tracker = make_tracker(IDS, 0.1, 0.5)
    x, t = fly_tracked(schedule, tracker, np.array([-6.0, -4.0, -7.0]),
                       np.array([1.2, 0.9, 0.3]), 3.0)
    ahead = (LANDMARKS[0] - x) / np.linalg.norm(LANDMARKS[0] - x)
    assert float(np.linalg.norm(LANDMARKS[0] - x)) > 5.0
    side = np.cross(ahead, [0.0, 0.0, 1.0])
    w = 1.5 * ahead
    end, _ = fly_tracked(schedule, tracker, x, w, 2.0, t0=t,
                         reported=w + 0.25 * side / np.linalg.norm(side))
    last = end - w / RATE_HZ
    r_a = float(np.linalg.norm(LANDMARKS[0] - last))
    assert 1.0 / float(schedule.rho[0]) == pytest.approx(r_a, rel=0.04)


def test_the_batched_law_scales_as_the_scalar_law_does() -> None:
    """BatchHomingLaw.step(gain_scale=s) per episode = HomingLaw.step(gain_scale=s), the
    integral wound to its cap on the scaled gain included (two episodes, two scales)."""
    from companion.core.homing import HomingLaw, HomingParams, IntegralParams  # noqa: PLC0415
    from companion.core.homing_batch import BatchHomingLaw, BatchHomingParams  # noqa: PLC0415

    home = LANDMARKS / np.linalg.norm(LANDMARKS, axis=1)[:, None]
    gains = DoubleIntegratorGains(accel_gain=20.0, damping_per_s=4.0, max_accel_m_s2=50.0)
    ip = IntegralParams(time_s=2.0, max_accel_m_s2=0.5, zone=10.0)
    p = HomingParams(landmark_ids=IDS, home_bearings=home, fov_rad=math.radians(170.0),
                     eps=0.05, gains=gains, integral=ip)
    two = np.ones(2)
    bp = BatchHomingParams(
        home_bearings=np.stack([home, home]), eps=0.05 * two, guard_margin=p.guard_margin * two,
        tangential_gain=p.tangential_gain * two, accel_gain=20.0 * two,
        damping_per_s=4.0 * two, max_accel_m_s2=50.0 * two, max_speed_m_s=5.0 * two,
        max_angle_rad=p.arrival.max_angle_rad * two, max_delta=p.arrival.max_delta * two,
        arrival_max_speed_m_s=p.arrival.max_speed_m_s * two, integral_time_s=2.0 * two,
        integral_cap=0.5 * 2.0 / 20.0 * two, integral_zone=10.0 * two,
        terminal=p.terminal, range_proxy=p.range_proxy)
    batch = BatchHomingLaw(bp)
    scales = np.array([0.25, 0.7])
    singles = [HomingLaw(p), HomingLaw(p)]
    xs = [np.array([0.3, -0.2, -0.4]), np.array([-0.2, 0.1, -0.3])]
    v = np.array([[0.2, -0.1, 0.05], [0.0, 0.1, -0.1]])
    for n in range(300):
        tr = [tracked_at(n * 0.1, x, np.zeros(3)) for x in xs]
        got = batch.step(n * 0.1, np.stack([a.bearings_ned for a in tr]),
                         np.ones((2, 3), dtype=bool), v, scales).accel_ned_m_s2
        want = [law.step(a, v[i], gain_scale=float(scales[i])).accel_ned_m_s2
                for i, (law, a) in enumerate(zip(singles, tr, strict=True))]
    assert got == pytest.approx(np.stack(want), rel=1e-9, abs=1e-12)  # type: ignore[arg-type]
    capped = [float(np.linalg.norm(law.step(a, v[i], gain_scale=float(scales[i]))
                                   .integral_accel_m_s2))  # type: ignore[arg-type]
              for i, (law, a) in enumerate(zip(singles, tr, strict=True))]
    assert capped == pytest.approx([0.5, 0.5], rel=1e-9)
