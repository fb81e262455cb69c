"""``tracker.engine: stacked`` is the filterpy tracker, batched: both engines, same frames.

Long random sequences with everything a camera does (noise, dropouts, false
detections far off the track, 20 deg outliers, jittered stamps, stale and
repeated frames, landmarks leaving for longer than the hold, a duplicated
detection): the two engines must make the same gate decisions (counters equal
after every frame) and give the same estimates at every control time.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core.measurement import add_angular_noise
from companion.core.stacked_tracker import StackedBearingTracker
from companion.core.tracker import BearingTracker
from companion.core.types import BearingFrame, Detection


def _unit(v: np.ndarray) -> np.ndarray:
    out: np.ndarray = v / np.linalg.norm(v, axis=-1, keepdims=True)
    return out


def random_frames(seed: int, k: int, d: int, n: int) -> list[BearingFrame]:
    """n camera frames of k landmarks moving on the sphere, with every kind of fault."""
    rng = np.random.default_rng(seed)
    base = _unit(rng.normal(size=(k, d)))
    drift = 0.3 * rng.normal(size=(k, d))
    sigma = math.radians(0.5)
    gone_until = np.zeros(k)
    frames = []
    t = 0.0
    for _ in range(n):
        t += 1 / 30 + rng.uniform(-0.004, 0.004)
        truth = _unit(base + drift * math.sin(0.4 * t) * np.array([1.0] * d))
        meas = add_angular_noise(truth, sigma, rng)
        dets = []
        for i in range(k):
            if rng.random() < 0.01:
                gone_until[i] = t + rng.uniform(0.2, 0.8)  # an occlusion, maybe past hold_s
            if t < gone_until[i] or rng.random() < 0.1:
                continue
            z = meas[i]
            roll = rng.random()
            if roll < 0.03:
                z = _unit(rng.normal(size=d))  # a false detection anywhere
            elif roll < 0.05:
                axis = _unit(rng.normal(size=d))
                z = _unit(z + math.tan(math.radians(20.0)) * _unit(axis - (axis @ z) * z))
            sig = None if rng.random() < 0.7 else sigma * rng.uniform(0.5, 2.0)
            dets.append(Detection(f"L{i}", z, sig))
        if rng.random() < 0.05:
            dets.append(Detection("unknown", _unit(rng.normal(size=d))))
        if dets and rng.random() < 0.02:
            dets.append(Detection(dets[0].landmark_id, dets[0].bearing_ned))  # repeated id
        stamp = t if rng.random() > 0.02 else t - 0.5  # a late, stale frame
        frames.append(BearingFrame(stamp, tuple(dets)))
    return frames


def assert_same(frames: list[BearingFrame], k: int, **kwargs: float) -> tuple[int, int]:
    """Both engines on ``frames``; returns (measurements used, estimates compared non-empty)."""
    ids = [f"L{i}" for i in range(k)]
    used = estimated = 0
    a = BearingTracker(ids, **kwargs)  # type: ignore[arg-type]
    b = StackedBearingTracker(ids, **kwargs)  # type: ignore[arg-type]
    for frame in frames:
        a.update(frame)
        b.update(frame)
        assert (a.last_accepted, a.gated_out) == (b.last_accepted, b.gated_out)
        used += b.last_accepted
        for lead in (0.0, 0.02, 0.35):
            ta = a.estimate(frame.stamp_s + lead)
            tb = b.estimate(frame.stamp_s + lead)
            assert ta.landmark_ids == tb.landmark_ids
            assert ta.bearings_ned.shape == tb.bearings_ned.shape
            np.testing.assert_allclose(tb.bearings_ned, ta.bearings_ned, rtol=0, atol=1e-9)
            # The rate outputs too (the safety filter reads them; inf lags compare equal).
            for got, want in ((tb.rates_ned, ta.rates_ned), (tb.rate_sigma, ta.rate_sigma),
                              (tb.rate_lag_s, ta.rate_lag_s)):
                assert got is not None and want is not None and got.shape == want.shape
                assert np.allclose(got, want, rtol=1e-7, atol=1e-9), (got, want)
            estimated += bool(tb.landmark_ids)
    return used, estimated


@pytest.mark.parametrize(("seed", "k", "d"), [(1, 4, 3), (2, 16, 3), (3, 6, 2), (4, 1, 3)])
def test_stacked_engine_matches_filterpy_on_a_faulty_camera(seed: int, k: int, d: int) -> None:
    frames = random_frames(seed, k, d, 600)

    used, estimated = assert_same(frames, k)

    # The sequence exercises the filter, not only its faults: measurements the filters used
    # (gate passed or a new track), not raw detections, and estimates of confirmed tracks.
    assert used > 300
    assert estimated > 3 * 600 // 2


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    k=st.integers(1, 8),
    noise_deg=st.floats(0.1, 3.0),
    hold_s=st.floats(0.0, 1.0),
    confirm=st.integers(1, 4),
)
def test_stacked_engine_matches_filterpy_for_any_settings(
    seed: int, k: int, noise_deg: float, hold_s: float, confirm: int
) -> None:
    frames = random_frames(seed, k, 3, 120)

    assert_same(frames, k, noise_deg=noise_deg, hold_s=hold_s, confirm_frames=confirm)


def test_stacked_engine_gates_at_least_once_in_the_fault_sequence() -> None:
    """The comparison above would be weak if the gate never fired: it does, often."""
    frames = random_frames(1, 4, 3, 600)
    tracker = StackedBearingTracker([f"L{i}" for i in range(4)])
    for frame in frames:
        tracker.update(frame)

    assert tracker.gated_out > 20


def test_stacked_engine_applies_an_id_repeated_three_times_in_order() -> None:
    a = _unit(np.array([1.0, 0.0, 1.0]))
    frames = [BearingFrame(n / 30, (Detection("L0", a), Detection("L1", a))) for n in range(5)]
    b = _unit(np.array([1.0, 0.01, 1.0]))
    c = _unit(np.array([1.0, -0.01, 1.0]))
    frames.append(BearingFrame(6 / 30, (Detection("L0", a), Detection("L0", b),
                                        Detection("L0", c), Detection("L1", a))))
    frames += [BearingFrame(n / 30, (Detection("L0", a),)) for n in range(7, 10)]

    used, estimated = assert_same(frames, 2)

    assert used == 2 * 5 + 4 + 3 and estimated > 0
