"""Both tracker engines' ``estimate`` (on floats, companion.core.tracker.predict_floats) equal the
batched formulation, companion.core.stacked_tracker.stacked_estimate and stacked_rates, on the
same filter states.

Random frames in 2-D and 3-D (noise, misses, a landmark that goes stale, one never seen),
predicted to control times between and after the frames. Tolerance: none. predict_floats
performs stacked_estimate's and stacked_rates' operations in their order (each IEEE-754
operation rounded once, sums coordinate after coordinate as numpy sums an axis shorter than
8), so the values are bitwise equal.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.stacked_tracker import (
    StackedBearingTracker,
    StackedTracks,
    stacked_estimate,
    stacked_rates,
    stacked_usable,
)
from companion.core.tracker import BearingTracker
from companion.core.types import BearingFrame, Detection

IDS = ("A", "B", "C", "D", "E")


def _frames(rng: np.random.Generator, d: int, n: int) -> list[BearingFrame]:
    centre = np.zeros(d)
    centre[-1] = 1.0
    base = centre + rng.normal(scale=0.3, size=(len(IDS), d))
    drift = rng.normal(scale=0.05, size=(len(IDS), d))
    out = []
    for f in range(n):
        t = 100.0 + f / 30.0
        dets = []
        for i, lid in enumerate(IDS[:-1]):  # E is never seen
            if rng.random() < 0.1 or (lid == "D" and f > n // 2):  # misses; D goes stale
                continue
            b = base[i] + drift[i] * (t - 100.0) + rng.normal(scale=0.005, size=d)
            dets.append(Detection(lid, b / np.linalg.norm(b)))
        out.append(BearingFrame(t, tuple(dets)))
    return out


def _stacked_from(tracker: BearingTracker, d: int) -> StackedTracks:
    tracks = StackedTracks.empty((len(IDS),), d)
    for i, lid in enumerate(IDS):
        tr = tracker._tracks.get(lid)
        if tr is None:
            continue
        tracks.u[i], tracks.w[i] = tr.x[:d], tr.x[d:]
        tracks.a[i], tracks.b[i], tracks.c[i] = tr.P[:d, :d], tr.P[:d, d:], tr.P[d:, d:]
        tracks.stamp[i], tracks.last_seen[i] = tr.stamp_s, tr.last_seen_s
        tracks.confirmed[i], tracks.active[i] = tr.confirmed, True
    return tracks


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("engine", ["filterpy", "stacked"])
def test_estimate_on_floats_equals_the_stacked_functions(d: int, engine: str) -> None:
    rng = np.random.default_rng(d + (10 if engine == "stacked" else 0))
    tracker = (StackedBearingTracker if engine == "stacked" else BearingTracker)(IDS)
    compared = 0
    for frame in _frames(rng, d, 60):
        tracker.update(frame)
        for lead in (0.0, 0.013, 0.2):
            t = frame.stamp_s + lead
            got = tracker.estimate(t)
            tracks = (tracker._tracks if isinstance(tracker, StackedBearingTracker)
                      else _stacked_from(tracker, d))
            usable = stacked_usable(tracks, t, tracker.hold_s)
            rows = np.flatnonzero(usable)
            assert got.landmark_ids == tuple(IDS[i] for i in rows)
            if not rows.size:
                continue
            rates, sigma, lag = stacked_rates(tracks, t, usable, tracker.rate_psd)
            np.testing.assert_array_equal(got.bearings_ned, stacked_estimate(tracks, t, usable)[rows])
            np.testing.assert_array_equal(got.rates_ned, rates[rows])
            np.testing.assert_array_equal(got.rate_sigma, sigma[rows])
            np.testing.assert_array_equal(got.rate_lag_s, lag[rows])
            compared += len(rows)
    assert compared > 300


def test_a_new_track_reports_an_infinite_lag() -> None:
    """tan(B) = 0 on a new track (no rate yet): the lag is infinite, the rate zero."""
    tracker = BearingTracker(("A",), confirm_frames=1)
    tracker.update(BearingFrame(1.0, (Detection("A", np.array([0.0, 0.6, 0.8])),)))
    got = tracker.estimate(1.0)
    assert got.rate_lag_s is not None and got.rates_ned is not None
    assert got.rate_lag_s[0] == math.inf
    np.testing.assert_array_equal(got.rates_ned[0], 0.0)
