"""Bearing tracker: the Kalman step by hand, gating, confirmation, hold and drop, latency."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.measurement import add_angular_noise
from companion.core.stacked_tracker import StackedBearingTracker
from companion.core.tracker import (
    BearingTracker,
    field_ready,
    home_bearings_for,
    mahalanobis2,
    measurement_noise,
)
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


# Edges found by mutants that survived the tests above (tests/mutation/equivalent.md lists the
# ones no test can tell apart).


def test_tracker_defaults_are_the_documented_ones(engine: Tracker) -> None:
    tracker = engine(["A"])
    assert tracker.noise_rad == pytest.approx(math.radians(0.5)) and tracker.hold_s == 0.3
    assert (tracker.confirm_frames, tracker.rate_psd, tracker.init_rate_std) == (3, 0.005, 0.5)
    assert (tracker.gated_out, tracker.last_accepted) == (0, 0)
    empty = tracker.estimate(2.5)
    assert empty.stamp_s == 2.5 and empty.landmark_ids == () and empty.bearings_ned.shape == (0, 3)


def test_tracker_estimate_carries_the_control_time(engine: Tracker) -> None:
    tracker = engine(["A"], confirm_frames=1)
    tracker.update(frame(1.0, A=unit(1, 0, 1)))
    assert tracker.estimate(1.25).stamp_s == 1.25


def test_tracker_ignores_a_frame_with_the_same_stamp(engine: Tracker) -> None:
    tracker = engine(["A"], confirm_frames=2)
    tracker.update(frame(1.0, A=unit(1, 0, 1)))

    tracker.update(frame(1.0, A=unit(1, 0, 1)))

    assert tracker.last_accepted == 0
    assert tracker.usable_ids(1.0) == ()  # a second frame at 1.0 s would have confirmed A


def _gate_offset(d: int, m2: float, dt: float = 1 / 30) -> tuple[np.ndarray, np.ndarray]:
    """A first bearing z0 and a second z1 whose squared Mahalanobis distance to the prediction
    is ``m2``, from the filter's equations written out (defaults: 0.5 deg, psd 0.005, 0.5/s)."""
    sigma, psd, rate_std = math.radians(0.5), 0.005, 0.5
    z0 = np.eye(d)[-1]
    r = sigma**2 * (np.eye(d) - np.outer(z0, z0)) + 0.01 * sigma**2 * np.outer(z0, z0)
    a_pred = r + dt**2 * rate_std**2 * np.eye(d) + psd * dt**3 / 3 * np.eye(d)
    s = a_pred + r  # S = H P H^T + R at the predicted bearing, which is z0
    t = np.eye(d)[0]
    scale = math.sqrt(m2 / float(t @ np.linalg.solve(s, t)))
    return z0, z0 + scale * t


@pytest.mark.parametrize(("d", "m2", "gated"), [(2, 13.0, False), (2, 14.6, True),
                                               (3, 14.6, False), (3, 17.0, True)])
def test_tracker_default_gate_is_the_chi2_999_point_of_the_dimension(
        engine: Tracker, d: int, m2: float, gated: bool) -> None:
    """13.816 for 2 degrees of freedom, 16.266 for 3: a distance of 14.6 passes in 3-D only."""
    z0, z1 = _gate_offset(d, m2)
    tracker = engine(["A"])
    tracker.update(frame(0.0, A=z0))

    tracker.update(frame(1 / 30, A=z1))

    assert tracker.gated_out == int(gated)


def test_tracker_custom_gate_replaces_the_default(engine: Tracker) -> None:
    z0, z1 = _gate_offset(3, 4.0)
    tracker = engine(["A"], gate_chi2=3.0)
    tracker.update(frame(0.0, A=z0))

    tracker.update(frame(1 / 30, A=z1))

    assert tracker.gated_out == 1


@pytest.mark.parametrize("d", [1, 2, 3, 4, 6])
def test_mahalanobis2_is_y_s_inverse_y_in_every_dimension(d: int) -> None:
    rng = np.random.default_rng(d)
    a = rng.normal(size=(d, d))
    s = a @ a.T + 0.1 * np.eye(d)
    y = rng.normal(size=d)
    assert mahalanobis2(y, s) == pytest.approx(float(y @ np.linalg.inv(s) @ y), rel=1e-10)


def test_measurement_noise_of_a_zero_vector_is_isotropic() -> None:
    np.testing.assert_allclose(measurement_noise(np.zeros(3), 0.01), 1e-4 * np.eye(3), atol=1e-18)


def test_home_bearings_for_gives_float64_rows() -> None:
    home = np.eye(3, dtype=np.float32)
    tracked = TrackedBearings(0.0, ("B",), np.zeros((1, 3)))
    out = home_bearings_for(tracked, ("A", "B", "C"), home)
    assert out.dtype == np.float64


def test_tracker_reset_forgets_every_track_and_the_last_stamp(engine: Tracker) -> None:
    tracker = engine(["A"], confirm_frames=1)
    tracker.update(frame(5.0, A=unit(1, 0, 1)))
    assert tracker.usable_ids(5.0) == ("A",)

    tracker.reset()

    assert tracker.usable_ids(5.0) == () and tracker.estimate(5.0).landmark_ids == ()
    tracker.update(frame(1.0, A=unit(0, 1, 1)))  # older than before the reset: taken now
    np.testing.assert_allclose(tracker.estimate(1.0).bearings_ned[0], unit(0, 1, 1))


def test_tracker_keeps_a_track_refreshed_exactly_hold_s_ago(engine: Tracker) -> None:
    """Dropped only when *longer* than hold_s without a measurement (0.25 s is exact in binary)."""
    tracker = engine(["A"], hold_s=0.25, confirm_frames=2)
    tracker.update(frame(0.0, A=unit(1, 0, 1)))

    tracker.update(frame(0.25, A=unit(1, 0, 1)))

    assert tracker.usable_ids(0.25) == ("A",)  # the second measurement confirmed the track
