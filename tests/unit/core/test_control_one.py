"""double_integrator_accel on one vehicle (floats) equals double_integrator_accel_batch.

Random fields, velocities and gains in 2-D and 3-D, with speeds above and below max_speed and
commands above and below max_accel, so every branch runs. Tolerance: none. The float path
performs the batched function's operations in its order (each IEEE-754 operation rounded
once; the dot products coordinate after coordinate as numpy sums an axis shorter than 8).
"""

from __future__ import annotations

import numpy as np
import pytest

from companion.core.control import (
    DoubleIntegratorGains,
    double_integrator_accel,
    double_integrator_accel_batch,
)


@pytest.mark.parametrize("d", [2, 3])
def test_one_vehicle_equals_the_batch_bit_for_bit(d: int) -> None:
    rng = np.random.default_rng(d)
    branches = set()
    for _ in range(500):
        gains = DoubleIntegratorGains(accel_gain=rng.uniform(0.5, 8.0),
                                      damping_per_s=rng.uniform(0.2, 3.0),
                                      max_accel_m_s2=rng.uniform(0.5, 5.0),
                                      max_speed_m_s=rng.uniform(0.5, 5.0))
        f = rng.normal(scale=0.7, size=d)
        v = rng.normal(scale=3.0, size=d)
        got = double_integrator_accel(f, v, gains)
        want = double_integrator_accel_batch(f[None], v[None], gains.accel_gain,
                                             gains.damping_per_s, gains.max_accel_m_s2,
                                             gains.max_speed_m_s)[0]
        np.testing.assert_array_equal(got, want)
        fast = np.linalg.norm(v) > gains.max_speed_m_s
        raw = gains.accel_gain * f - gains.damping_per_s * v
        branches.add((bool(fast), bool(np.linalg.norm(raw) > gains.max_accel_m_s2)))
    assert branches == {(False, False), (False, True), (True, False), (True, True)}
