"""The hold-last ablation: the newest measured bearing per landmark, until hold_s after its stamp."""

from __future__ import annotations

import numpy as np

from companion.core.bearing_hold import HeldBearings
from companion.core.types import BearingFrame, Detection

A, B = np.array([0.0, 0.0, 1.0]), np.array([0.6, 0.0, 0.8])


def frame(t: float, **dets: np.ndarray) -> BearingFrame:
    return BearingFrame(t, tuple(Detection(k, v) for k, v in dets.items()))


def test_held_bearings_newest_per_landmark_in_mission_order() -> None:
    held = HeldBearings(("A", "B"), hold_s=0.5)
    held.update(frame(1.0, B=B, A=A, Z=A))
    held.update(frame(1.1, A=B))

    got = held.estimate(1.2)

    assert (got.stamp_s, got.landmark_ids) == (1.2, ("A", "B"))
    np.testing.assert_array_equal(got.bearings_ned, np.vstack([B, B]))
    assert held.landmark_ids == ("A", "B") and held.hold_s == 0.5


def test_held_bearings_dropped_after_hold_s_kept_at_it() -> None:
    held = HeldBearings(("A", "B"), hold_s=0.5)
    held.update(frame(1.0, A=A))
    held.update(frame(1.25, B=B))

    assert held.estimate(1.5).landmark_ids == ("A", "B")  # A exactly 0.5 s old: kept
    assert held.estimate(1.625).landmark_ids == ("B",)
    empty = held.estimate(9.0)
    assert empty.landmark_ids == () and empty.bearings_ned.shape == (0, 3)
