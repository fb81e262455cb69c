"""bench/sitl/measure.py: the rest, velocity-bias and stream-gap measures on hand-made traces."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.sitl.measure import stream_gaps, time_to_rest, velocity_bias


def test_time_to_rest_waits_for_slow_and_near_for_a_second() -> None:
    t = np.arange(0.0, 10.0, 0.02)
    north = np.where(t < 5.0, 1.0 - 0.2 * t, 0.0)
    pos = np.column_stack([north, np.zeros_like(t), np.zeros_like(t)])
    vel = np.column_stack([np.where(t < 5.0, -0.2, 0.0), np.zeros_like(t), np.zeros_like(t)])
    # within 0.5 m from t = 2.5 s, but at 0.2 m/s (not under it) until the stop at 5 s
    assert time_to_rest(t, pos, vel, np.zeros(3), 0.5) == pytest.approx(5.0)
    assert time_to_rest(t[t < 5.8], pos[t < 5.8], vel[t < 5.8], np.zeros(3), 0.5) is None


def test_velocity_bias_averages_only_truly_still_stretches() -> None:
    t = np.arange(0.0, 20.0, 0.04)
    moving = (t >= 5.0) & (t < 10.0)
    true_v = np.zeros((len(t), 3))
    true_v[moving, 0] = 0.5
    reported = true_v + np.array([0.02, -0.01, 0.0])
    reported[moving] += np.array([0.3, 0.3, 0.0])  # a large error while moving must not count
    lpn = np.column_stack([t, np.zeros((len(t), 3)), reported])
    out = velocity_bias(lpn, t, true_v, 0.0, 20.0)
    assert out["mean_error_ned_m_s"] == pytest.approx([0.02, -0.01, 0.0], abs=1e-6)
    assert out["horizontal_bias_m_s"] == pytest.approx(math.hypot(0.02, 0.01), abs=1e-4)
    assert 14.0 <= out["still_s"] <= 15.0


def test_stream_gaps_counts_only_long_silences_in_the_window() -> None:
    t = np.concatenate([np.arange(0.0, 5.0, 0.02), np.arange(5.6, 8.0, 0.02), [9.0]])
    gaps = stream_gaps(t, 0.0, 8.5)
    assert gaps["count"] == 1
    assert gaps["max_s"] == pytest.approx(0.62, abs=0.01)
