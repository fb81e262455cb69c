"""companion/core/snapshot.py: the statistics the module docstring defines, case by case.

Written for the survivors of the mutmut 3.10 run of 2026-12-16 (docs/testing.md); the
averaging on noisy frames and the refusals are in tests/unit/test_snapshot.py. Expected values
are worked out here from the definitions: u_i* = sum_k b_ik / |sum_k b_ik| over the *unit*
bearings, spread the RMS angle about it, a landmark never seen has zeros and NaN, and a
snapshot is accepted only when every spread is *below* the limit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.snapshot import SnapshotCriteria, summarise_snapshot
from companion.core.types import BearingFrame, Detection

ONE = SnapshotCriteria(min_frames=1, min_seen_fraction=0.0)


def frames(*bearings: list[float] | np.ndarray, lid: str = "A") -> list[BearingFrame]:
    return [BearingFrame(float(i), (Detection(lid, np.asarray(b)),)) for i, b in enumerate(bearings)]


def test_a_landmark_never_seen_has_a_zero_3_vector_and_nan_spread() -> None:
    result = summarise_snapshot(frames([1.0, 0.0, 0.0]), ["A", "B"], ONE)

    b = result.stats[1]
    assert (b.landmark_id, b.frames_seen) == ("B", 0) and math.isnan(b.spread_rad)
    assert b.bearing_ned.shape == (3,) and b.bearing_ned.tolist() == [0.0, 0.0, 0.0]


def test_one_frame_is_its_own_mean_with_no_spread() -> None:
    u = np.array([0.0, 0.6, 0.8])

    (s,) = summarise_snapshot(frames(u), ["A"], ONE).stats

    np.testing.assert_allclose(s.bearing_ned, u, atol=1e-15)
    assert s.spread_rad == pytest.approx(0.0, abs=1e-15)


def test_bearings_are_made_unit_before_they_are_averaged() -> None:
    """North twice as long as east: the mean of the unit vectors is still 45 deg between them,
    each 45 deg from it (a length-weighted mean would lean to north)."""
    (s,) = summarise_snapshot(frames([2.0, 0.0, 0.0], [0.0, 1.0, 0.0]), ["A"], ONE).stats

    h = math.sqrt(0.5)
    np.testing.assert_allclose(s.bearing_ned, [h, h, 0.0], atol=1e-15)
    assert s.spread_rad == pytest.approx(math.radians(45.0), abs=1e-12)


def test_float32_bearings_are_averaged_in_double() -> None:
    rng = np.random.default_rng(3)
    rows = rng.normal([0.3, -0.5, 0.8], 0.01, size=(40, 3)).astype(np.float32)

    (s32,) = summarise_snapshot(frames(*rows), ["A"], ONE).stats
    (s64,) = summarise_snapshot(frames(*rows.astype(np.float64)), ["A"], ONE).stats

    np.testing.assert_array_equal(s32.bearing_ned, s64.bearing_ned)
    assert s32.spread_rad == s64.spread_rad


def test_the_spread_limit_is_strict() -> None:
    """A spread equal to the limit is not below it: still bearings (spread exactly 0) are
    refused by a limit of 0."""
    still = frames(*([[1.0, 0.0, 0.0]] * 5))

    (s,) = summarise_snapshot(still, ["A"], ONE).stats
    zero = summarise_snapshot(still, ["A"], SnapshotCriteria(max_spread_rad=0.0, min_frames=1))

    assert s.spread_rad == 0.0
    assert not zero.accepted and "not steady" in (zero.refusal or "")
