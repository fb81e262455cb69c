"""The tracker's hold counts from a frame's receipt when the caller gives it (both engines):
a camera chain that delivers its frames late (a detector 0.15-0.3 s behind on a loaded
computer) must not lose every landmark between two frames, while a landmark the camera
misses is still dropped ``hold_s`` after the frame that last carried it arrived. Times are
multiples of 1/8 s, exact in binary, so the comparisons at the edges are exact."""

from __future__ import annotations

import numpy as np
import pytest

from companion.core.stacked_tracker import StackedBearingTracker
from companion.core.tracker import BearingTracker
from companion.core.types import BearingFrame, Detection

Tracker = type[BearingTracker] | type[StackedBearingTracker]

A = np.array([1.0, 0.0, 1.0]) / np.sqrt(2.0)
B = np.array([0.0, 1.0, 1.0]) / np.sqrt(2.0)
HOLD = 0.25
LAG = 0.25


@pytest.fixture(params=[BearingTracker, StackedBearingTracker], ids=["filterpy", "stacked"])
def engine(request: pytest.FixtureRequest) -> Tracker:
    cls: Tracker = request.param
    return cls


def frame(t: float, **bearings: np.ndarray) -> BearingFrame:
    return BearingFrame(t, tuple(Detection(k, v) for k, v in bearings.items()))


def confirmed(engine: Tracker, lag_s: float | None) -> BearingTracker | StackedBearingTracker:
    """A tracker with A and B confirmed by frames at 0, 1/8, 2/8 s, each received ``lag_s``
    after its capture (None: no receipt time given)."""
    tracker = engine(["A", "B"], hold_s=HOLD, confirm_frames=3)
    for n in range(3):
        t = n / 8
        tracker.update(frame(t, A=A, B=B), None if lag_s is None else t + lag_s)
    return tracker


def test_a_late_frame_keeps_its_landmarks_for_hold_s_after_it_arrived(engine: Tracker) -> None:
    late = confirmed(engine, LAG)
    stamped = confirmed(engine, None)
    last = 2 / 8  # the last frame's capture; received at last + LAG

    # hold_s after the capture but before hold_s after the receipt: kept only with the receipt.
    assert late.usable_ids(last + HOLD + 1 / 8) == ("A", "B")
    assert stamped.usable_ids(last + HOLD + 1 / 8) == ()
    # hold_s after the receipt exactly (kept), and past it (dropped), with the receipt.
    assert late.usable_ids(last + LAG + HOLD) == ("A", "B")
    assert late.usable_ids(last + LAG + HOLD + 1 / 8) == ()
    assert late.lag_s == LAG and stamped.lag_s == 0.0


def test_a_missed_landmark_is_dropped_hold_s_after_the_frame_that_last_carried_it(engine: Tracker) -> None:
    tracker = confirmed(engine, LAG)
    # B alone in the next frames (A missed), each as late: A's last capture stays at 2/8.
    tracker.update(frame(3 / 8, B=B), 3 / 8 + LAG)
    tracker.update(frame(4 / 8, B=B), 4 / 8 + LAG)
    assert tracker.usable_ids(4 / 8 + LAG) == ("A", "B")  # 2/8 s of misses, under hold_s + lag
    # The frame captured at 5/8 finds A unrefreshed for 3/8 s > hold_s: the track is gone.
    tracker.update(frame(5 / 8, B=B), 5 / 8 + LAG)
    assert tracker.usable_ids(5 / 8 + LAG) == ("B",)


def test_the_lag_follows_the_newest_frame_and_a_reset_forgets_it(engine: Tracker) -> None:
    tracker = confirmed(engine, LAG)
    tracker.update(frame(3 / 8, A=A, B=B), 3 / 8)  # on time: the hold counts from the capture
    assert tracker.lag_s == 0.0
    assert tracker.usable_ids(3 / 8 + HOLD + 1 / 8) == ()
    tracker.update(frame(4 / 8, A=A, B=B), 4 / 8 - 1 / 8)  # "received" before its capture: 0
    assert tracker.lag_s == 0.0
    tracker.update(frame(5 / 8, A=A, B=B), 5 / 8 + LAG)
    tracker.reset()
    assert tracker.lag_s == 0.0
