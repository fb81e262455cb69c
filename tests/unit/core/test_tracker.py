"""Bearing tracker: the Kalman step by hand, gating, confirmation, hold and drop, latency."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.measurement import add_angular_noise
from companion.core.stacked_tracker import StackedBearingTracker
from companion.core.tracker import BearingTracker, field_ready, home_bearings_for
from companion.core.types import BearingFrame, Detection, TrackedBearings

SIGMA = math.radians(0.5)

Tracker = type[BearingTracker] | type[StackedBearingTracker]


@pytest.fixture(params=[BearingTracker, StackedBearingTracker], ids=["filterpy", "stacked"])
def engine(request: pytest.FixtureRequest) -> Tracker:
    """Every behaviour test runs on both engines (``tracker.engine``)."""
    cls: Tracker = request.param
    return cls


def unit(*v: float) -> np.ndarray:
    a = np.array(v, dtype=float)
    return a / np.linalg.norm(a)


def rotate_about_z(u: np.ndarray, angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ u


def frame(t: float, **bearings: np.ndarray) -> BearingFrame:
    return BearingFrame(t, tuple(Detection(k, v) for k, v in bearings.items()))


def hand_r(u: np.ndarray) -> np.ndarray:
    """sigma^2 (I - u u^T) plus the 1 % radial floor, written out."""
    u = u / np.linalg.norm(u)
    return SIGMA**2 * (np.eye(3) - np.outer(u, u)) + 0.01 * SIGMA**2 * np.outer(u, u)


def test_tracker_update_matches_hand_computed_kalman_step(engine: Tracker) -> None:
    psd, rate_std, dt = 0.02, 0.5, 1.0 / 30.0
    tracker = engine(["A"], noise_deg=0.5, confirm_frames=2, rate_psd=psd,
                             init_rate_std=rate_std)
    z0 = unit(1.0, 0.2, 0.5)
    z1 = unit(1.0, 0.21, 0.5)

    tracker.update(frame(0.0, A=z0))
    tracker.update(frame(dt, A=z1))
    got = tracker.estimate(dt)
    got_later = tracker.estimate(dt + 0.05)

    eye, zero = np.eye(3), np.zeros((3, 3))
    x = np.concatenate([z0, np.zeros(3)])
    P = np.block([[hand_r(z0), zero], [zero, rate_std**2 * eye]])
    F = np.block([[eye, dt * eye], [zero, eye]])
    Q = psd * np.block([[dt**3 / 3 * eye, dt**2 / 2 * eye], [dt**2 / 2 * eye, dt * eye]])
    H = np.hstack([eye, zero])
    x = F @ x
    P = F @ P @ F.T + Q
    S = H @ P @ H.T + hand_r(x[:3])
    K = P @ H.T @ np.linalg.inv(S)
    x = x + K @ (z1 - H @ x)
    assert got.landmark_ids == ("A",)
    np.testing.assert_allclose(got.bearings_ned[0], x[:3] / np.linalg.norm(x[:3]), atol=1e-12)
    ahead = x[:3] + 0.05 * x[3:]
    np.testing.assert_allclose(got_later.bearings_ned[0], ahead / np.linalg.norm(ahead),
                               atol=1e-12)


def test_tracker_confirms_after_three_consistent_frames(engine: Tracker) -> None:
    tracker = engine(["A", "B"])
    a, b = unit(1, 0, 1), unit(0, 1, 1)
    usable = []

    for n in range(4):
        tracker.update(frame(n / 30, A=a, B=b))
        usable.append(tracker.usable_ids(n / 30))

    assert usable == [(), (), ("A", "B"), ("A", "B")]


def test_tracker_gating_rejects_20_deg_outlier(engine: Tracker) -> None:
    tracker = engine(["A"])
    a = unit(1, 0, 1)
    for n in range(30):
        tracker.update(frame(n / 30, A=a))
    outlier = rotate_about_z(a, math.radians(20.0))

    tracker.update(frame(1.0, A=outlier))
    est = tracker.estimate(1.0)

    assert tracker.last_accepted == 0
    assert tracker.gated_out == 1
    assert math.degrees(math.acos(min(1.0, float(est.bearings_ned[0] @ a)))) < 0.01


def test_tracker_accepts_small_innovation(engine: Tracker) -> None:
    tracker = engine(["A"])
    a = unit(1, 0, 1)
    for n in range(30):
        tracker.update(frame(n / 30, A=a))

    tracker.update(frame(1.0, A=rotate_about_z(a, math.radians(0.5))))

    assert tracker.last_accepted == 1 and tracker.gated_out == 0


def test_tracker_false_first_detection_restarts_tentative_track(engine: Tracker) -> None:
    tracker = engine(["A"])
    a = unit(1, 0, 1)
    false = rotate_about_z(a, math.radians(30.0))

    tracker.update(frame(0.0, A=false))
    for n in range(1, 4):
        tracker.update(frame(n / 30, A=a))
    est = tracker.estimate(3 / 30)

    assert est.landmark_ids == ("A",)
    np.testing.assert_allclose(est.bearings_ned[0], a, atol=1e-9)


def test_tracker_holds_missed_landmark_then_drops_it(engine: Tracker) -> None:
    tracker = engine(["A", "B"], hold_s=0.3)
    a, b = unit(1, 0, 1), unit(0, 1, 1)
    for n in range(10):
        tracker.update(frame(n / 30, A=a, B=b))
    last = 9 / 30

    tracker.update(frame(last + 0.2, B=b))
    held = tracker.usable_ids(last + 0.25)
    tracker.update(frame(last + 0.4, B=b))
    dropped = tracker.usable_ids(last + 0.4)
    tracker.update(frame(last + 0.5, A=a, B=b))
    back_tentative = tracker.usable_ids(last + 0.5)

    assert held == ("A", "B")
    assert dropped == ("B",)
    assert back_tentative == ("B",)


def test_tracker_ignores_unknown_ids(engine: Tracker) -> None:
    tracker = engine(["A"])

    for n in range(5):
        tracker.update(frame(n / 30, A=unit(1, 0, 1), Z=unit(0, 1, 0)))

    assert tracker.usable_ids(5 / 30) == ("A",)


def test_tracker_ignores_stale_frame(engine: Tracker) -> None:
    tracker = engine(["A"], confirm_frames=1)
    tracker.update(frame(1.0, A=unit(1, 0, 1)))

    tracker.update(frame(0.5, A=unit(0, 1, 1)))

    assert tracker.last_accepted == 0
    np.testing.assert_allclose(tracker.estimate(1.0).bearings_ned[0], unit(1, 0, 1))


def test_tracker_predicts_moving_bearing_to_control_time(engine: Tracker) -> None:
    tracker = engine(["A"])
    rate = 0.3  # rad/s about z
    base = unit(1, 0, 0)
    for n in range(90):
        tracker.update(frame(n / 30, A=rotate_about_z(base, rate * n / 30)))
    t_ctl = 89 / 30 + 0.1

    est = tracker.estimate(t_ctl).bearings_ned[0]
    stale = tracker.estimate(89 / 30).bearings_ned[0]

    truth = rotate_about_z(base, rate * t_ctl)
    assert math.degrees(math.acos(min(1.0, float(est @ truth)))) < 0.2
    assert math.degrees(math.acos(min(1.0, float(stale @ truth)))) > 1.5
    assert abs(float(np.linalg.norm(est)) - 1.0) < 1e-12


def test_tracker_reduces_noise_on_static_scene(engine: Tracker) -> None:
    rng = np.random.default_rng(7)
    a = unit(1, 0.3, 1)
    tracker = engine(["A"], noise_deg=0.5)
    raw_sq, trk_sq = [], []

    for n in range(300):
        z = add_angular_noise(a[None, :], SIGMA, rng)[0]
        tracker.update(frame(n / 30, A=z))
        if n >= 30:
            raw_sq.append(math.acos(min(1.0, float(z @ a))) ** 2)
            trk_sq.append(math.acos(min(1.0, float(tracker.estimate(n / 30).bearings_ned[0] @ a)))
                          ** 2)

    ratio = math.sqrt(np.mean(trk_sq)) / math.sqrt(np.mean(raw_sq))
    # docs/benchmarks.md: at most half the raw error (0.455 here; 4x the rate noise gives 0.52)
    assert ratio <= 0.5, f"tracked / raw RMS error {ratio:.3f}"


def test_tracker_planar_bearings_shape(engine: Tracker) -> None:
    tracker = engine(["A", "B"])

    for n in range(3):
        tracker.update(frame(n / 30, A=unit(1, 0), B=unit(0, 1)))

    assert tracker.estimate(0.1).bearings_ned.shape == (2, 2)
    assert tracker.estimate(5.0).bearings_ned.shape == (0, 2)


@pytest.mark.parametrize(
    ("ids", "ready"), [((), False), (("A",), False), (("A", "B"), False), (("A", "C"), True)]
)
def test_field_ready_needs_two_distinct_home_bearings(ids: tuple[str, ...], ready: bool) -> None:
    home = np.array([unit(1, 0, 1), unit(1, 0, 1), unit(0, 1, 1)])
    tracked = TrackedBearings(0.0, ids, np.zeros((len(ids), 3)))

    assert field_ready(tracked, ("A", "B", "C"), home) is ready


def test_home_bearings_for_follows_tracked_order() -> None:
    home = np.eye(3)
    tracked = TrackedBearings(0.0, ("C", "A"), np.zeros((2, 3)))

    np.testing.assert_array_equal(home_bearings_for(tracked, ("A", "B", "C"), home), home[[2, 0]])
