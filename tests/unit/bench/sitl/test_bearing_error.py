"""bench/sitl/bearing_error.py: the angle between a flown bearing and the true one, at the
truth interpolated to the tick's time, on a hand-made trace."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.sitl.bearing_error import bearing_errors_deg


def test_errors_are_the_angles_to_the_truth_at_the_tick_time() -> None:
    # The vehicle moves north at 1 m/s, 10 m above landmark L at the origin's ground.
    truth = np.array([[0.0, 0.0, 0.0, -10.0, 1.0, 0.0, 0.0],
                      [2.0, 2.0, 0.0, -10.0, 1.0, 0.0, 0.0]])
    landmarks = {"L": [1.0, 0.0, 0.0]}
    # At t = 1 s it is right above L: the true bearing is straight down. One bearing is exact,
    # one tilted 1 deg; a tick outside the truth's span is left out.
    tilt = math.radians(1.0)
    ticks = [(1.0, {"L": [0.0, 0.0, 1.0]}), (1.0, {"L": [math.sin(tilt), 0.0, math.cos(tilt)]}),
             (5.0, {"L": [0.0, 0.0, 1.0]})]
    errs, speeds = bearing_errors_deg(ticks, truth, landmarks)
    assert errs == pytest.approx([0.0, 1.0], abs=1e-6)
    assert speeds == pytest.approx([1.0, 1.0])
