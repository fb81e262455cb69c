"""companion/core/field.py at its edges (found by a mutation run, docs/testing.md):
``navigation_field`` is the field of one set of bearings, shape (k, d) (its docstring);
a batch, even of one, is ``navigation_field_batch``'s and is refused up front with the
ValueError the docstring names (the mutant let it through to a TypeError deep inside).
``navigation_field_batch`` keeps FieldBatch's documented shapes and dtypes over a batch of
one-landmark and two-landmark fields, and takes a 0/1 mask as the boolean one."""

from __future__ import annotations

import numpy as np
import pytest

from companion.core.field import navigation_field, navigation_field_batch

U = np.eye(3)[:2]  # two unit bearings, 90 deg apart


@pytest.mark.parametrize("batch", [1, 2])
def test_navigation_field_refuses_a_batch_of_bearing_sets(batch: int) -> None:
    u = np.broadcast_to(U, (batch, 2, 3))
    with pytest.raises(ValueError, match=r"shape \(k, d\)"):
        navigation_field(u, u, 0.1)


def test_navigation_field_refuses_a_single_bearing_vector() -> None:
    with pytest.raises(ValueError, match=r"shape \(k, d\)"):
        navigation_field(U[0], U[0], 0.1)


def test_a_batch_of_one_landmark_fields_has_the_documented_shapes() -> None:
    # FieldBatch: (B, d) vectors, (B,) scalars, has_pair (B,) bool, pair_index (B,) int.
    # One landmark, u = x, u* = y: no pair, so s = 0 and f = g_t P(v) (-v*) / |.|: with
    # v.v* = 0, g_t = min(1, sqrt(1 - 0)) = 1 and f = -y.
    b = navigation_field_batch(np.broadcast_to([[1.0, 0.0, 0.0]], (4, 1, 3)),
                               np.array([[0.0, 1.0, 0.0]]), 0.1)
    for name in ("delta_min", "delta_range", "g_t", "s", "delta_abs_max", "max_pair_angle_rad",
                 "has_pair", "pair_index"):
        assert getattr(b, name).shape == (4,), name
    assert b.has_pair.dtype == np.bool_ and not b.has_pair.any()
    assert np.issubdtype(b.pair_index.dtype, np.integer)
    assert b.deltas.shape == b.valid.shape == (4, 0)
    np.testing.assert_array_equal(b.max_pair_angle_rad, np.zeros(4))
    np.testing.assert_allclose(b.f, np.broadcast_to([0.0, -1.0, 0.0], (4, 3)), atol=1e-15)
    np.testing.assert_array_equal(b.pair, np.full((4, 2), -1))


def test_a_batch_of_two_landmark_fields_has_the_documented_shapes() -> None:
    b = navigation_field_batch(np.broadcast_to(U, (4, 2, 3)),
                               np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), 0.1)
    assert b.has_pair.shape == (4,) and b.has_pair.dtype == np.bool_ and b.has_pair.all()
    np.testing.assert_array_equal(b.pair, np.broadcast_to([0, 1], (4, 2)))


def test_an_integer_mask_counts_as_booleans() -> None:
    # Three landmarks, the third left out: a 0/1 mask is the boolean one (valid stays bool,
    # so ~valid is its complement, not a bitwise -1/-2).
    u = np.array([[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]] * 2)
    u_star = np.array([[0.6, 0.8, 0.0], [0.0, 1.0, 0.0], [0.0, 0.6, 0.8]])
    mask = np.array([[True, True, False], [True, False, True]])
    want = navigation_field_batch(u, u_star, 0.1, mask=mask)
    got = navigation_field_batch(u, u_star, 0.1, mask=mask.astype(np.int64))
    assert got.valid.dtype == np.bool_
    np.testing.assert_array_equal(~got.valid, ~want.valid)
    np.testing.assert_array_equal(got.valid, [[True, False, False], [False, True, False]])
    np.testing.assert_array_equal(got.f, want.f)
