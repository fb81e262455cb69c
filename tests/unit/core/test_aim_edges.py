"""companion/core/aim.py at its edges (found by a mutation run, docs/testing.md): the mask
reaches both rules through aim_axis_batch, a mask of 0/1 integers counts as booleans, one
bearing is its own axis, a degenerate set has none, and a batch of no landmarks has the
documented shapes. Expected values by hand or from the rows passed alone."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.aim import aim_axis_batch, enclosing_axis, enclosing_axis_batch


def _unit(x: np.ndarray) -> np.ndarray:
    out: np.ndarray = x / np.linalg.norm(x, axis=-1, keepdims=True)
    return out


# Two close bearings and one far off to the side, which the mask leaves out.
U = _unit(np.array([[0.1, 0.0, 1.0], [-0.1, 0.0, 1.0], [1.0, 0.0, 0.2]]))
MASK = np.array([True, True, False])


def test_aim_axis_batch_passes_the_mask_to_the_mean_rule() -> None:
    axis, ok = aim_axis_batch("mean", U, MASK)
    assert bool(ok)
    np.testing.assert_allclose(axis, [0.0, 0.0, 1.0], atol=1e-12)  # the two rows' mean


def test_aim_axis_batch_passes_the_mask_to_the_enclosing_rule() -> None:
    axis, ok = aim_axis_batch("enclosing", U, MASK)
    assert bool(ok)
    np.testing.assert_allclose(axis, [0.0, 0.0, 1.0], atol=1e-12)  # their midpoint


def test_an_integer_mask_counts_as_booleans() -> None:
    want, want_r, want_ok = enclosing_axis_batch(U, MASK)
    got, got_r, got_ok = enclosing_axis_batch(U, MASK.astype(np.int64))
    np.testing.assert_array_equal(got, want)
    assert float(got_r) == float(want_r) and bool(got_ok) is bool(want_ok) is True
    assert float(want_r) == pytest.approx(math.atan2(0.1, 1.0), abs=1e-12)


def test_one_bearing_is_its_own_axis() -> None:
    u = _unit(np.array([[0.3, -0.2, 0.9]]))
    got = enclosing_axis(u)
    assert got is not None
    np.testing.assert_allclose(got, u[0], atol=1e-15)


def test_a_set_of_zero_vectors_has_no_axis() -> None:
    assert enclosing_axis(np.zeros((2, 3))) is None


def test_a_batch_of_no_landmarks_is_undefined_with_the_documented_shapes() -> None:
    axis, radius, ok = enclosing_axis_batch(np.zeros((4, 0, 3)))
    assert axis.shape == (4, 3) and radius.shape == (4,) and ok.shape == (4,)
    assert ok.dtype == np.bool_ and not ok.any()
    assert np.all(axis == 0.0) and np.all(radius == np.inf)


def test_opposite_bearings_have_a_half_turn_cone_about_one_of_them() -> None:
    # No cone under a half turn holds two opposite bearings: the answer is one of them, at
    # pi (not the zero midpoint, and never NaN when u.(-u) rounds below -1).
    rng = np.random.default_rng(5)
    a = _unit(rng.normal(size=(500, 3)))
    u = np.stack([a, -a], axis=-2)
    axis, radius, ok = enclosing_axis_batch(u)
    assert ok.all()
    np.testing.assert_allclose(np.linalg.norm(axis, axis=-1), 1.0, atol=1e-12)
    assert not np.isnan(radius).any()
    np.testing.assert_allclose(radius, math.pi, atol=1e-7)
