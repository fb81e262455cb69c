"""The arrival test's fixed-point samples (companion.core.arrival.to_fixed, fixed_mean).

The window's samples are int64 units of 2**-32 (the module's FIXED_POINT_SCALE docstring):
integer sums are exact in any order, which the batched monitor relies on. Expected values
worked by hand in powers of two.
"""

from __future__ import annotations

import numpy as np

from companion.core.arrival import fixed_mean, to_fixed


def test_to_fixed_is_int64_units_of_two_to_the_minus_32() -> None:
    got = to_fixed(np.array([0.5, -0.25, 1.0, 3.0 * 2.0**-33, 1e-10]))
    assert got.dtype == np.int64
    # 0.5 = 2^31 units, -0.25 = -2^30, 1 = 2^32, 1.5 units rounds to even 2, 1e-10 = 0.43 -> 0.
    np.testing.assert_array_equal(got, [2**31, -(2**30), 2**32, 2, 0])
    assert to_fixed(np.array([1, 2])).tolist() == [2**32, 2**33]  # integers in, units out


def test_fixed_mean_divides_the_exact_sum_by_the_count() -> None:
    total = np.array([3 * 2**31, -(2**32), 0], dtype=np.int64)  # 1.5, -1, 0 summed
    got = fixed_mean(total, 3)
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, [0.5, -1.0 / 3.0, 0.0])
    # The sum of samples in any order is the same integer, so the same mean.
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 3))
    fixed = to_fixed(x)
    a = fixed_mean(fixed.sum(axis=0), 200)
    b = fixed_mean(fixed[::-1].sum(axis=0), 200)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(a, x.mean(axis=0), atol=2.0**-32)
