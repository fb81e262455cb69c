"""companion.core.quantile.percentile_linear is numpy.percentile's default method, exactly."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core.quantile import percentile_linear


@pytest.mark.parametrize("n", [1, 2, 3, 7, 100, 101, 499, 500])
@pytest.mark.parametrize("q", [0.0, 1.0, 25.0, 50.0, 90.0, 99.0, 99.9, 100.0])
def test_equal_to_numpy_on_random_latencies(n: int, q: float) -> None:
    rng = np.random.default_rng(n)
    for _ in range(20):
        x = rng.exponential(0.3, n).tolist()
        assert percentile_linear(x, q) == float(np.percentile(x, q))


@settings(max_examples=300, deadline=None)
@given(values=st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=60),
       q=st.floats(0.0, 100.0))
def test_equal_to_numpy_on_any_finite_values(values: list[float], q: float) -> None:
    assert percentile_linear(values, q) == float(np.percentile(values, q))


def test_no_values_is_an_error() -> None:
    with pytest.raises(ValueError, match="no values"):
        percentile_linear([], 99.0)
