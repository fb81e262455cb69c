"""navigation_field's float path (companion.core.field_one, what navigation_field runs on one
set of bearings) equals navigation_field_batch on the same bearings.

Random inputs in 2-D and 3-D, 1 to 12 landmarks (both ways of taking the pairwise cosines:
the float loop below companion.core.field_one.NUMPY_PAIRS_FROM, numpy's product from it on),
both terminals and both range proxies, guard margins and tangential gains, home sets with
coincident bearings (pairs left out), bearings near the geometric median (v undefined) and
at home (f_t = 0).

Tolerance: none for the field's terms. The float path performs the batched path's operations
in the same order (each IEEE-754 operation rounded once, no fused multiply-add on either
side; sums row after row and coordinate after coordinate as numpy sums an axis shorter than
8; the mean of the deltas as a running sum), so the values are bitwise equal. The one
transcendental, the widest angle's arccos, is numpy's on both sides.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.field import FieldValue, navigation_field, navigation_field_batch
from companion.core.field_one import NUMPY_PAIRS_FROM

SCALARS = ("delta_min", "delta_range", "g_t", "g_n", "s", "delta_abs_max",
           "max_pair_angle_rad")
VECTORS = ("f", "f_t", "f_n", "v", "v_star")


def _units(rng: np.random.Generator, k: int, d: int, spread: float) -> np.ndarray:
    centre = np.zeros(d)
    centre[-1] = 1.0
    u = centre + rng.normal(scale=spread, size=(k, d))
    return np.asarray(u / np.linalg.norm(u, axis=1)[:, None], dtype=np.float64)


def _assert_equal(got: FieldValue, u: np.ndarray, u_star: np.ndarray, **kw: object) -> None:
    b = navigation_field_batch(u, u_star, **kw)  # type: ignore[arg-type]
    for name in VECTORS:
        np.testing.assert_array_equal(getattr(got, name), getattr(b, name), err_msg=name)
    for name in SCALARS:
        assert getattr(got, name) == float(getattr(b, name)), name
    np.testing.assert_array_equal(got.deltas, b.deltas[b.valid])
    want_pair = tuple(int(x) for x in b.pair)
    assert got.pair == want_pair


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("terminal", ["paper", "linear"])
@pytest.mark.parametrize("proxy", ["min", "mean"])
@pytest.mark.parametrize("guard", ["switch", "min"])
def test_float_field_equals_the_batched_field_bit_for_bit(d: int, terminal: str,
                                                          proxy: str, guard: str) -> None:
    rng = np.random.default_rng(hash((d, terminal, proxy, guard)) % 2**32)
    for n in range(60):
        k = int(rng.integers(1, 13))
        u_star = _units(rng, k, d, 0.4)
        if k >= 3 and n % 4 == 0:
            u_star[1] = u_star[0]  # a coincident pair of home bearings
        if n % 5 == 0:
            u = u_star + rng.normal(scale=1e-3, size=u_star.shape)
            u /= np.linalg.norm(u, axis=1)[:, None]
        elif n % 7 == 0:
            u = np.array(u_star)  # at home: f_t = 0
        else:
            u = _units(rng, k, d, 0.5)
        eps = float(rng.uniform(0.01, 0.3))
        margin = float(rng.choice([0.0, 0.01, 0.05]))
        gain = float(rng.choice([1.0, 3.0]))
        got = navigation_field(u, u_star, eps, terminal, proxy, margin,  # type: ignore[arg-type]
                               tangential_gain=gain, guard=guard)  # type: ignore[arg-type]
        _assert_equal(got, u, u_star, eps=eps, terminal=terminal, range_proxy=proxy,
                      guard_margin=margin, tangential_gain=gain, guard=guard)


def test_both_ways_of_taking_the_pairs_are_exercised() -> None:
    assert 2 < NUMPY_PAIRS_FROM <= 12


@pytest.mark.parametrize("d", [2, 3])
def test_float_field_at_the_geometric_median_and_with_one_landmark(d: int) -> None:
    """v undefined (bearings summing to 0) gives f_t = 0 and the Definition's 0 terms; one
    landmark has no pair: both paths agree on every term."""
    u = np.zeros((2, d))
    u[0, 0], u[1, 0] = 1.0, -1.0
    u_star = np.zeros((2, d))
    u_star[0, -1] = u_star[1, -1] = 1.0
    u_star[1, 0] = 0.1
    u_star /= np.linalg.norm(u_star, axis=1)[:, None]
    got = navigation_field(u, u_star, 0.1)
    assert not np.any(got.v) and not np.any(got.f_t)
    _assert_equal(got, u, u_star, eps=0.1)
    one = navigation_field(u[:1], u_star[:1], 0.1, "linear", "mean", 0.01)
    assert one.pair == (-1, -1) and one.delta_min == 0.0 and one.deltas.shape == (0,)
    _assert_equal(one, u[:1], u_star[:1], eps=0.1, terminal="linear", range_proxy="mean",
                  guard_margin=0.01)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_float_field_rejects_a_non_finite_bearing(bad: float) -> None:
    u = np.array([[0.0, 0.0, 1.0], [0.0, bad, 1.0]])
    with pytest.raises(ValueError, match="finite"):
        navigation_field(u, np.array([[0.0, 0.0, 1.0], [0.0, 0.6, 0.8]]), 0.1)
    with pytest.raises(ValueError, match="finite"):
        navigation_field(np.array([[0.0, 0.0, 1.0], [0.0, 0.6, 0.8]]), u, 0.1)
