"""``numpy.percentile`` (its default ``linear`` method) of a short sequence of floats, in Python.

The companion reports its loop jitter (the p99 lateness of its last 500 periodic ticks, ms)
in every status message, five times a second. ``numpy.percentile`` on a deque of 500 floats
costs about 40 us (a conversion to an array, a partition and numpy's per-call overhead);
sorting the floats in Python and interpolating as numpy does costs about 9 us and gives the
same float (``tests/unit/core/test_quantile.py`` compares them exactly).
"""

from __future__ import annotations

import math
from collections.abc import Iterable


def percentile_linear(values: Iterable[float], q: float) -> float:
    """The ``q``-th percentile (0-100) of finite ``values`` as ``numpy.percentile(values, q)``
    computes it: the sorted values at the virtual index (n - 1) q / 100, interpolated
    linearly between its neighbours with numpy's lerp (from the upper neighbour when the
    weight is 1/2 or more).

    Raises
    ------
    ValueError
        No values.
    """
    s = sorted(values)
    n = len(s)
    if n == 0:
        raise ValueError("percentile of no values")
    index = (n - 1) * (q / 100.0)
    if index >= n - 1:
        return float(s[-1])
    if index < 0:
        return float(s[0])
    lower = math.floor(index)
    a, b = s[lower], s[lower + 1]
    gamma = index - lower
    diff = b - a
    return float(b - diff * (1.0 - gamma) if gamma >= 0.5 else a + diff * gamma)
