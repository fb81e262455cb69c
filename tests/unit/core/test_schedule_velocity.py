"""The gain schedule's ranges near home on PX4's velocity error (issue 21): the schedule learns
from the inertial filter's velocity where that runs settled
(companion.core.inertial_velocity.InertialVelocity.schedule_velocity), not from the report.

The geometry and the motion are computed here: landmarks 3-3.7 m from home (paper_fig3_3d's
scale), a vehicle flying straight to home at 1.5 m/s on an exact report, then hovering at
home for 6 s while the autopilot reports a velocity off by 0.4 m/s (PX4 SITL hovering: a
0.08 m/s bias walking 0.2 m/s per axis over 2 s, so 0.2-0.5 m/s in norm), above the schedule's
parallax gate (3 x 0.1 m/s). The bearings are exact, so their rates are 0 while the vehicle
hovers: a schedule that takes the report's 0.4 m/s for motion reads bearings that do not move
as landmarks very far away.

Tolerances: the pass learns the ranges to 3 % (tests/unit/core/test_gain_schedule.py: exact
rates, the filter lags a changing range by under 1 %). While hovering, the estimate can move
only while the inertial filter has not settled (its velocity 1-sigma above 0.1 m/s, about
1.5 s from its start here, measured by the test) and the report is read: then the update pulls
rho toward 0 at most as fast as its variance lets it, whose growth is the process noise
(0.05 rho)^2 per second (companion.core.safety.range_update_batch), a few percent in 1.5 s; and
settled, nothing is learnt (the filter's velocity, under 0.03 m/s here, is below the gate). So
the hover ends within 15 % of the true range; on the report the range grows past 2x (the
code before measured it so; the regression's figure is asserted, so the test says which).
"""

from __future__ import annotations

import math

import numpy as np

from companion.core.gain_schedule import GainScheduleParams, RangeGainSchedule
from companion.core.inertial_velocity import SETTLED_SIGMA_M_S, InertialParams, TrackedInertial
from companion.core.types import TrackedBearings

IDS = ("A", "B", "C")
LANDMARKS = np.array([[-2.0, -1.0, 2.0], [-2.0, 2.0, 2.0], [-3.0, 0.5, 2.0]])
"""Landmarks relative to home, NED m (paper_fig3_3d's: home 2 m above them, 3-3.7 m away)."""
HOME_BEARINGS = LANDMARKS / np.linalg.norm(LANDMARKS, axis=1)[:, None]
RATE_HZ = 50.0
HOVER_S = 6.0
"""The hover's length, s (on the report the range has run away within 2 s)."""
START = np.array([1.0, 5.0, -2.0])
"""The pass's start, m from home (5.5 m out; the motion 48-104 deg off every bearing)."""


def tracked_at(t: float, x: np.ndarray, w: np.ndarray) -> TrackedBearings:
    """Exact bearings and rates at ``x`` moving at ``w``: u = (L - x) / r, u' = -P w / r."""
    d = LANDMARKS - x
    r = np.linalg.norm(d, axis=1)
    u = d / r[:, None]
    rates = -(w[None, :] - u * (u @ w)[:, None]) / r[:, None]
    return TrackedBearings(stamp_s=t, landmark_ids=IDS, bearings_ned=u, rates_ned=rates,
                           rate_sigma=np.full(3, 1e-4), rate_lag_s=np.full(3, 0.05))


def harmonic_range(x: np.ndarray) -> float:
    """1 / mean(1 / r): the range the schedule's 1 / mean rho estimates."""
    return float(1.0 / np.mean(1.0 / np.linalg.norm(LANDMARKS - x, axis=1)))


def fly(use_filter: bool) -> tuple[float, float, float]:
    """The pass and the hover (module docstring), the schedule stepped on the velocity the
    engines give it (``use_filter``) or on the report; (learnt range after the pass, after the
    hover, the time the filter took to settle), m, m, s."""
    gp = GainScheduleParams(mode="range", reference_range_m=15.0)
    schedule = RangeGainSchedule(gp, IDS, 3)
    ip = InertialParams(source="bearings_inertial", bearing_sigma_rad=math.radians(0.5))
    inertial = TrackedInertial(ip, IDS, HOME_BEARINGS, schedule, gp)
    dt = 1.0 / RATE_HZ
    x = START.copy()
    w = -START / np.linalg.norm(START) * 1.5
    t = 0.0
    for _ in range(round(np.linalg.norm(START) / 1.5 * RATE_HZ)):
        tracked = tracked_at(t, x, w)
        v = inertial.schedule_velocity(w) if use_filter else w
        schedule.step_tracked(tracked, v)
        inertial.step(tracked, w)
        inertial.command(None)  # the pass: no acceleration known to the filter
        x = x + w * dt
        t += dt
    after_pass = schedule.range_m()
    assert after_pass is not None
    x = np.zeros(3)  # at home, still
    w = np.zeros(3)
    bias = np.array([0.25, -0.25, 0.2])  # the report: 0.41 m/s off
    settled_s = math.inf
    t0 = t
    for _ in range(round(HOVER_S * RATE_HZ)):
        tracked = tracked_at(t, x, w)
        v = inertial.schedule_velocity(w + bias) if use_filter else w + bias
        schedule.step_tracked(tracked, v)
        inertial.step(tracked, w + bias)
        inertial.command(np.zeros(3))  # hovering: the law asks for nothing (drag holds it)
        if math.isinf(settled_s) and float(inertial.filter.velocity_sigma()) <= SETTLED_SIGMA_M_S:
            settled_s = t - t0
            assert float(np.linalg.norm(inertial.filter.x[3:6])) < 0.1
        t += dt
    after_hover = schedule.range_m()
    assert after_hover is not None
    return after_pass, after_hover, settled_s


def test_the_ranges_hold_near_home_on_a_biased_report() -> None:
    after_pass, after_hover, settled_s = fly(use_filter=True)
    truth = harmonic_range(np.zeros(3))
    assert abs(after_pass / truth - 1.0) < 0.03, (after_pass, truth)
    assert settled_s < 3.0, settled_s
    assert abs(after_hover / truth - 1.0) < 0.15, (after_hover, truth)


def test_on_the_report_the_ranges_run_away_near_home() -> None:
    """What the schedule did before (the report in): the same hover reads the landmarks more
    than twice as far as they are."""
    _, after_hover, _ = fly(use_filter=False)
    assert after_hover / harmonic_range(np.zeros(3)) > 2.0


def test_the_filter_s_velocity_only_where_it_runs_settled() -> None:
    gp = GainScheduleParams(mode="range")
    ip = InertialParams(source="bearings_inertial")
    inertial = TrackedInertial(ip, IDS, HOME_BEARINGS, None, gp)
    reported = np.array([0.3, -0.1, 0.2])
    # Not running: the report.
    np.testing.assert_array_equal(inertial.schedule_velocity(reported), reported)
    f = inertial.filter
    f.on = np.asarray(True)
    f.x = np.zeros(10)
    f.x[3:6] = [0.01, 0.02, -0.03]
    f.p = np.eye(10) * 0.2 ** 2  # running, 1-sigma 0.2 m/s: not settled, zero (the hold)
    np.testing.assert_array_equal(inertial.schedule_velocity(reported), np.zeros(3))
    f.p = np.eye(10) * 0.05 ** 2  # settled: the filter's
    np.testing.assert_array_equal(inertial.schedule_velocity(reported), f.x[3:6])
