"""The bearing-only arrival test (CONTRACT section 3): ArrivalMonitor and the law's per-instant
``arrival_condition``.

Each clause is tested on both sides of its threshold with hand-made samples: the angle of the
window's mean v to v*, the largest |mean delta_ij| (``max_delta``), the window's mean reported
velocity, the two half-windows agreeing (the vehicle did not cross the region), the hold, the
resets; and ``smoothing: none``, which tests each instant on the law's ``arrival_condition``
(angle, ``delta_abs_max``, speed).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from companion.core.arrival import ArrivalMonitor, ArrivalThresholds, inertial_tick_speed
from companion.core.field import FieldValue
from companion.core.homing import HomingLaw, HomingParams, HomingStep
from companion.core.measurement import angle_between as _angle
from companion.core.types import TrackedBearings

TH = ArrivalThresholds(max_angle_rad=math.radians(1.0), max_delta=0.005, max_speed_m_s=0.2,
                       hold_s=1.0)
V_STAR = np.array([0.0, 0.0, 1.0])
DT = 0.02


def field(angle_deg: float = 0.0, deltas: tuple[float, ...] = (0.0, 0.0, 0.0)) -> FieldValue:
    """A field value whose v is ``angle_deg`` from v* (about the x axis) with these deltas."""
    a = math.radians(angle_deg)
    v = np.array([0.0, math.sin(a), math.cos(a)])
    d = np.array(deltas)
    zero = np.zeros(3)
    return FieldValue(f=zero, f_t=zero, f_n=zero, v=v, v_star=V_STAR, delta_min=float(d.min()),
                      pair=(0, 1), delta_range=float(d.mean()), g_t=0.0, g_n=0.0, s=0.0,
                      delta_abs_max=float(np.abs(d).max()), max_pair_angle_rad=1.0, deltas=d)


def step(fv: FieldValue | None, all_visible: bool = True, condition: bool = True) -> HomingStep:
    return HomingStep(fv, None, None, ("A", "B", "C"), all_visible, condition, None)


def feed(monitor: ArrivalMonitor, samples: list[tuple[HomingStep, np.ndarray]], t0: float = 0.0
         ) -> list[bool]:
    return [monitor.update(t0 + n * DT, s, vel) for n, (s, vel) in enumerate(samples)]


STILL = np.zeros(3)


def test_arrival_declared_once_the_samples_span_hold_s() -> None:
    got = feed(ArrivalMonitor(TH), [(step(field()), STILL)] * 60)
    first = got.index(True)
    assert first * DT == pytest.approx(TH.hold_s)
    assert all(got[first:])


@pytest.mark.parametrize(("delta", "declared"), [(0.0049, True), (-0.0049, True),
                                                 (0.0051, False), (-0.0051, False)])
def test_arrival_needs_every_mean_delta_under_max_delta(delta: float, declared: bool) -> None:
    """The delta half of the test: v = v* exactly, one pair's mean |delta| either side of 0.005."""
    got = feed(ArrivalMonitor(TH), [(step(field(0.0, (0.0, delta, 0.001))), STILL)] * 60)
    assert got[-1] is declared


@pytest.mark.parametrize(("angle_deg", "declared"), [(0.95, True), (1.05, False)])
def test_arrival_needs_the_mean_v_within_max_angle(angle_deg: float, declared: bool) -> None:
    got = feed(ArrivalMonitor(TH), [(step(field(angle_deg)), STILL)] * 60)
    assert got[-1] is declared


def test_arrival_averages_the_noise_out_of_the_deltas_and_the_speed() -> None:
    """Alternating samples: each instant fails (|delta| 0.008, 0.3 m/s) but the window's means
    (delta 0.001, speed 0.02 m/s) pass; the half-windows agree. With ``every_tick`` (the
    default) the same velocity is refused: each tick's 0.28-0.32 m/s is at or above 0.2."""
    a = (step(field(0.0, (0.009, 0.0, 0.0))), np.array([0.32, 0.0, 0.0]))
    b = (step(field(0.0, (-0.007, 0.0, 0.0))), np.array([-0.28, 0.0, 0.0]))
    got = feed(ArrivalMonitor(dataclasses.replace(TH, every_tick=False)), [a, b] * 30)
    assert got[-1] is True
    assert not any(feed(ArrivalMonitor(TH), [a, b] * 30))
    # the deltas' noise alone is averaged out with every_tick on too
    a0, b0 = (a[0], STILL), (b[0], STILL)
    assert feed(ArrivalMonitor(TH), [a0, b0] * 30)[-1] is True


def ringing(amplitude_m_s: float, period_s: float, ticks: int) -> list[np.ndarray]:
    """A vehicle swinging through home along x: v(t) = A sin(2 pi t / T), NED m/s."""
    return [np.array([amplitude_m_s * math.sin(2.0 * math.pi * n * DT / period_s), 0.0, 0.0])
            for n in range(ticks)]


@pytest.mark.parametrize(("amplitude", "declared"), [(0.19, True), (0.23, False), (0.35, False)])
def test_arrival_every_tick_refuses_a_vehicle_ringing_through_home(amplitude: float,
                                                                   declared: bool) -> None:
    """PX4's twin on paper_fig3_3d (landmarks 3 m away): the vehicle rings about home with a
    period near the hold window, so the window's mean velocity is about zero while the speed
    peaks at the amplitude. Here the window (51 samples at 50 Hz) spans exactly one period of
    1.0 s: its mean velocity is 0 to rounding (under max_speed for every amplitude), the
    bearings are still, and only the speed at every tick tells: the peak (A to 0.2 %) is under
    0.2 m/s or not. The test at every instant is what a declaration promises (the speed at the tick)."""
    vel = ringing(amplitude, 1.0, 51)
    assert np.linalg.norm(np.mean(vel, axis=0)) < 1e-9  # the mean clause passes it
    peak = max(float(np.linalg.norm(v)) for v in vel)
    # the ticks straddle the crest by a quarter of a tick: A cos(2 pi 0.01 / 1.0)
    assert peak == pytest.approx(amplitude * math.cos(2.0 * math.pi * 0.01), rel=1e-9)
    samples = [(step(field()), v) for v in vel]
    assert feed(ArrivalMonitor(TH), samples)[-1] is declared
    # every_tick off (the test before issue 21's seventh session): the mean alone passes all
    assert feed(ArrivalMonitor(dataclasses.replace(TH, every_tick=False)), samples)[-1] is True


def test_arrival_every_tick_forgets_a_fast_tick_once_it_leaves_the_window() -> None:
    """One tick at 0.25 m/s, then still: the window must not contain it. The window holds the
    samples whose age is under hold_s plus the one at hold_s (51 samples at 50 Hz), so with the
    fast tick at sample 0 the first verdict (sample 50) still holds it and refuses; sample 51's
    window (1..51) does not and passes. A comparison the wrong way round (fast under
    max_speed) would pass at sample 50 and refuse the still ticks for ever."""
    fast = (step(field()), np.array([0.25, 0.0, 0.0]))
    still = (step(field()), STILL)
    got = feed(ArrivalMonitor(TH), [fast] + [still] * 60)
    assert got.index(True) == 51
    # just over max_speed: fast; just under: not (the samples in fixed point, 2**-32 m/s)
    over = (step(field()), np.array([TH.max_speed_m_s + 1e-6, 0.0, 0.0]))
    assert feed(ArrivalMonitor(TH), [over] + [still] * 60).index(True) == 51
    under = (step(field()), np.array([TH.max_speed_m_s - 1e-6, 0.0, 0.0]))
    assert feed(ArrivalMonitor(TH), [under] + [still] * 60).index(True) == 50


@pytest.mark.parametrize(("vel", "declared"), [((0.19, 0.0, 0.0), True), ((0.0, 0.15, 0.15), False)])
def test_arrival_needs_the_mean_reported_velocity_under_max_speed(vel: tuple[float, ...],
                                                                  declared: bool) -> None:
    got = feed(ArrivalMonitor(TH), [(step(field()), np.array(vel))] * 60)
    assert got[-1] is declared


@pytest.mark.parametrize(("first", "second", "declared"), [
    # The 51 samples split 25 | 26, so the second half's mean carries one sample of the first:
    # halves x and -(24/26) x, 1.923 x apart, against max_angle / 2 = 0.5 deg (max_delta / 2).
    ((0.24, (0.0,) * 3), (-0.24, (0.0,) * 3), True),   # 0.46 deg apart
    ((0.28, (0.0,) * 3), (-0.28, (0.0,) * 3), False),  # 0.54 deg apart: it moved through home
    # The deltas: the halves' means over the pairs, 1.923 x apart against 0.0025; a drift that
    # moves every pair one way (a climb) counts in full, one pair's alone a third.
    ((0.0, (0.0012,) * 3), (0.0, (-0.0012,) * 3), True),   # 0.00231 < 0.0025
    ((0.0, (0.0014,) * 3), (0.0, (-0.0014,) * 3), False),  # 0.00269
    ((0.0, (0.0036, 0.0, 0.0)), (0.0, (-0.0036, 0.0, 0.0)), True),   # 0.00692 / 3 = 0.00231
    ((0.0, (0.0042, 0.0, 0.0)), (0.0, (-0.0042, 0.0, 0.0)), False),  # 0.00808 / 3 = 0.00269
])
def test_arrival_needs_both_half_windows_to_agree(first: tuple[float, tuple[float, ...]],
                                                  second: tuple[float, tuple[float, ...]],
                                                  declared: bool) -> None:
    """The window's means are at home either way; the halves tell a pass through it from a
    stop (the reported velocity says nothing here: it is zero throughout)."""
    a = [(step(field(first[0], first[1])), STILL)] * 26
    b = [(step(field(second[0], second[1])), STILL)] * 25
    got = feed(ArrivalMonitor(TH), a + b)
    assert got[-1] is declared


@pytest.mark.parametrize("lost", ["no field", "a landmark out of view"])
def test_arrival_window_restarts_when_the_field_or_a_landmark_goes(lost: str) -> None:
    monitor = ArrivalMonitor(TH)
    good = [(step(field()), STILL)] * 40
    gap = step(None) if lost == "no field" else step(field(), all_visible=False)
    got = feed(monitor, [*good, (gap, STILL), *good, *good])
    assert not any(got[:41 + 49])  # 40 good samples, the gap, then the hold again from zero
    assert got[41 + 50] is True


def test_arrival_window_restarts_when_the_pairs_change() -> None:
    monitor = ArrivalMonitor(TH)
    got = feed(monitor, [(step(field(0.0, (0.0,) * 3)), STILL)] * 40
               + [(step(field(0.0, (0.0,) * 6)), STILL)] * 51)
    assert not any(got[:90]) and got[90] is True


def test_arrival_without_smoothing_tests_each_instant_of_the_law() -> None:
    monitor = ArrivalMonitor(TH, smoothing="none")
    ok, bad = step(field(), condition=True), step(field(), condition=False)
    got = feed(monitor, [(ok, STILL)] * 30 + [(bad, STILL)] + [(ok, STILL)] * 51)
    assert not any(got[:81]) and got[81] is True
    fast = feed(ArrivalMonitor(TH, smoothing="none"),
                [(ok, np.array([0.0, 0.0, 0.2]))] * 60)  # an instantaneous speed at the limit
    assert not any(fast)


def test_arrival_monitor_refuses_an_unknown_smoothing() -> None:
    with pytest.raises(ValueError, match="smoothing must be 'window' or 'none', got 'mean'"):
        ArrivalMonitor(TH, smoothing="mean")


def _law() -> HomingLaw:
    home = np.array([[0.5, 0.0, 0.866], [-0.25, 0.433, 0.866], [-0.25, -0.433, 0.866]])
    home /= np.linalg.norm(home, axis=1, keepdims=True)
    return HomingLaw(HomingParams(landmark_ids=("A", "B", "C"), home_bearings=home,
                                  fov_rad=math.radians(100.0), eps=0.05, arrival=TH))


def _widened(law: HomingLaw, target_delta: float) -> np.ndarray:
    """Home bearings with landmark A tilted (toward +x, away from B and C) until the largest
    |delta_ij| is ``target_delta`` (bisection)."""
    home = law.params.home_bearings
    lo, hi = 0.0, 0.1
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        u = home.copy()
        u[0] = u[0] + mid * np.array([1.0, 0.0, 0.0])
        u[0] /= np.linalg.norm(u[0])
        d = np.abs(u @ u.T - home @ home.T).max()
        lo, hi = (mid, hi) if d < target_delta else (lo, mid)
    return u


@pytest.mark.parametrize(("delta", "passes"), [(0.0045, True), (0.0055, False)])
def test_law_arrival_condition_reads_delta_abs_max(delta: float, passes: bool) -> None:
    """The per-instant test of ``smoothing: none``: v within 1 deg of v* here in both cases, so
    the largest |delta_ij| (FieldValue.delta_abs_max) decides."""
    law = _law()
    u = _widened(law, delta)
    hs = law.step(TrackedBearings(0.0, ("A", "B", "C"), u), np.zeros(3))
    assert hs.field is not None
    assert hs.field.delta_abs_max == pytest.approx(delta, rel=1e-6)
    assert hs.field.angle_to_home_rad < TH.max_angle_rad
    assert hs.arrival_condition is passes


def test_law_arrival_condition_needs_every_landmark_and_a_slow_vehicle() -> None:
    law = _law()
    home = law.params.home_bearings
    at_home = TrackedBearings(0.0, ("A", "B", "C"), home)
    assert law.step(at_home, np.array([0.0, 0.19, 0.0])).arrival_condition
    assert not law.step(at_home, np.array([0.0, 0.21, 0.0])).arrival_condition
    two = TrackedBearings(0.0, ("A", "B"), home[:2])
    assert not law.step(two, np.zeros(3)).arrival_condition


# --- Survivors of the mutmut 3 run of 2026-12-16 (tests/mutation/equivalent.md lists the rest).


def test_angle_helper_is_pi_for_a_zero_vector_and_exact_at_0_and_pi() -> None:
    """The angle between the window's means: pi when either is zero (no direction); exactly 0
    and pi for parallel and opposite vectors, 2-D and 3-D, of any scale (the atan2 form: an acos
    of w.(-w) / (|w| |w|) rounds to pi - 2e-8 on some BLAS kernels, and acos refuses 1 + 2^-52)."""
    e = np.array([0.0, 0.0, 1.0])
    assert _angle(np.zeros(3), e) == math.pi and _angle(e, np.zeros(3)) == math.pi
    assert _angle(np.zeros(2), e[:2] + 1.0) == math.pi
    w = np.array([-0.7322673547034516, -0.5442589828573099, -0.31630015636915454])
    assert _angle(w, w) == 0.0
    u = np.array([0.4116305363741328, 1.0425133694426776, -0.12853466294403426])
    assert _angle(u, -u) == math.pi
    rng = np.random.default_rng(3)
    for d in (2, 3):
        for x in rng.normal(size=(500, d)) * rng.uniform(1e-3, 1e3, (500, 1)):
            # scaled by powers of 2 (exact), so the rows are exactly parallel or opposite
            assert _angle(x, 4.0 * x) == 0.0 and _angle(x, -0.5 * x) == math.pi
    # vectors of norms 1 and 2 sqrt(2), 45 deg apart; a small angle keeps its digits
    assert _angle(np.array([1.0, 0.0, 0.0]), np.array([2.0, 2.0, 0.0])) == pytest.approx(math.pi / 4)
    assert _angle(np.array([1.0, 0.0]), np.array([1.0, 1e-9])) == pytest.approx(1e-9, rel=1e-12)


@pytest.mark.parametrize(("swing_deg", "declared"), [(0.2, True), (0.3, False)])
def test_arrival_with_three_samples_in_the_window_compares_its_halves(swing_deg: float,
                                                                       declared: bool) -> None:
    """A 2 Hz loop: the window of 1 s holds 3 samples; half = 1, so the first sample is compared
    with the mean of the other two: +0.3 deg then -0.3 deg twice is 0.6 deg apart (> max_angle
    / 2: it crossed home), while the window's mean v is 0.1 deg from v* (converged)."""
    monitor = ArrivalMonitor(TH)
    got = [monitor.update(0.0, step(field(swing_deg)), STILL),
           monitor.update(0.5, step(field(-swing_deg)), STILL),
           monitor.update(1.0, step(field(-swing_deg)), STILL)]
    assert got == [False, False, declared]


def test_arrival_with_hold_0_tests_the_latest_sample_alone() -> None:
    """hold_s: 0 is allowed (the config's NonNegative): the window is the latest sample, so a
    sample at home right after one 5 deg away declares at once."""
    monitor = ArrivalMonitor(ArrivalThresholds(max_angle_rad=TH.max_angle_rad,
                                               max_delta=TH.max_delta,
                                               max_speed_m_s=TH.max_speed_m_s, hold_s=0.0))
    assert monitor.update(0.0, step(field(5.0)), STILL) is False
    assert monitor.update(0.02, step(field(0.0)), STILL) is True
    assert monitor.update(0.04, step(field(0.0)), STILL) is True


@pytest.mark.parametrize(("sweep_deg", "declared"), [(0.45, True), (0.55, False)])
def test_arrival_refuses_a_steady_drift_through_home(sweep_deg: float, declared: bool) -> None:
    """The PX4 failure (issue 21): v sweeps steadily through v*, from -s to +s over the window,
    while the reported velocity reads zero (an autopilot holding its biased estimate at zero).
    The window's mean is at home, every instant within s of it; the halves' means are s / 2 and
    -s / 2 (to 1/51): s apart. A drift of the convergence tolerance over the window (s = 0.5 deg
    against max_angle 1 deg) is the limit; the factor 2 of old let 4 deg through."""
    n = 51
    samples = [(step(field(sweep_deg * (2.0 * i / (n - 1) - 1.0))), STILL) for i in range(n)]
    got = feed(ArrivalMonitor(TH), samples)
    assert got[-1] is declared


def test_arrival_halves_of_a_noisy_second_half_whose_mean_is_shorter() -> None:
    """First half at v*, second half alternating 2 deg either side: the second half's mean is
    along v* (norm cos 2 deg), so the halves agree (0 deg apart) and arrival is declared. The
    alternation ends on a sample at v*, so that each half of the window's last third (8 and 9
    of its 51 samples) holds as many +2 as -2 and the still-now clause passes too (its own
    test is below)."""
    a = [(step(field(0.0)), STILL)] * 25
    b = [(step(field(2.0)), STILL), (step(field(-2.0)), STILL)] * 13 + [(step(field(0.0)), STILL)]
    got = feed(ArrivalMonitor(TH), a + b)
    assert got[-1] is True


@pytest.mark.parametrize(("end_deg", "end_delta", "declared"),
                         [(0.2, 0.0, True), (0.8, 0.0, False), (0.0, 0.001, True),
                          (0.0, 0.004, False)])
def test_arrival_refuses_a_vehicle_moving_off_in_the_windows_last_third(
        end_deg: float, end_delta: float, declared: bool) -> None:
    """Still for the window's first 35 of 51 samples, then v turns (or every delta_ij moves)
    steadily over the last 16, to ``end_deg`` (``end_delta``) at the end: the PX4 twin's
    declarations above 0.2 m/s (a vehicle at a turning point that moves off). The whole
    window's halves (25 samples at rest; 10 at rest and the ramp's 16, summing to 8.5 x end)
    are 8.5 / 26 = 0.33 x end apart, under max_angle / 2 (max_delta / 2) in every case. The
    last third's halves (its 17 samples: the ramp 0-7 / 16 and 8-16 / 16, means 0.22 and 0.75
    x end) are 0.53 x end apart: 0.11 deg and 0.0005 pass max_angle / 6 (0.167 deg) and
    max_delta / 6 (0.00083); 0.42 deg and 0.0021 do not."""
    n = 51
    samples = []
    for i in range(n):
        ramp = max(0, i - (n - 17)) / 16  # 0 up to sample 34, then 1/16 ... 1
        d = end_delta * ramp
        samples.append((step(field(end_deg * ramp, (d, d, d))), STILL))
    got = feed(ArrivalMonitor(dataclasses.replace(TH, still_now=True)), samples)
    assert got[-1] is declared
    # off (arrival.still_now: false, the general default), the whole-window halves pass it
    assert feed(ArrivalMonitor(TH), samples)[-1] is True


def test_inertial_tick_speed_is_the_speed_where_the_filter_runs_and_infinite_elsewhere() -> None:
    """(3, 4, 12) m/s has speed 13; where the inertial filter does not run (the test falls back
    on the autopilot's report) the tick is never still; the batched shape gives the same."""
    v = np.array([[3.0, 4.0, 12.0], [0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    got = inertial_tick_speed(v, np.array([True, False, True]))
    assert got.tolist() == [13.0, math.inf, 0.1]
    assert float(inertial_tick_speed(v[0], np.asarray(True))) == 13.0
    assert float(inertial_tick_speed(v[2], np.asarray(False))) == math.inf


def test_inertial_tick_speed_adds_sigmas_times_the_filter_s_sigma_where_it_runs() -> None:
    """arrival.speed_sigmas: the filter's speed plus z of its 1-sigma (13 + 2 * 0.25 = 13.5;
    0.1 + 2 * 0.05 = 0.2), still infinite where it does not run (its sigma there is infinite:
    no NaN from 0 * inf either way), and 0 sigmas the speed alone, to the bit."""
    v = np.array([[3.0, 4.0, 12.0], [0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    on = np.array([True, False, True])
    sigma = np.array([0.25, np.inf, 0.05])
    with np.errstate(all="raise"):
        got = inertial_tick_speed(v, on, sigma, 2.0)
        assert got.tolist() == [13.5, math.inf, 0.1 + 2.0 * 0.05]
        assert inertial_tick_speed(v, on, sigma, 0.0).tolist() == [13.0, math.inf, 0.1]
        assert float(inertial_tick_speed(v[0], np.asarray(True), np.asarray(0.25), 2.0)) == 13.5
        assert float(inertial_tick_speed(v[1], np.asarray(False), np.asarray(np.inf), 2.0)) == \
            math.inf
    # a vehicle read at 0.15 m/s with 0.07 m/s of sigma is not still at z = 1 (0.22 >= 0.2)
    # and is at z = 0.5 (0.185)
    slow = np.array([0.15, 0.0, 0.0])
    assert float(inertial_tick_speed(slow, np.asarray(True), np.asarray(0.07), 1.0)) >= 0.2
    assert float(inertial_tick_speed(slow, np.asarray(True), np.asarray(0.07), 0.5)) < 0.2


def test_arrival_tick_speed_given_is_tested_at_every_tick_whatever_every_tick_says() -> None:
    """The caller's tick speed (the inertial velocity's, PX4's defaults: every_tick false for
    the report) decides: a window whose velocity given is still but which holds one tick where
    the filter fell back (speed inf) is refused until that tick leaves it (sample 51's window
    is samples 1..51, as in the test above); 0.19 m/s at every tick passes at sample 50."""
    off = ArrivalMonitor(dataclasses.replace(TH, every_tick=False))
    samples = [(step(field()), STILL)] * 61
    speeds = [math.inf] + [0.0] * 60
    got = [off.update(n * DT, s, v, speeds[n]) for n, (s, v) in enumerate(samples)]
    assert got.index(True) == 51
    slow = ArrivalMonitor(dataclasses.replace(TH, every_tick=False))
    got = [slow.update(n * DT, s, v, 0.19) for n, (s, v) in enumerate(samples)]
    assert got.index(True) == 50
    fast = ArrivalMonitor(dataclasses.replace(TH, every_tick=False))
    assert not any(fast.update(n * DT, s, v, 0.2) for n, (s, v) in enumerate(samples))
    # without a tick speed and every_tick off, the window's mean alone (the report's, PX4)
    vel = ringing(0.35, 1.0, 51)
    mean_only = ArrivalMonitor(dataclasses.replace(TH, every_tick=False))
    assert feed(mean_only, [(step(field()), v) for v in vel])[-1] is True
