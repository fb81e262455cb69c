"""companion/core/batchops.py: each short-axis reduction gives numpy's own result, bitwise, on
both of its paths (numpy's reduction for few outputs or a long axis, explicit element-wise
operations for many outputs along a short axis), and at the edges (empty axes, ties, k = 8).

The expected values are numpy's reductions and hand-written sums, never the helpers.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from companion.core import batchops as bo

# (outputs, axis length): few outputs; many outputs on a short axis (the explicit path);
# many outputs on the longest short axis; a long axis.
# Three axes with many outputs, the middle axis unlike the last (an index of axis 1 for -1
# shows).
SHAPES = [(3, 4), (40, 3), (64, 8), (40, 9), (2, 5, 6), (1, 1), (8, 6, 3), (20, 4, 5)]


def data(shape: tuple[int, ...], seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=shape)


def same(got: np.ndarray, want: np.ndarray) -> None:
    got, want = np.asarray(got), np.asarray(want)
    assert got.shape == want.shape and got.dtype == want.dtype
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("shape", [s for s in SHAPES if s[-1] < 8])
def test_sum_last_is_numpy_sum_left_to_right(shape: tuple[int, ...]) -> None:
    x = data(shape)

    same(bo.sum_last(x), x.sum(axis=-1))
    same(bo.dot_last(x, 2 * x), (x * (2 * x)).sum(axis=-1))
    same(bo.norm_last(x), np.sqrt((x * x).sum(axis=-1)))


def test_sum_last_adds_in_order() -> None:
    # 1e16 + 1 - 1e16 is 0 left to right (1 is lost), 1 in another order.
    x = np.tile([1e16, 1.0, -1e16], (40, 1))

    same(bo.sum_last(x), np.zeros(40))


def test_sum_last_refuses_a_long_axis_and_takes_seven() -> None:
    with pytest.raises(ValueError, match=r"^sum_last is for short axes \(< 8\), got 8$"):
        bo.sum_last(np.zeros((40, 8)))
    x = data((40, 7))
    same(bo.sum_last(x), x.sum(axis=-1))


@pytest.mark.parametrize("n", [0, 1])
def test_sum_last_of_an_empty_or_single_axis(n: int) -> None:
    x = data((40, n))

    same(bo.sum_last(x), x.sum(axis=-1))
    same(bo.sum_rows(data((40, n, 3))), data((40, n, 3)).sum(axis=-2))


@pytest.mark.parametrize("shape", [(3, 4, 3), (40, 3, 3), (64, 8, 2), (40, 9, 3), (1, 1, 3)])
def test_sum_rows_is_numpy_sum_over_rows(shape: tuple[int, ...]) -> None:
    x = data(shape)

    same(bo.sum_rows(x), x.sum(axis=-2))


def test_sum_rows_of_one_set_of_rows() -> None:
    x = data((5, 3))

    same(bo.sum_rows(x), x.sum(axis=0))


@pytest.mark.parametrize("shape", SHAPES)
@pytest.mark.parametrize(("helper", "reference"), [
    (bo.min_last, lambda x: x.min(axis=-1)),
    (bo.max_last, lambda x: x.max(axis=-1)),
    (bo.argmin_last, lambda x: x.argmin(axis=-1)),
    (bo.running_sum_last, lambda x: np.cumsum(x, axis=-1)[..., -1]),
])
def test_reductions_equal_numpy(shape: tuple[int, ...], helper: Callable[..., np.ndarray],
                                reference: Callable[..., np.ndarray]) -> None:
    x = data(shape, seed=3)

    same(helper(x), reference(x))


def test_argmin_last_gives_the_first_of_equal_minima() -> None:
    x = np.tile([3.0, -1.0, 2.0, -1.0, -1.0], (40, 1))
    x[5] = [-2.0, -2.0, 0.0, 0.0, -2.0]

    got = bo.argmin_last(x)

    assert got.dtype == np.int64 or got.dtype == np.intp
    assert got[0] == 1 and got[5] == 0 and set(got[:5]) == {1}


def test_min_and_max_with_infinities() -> None:
    x = np.full((40, 3), np.inf)
    x[:, 1] = -np.inf
    x[7, 2] = 5.0

    same(bo.min_last(x), x.min(axis=-1))
    same(bo.max_last(x), x.max(axis=-1))


def test_running_sum_last_of_an_empty_axis_is_zero() -> None:
    same(bo.running_sum_last(np.zeros((40, 0))), np.zeros(40))
    same(bo.running_sum_last(np.zeros((3, 0))), np.zeros(3))
    same(bo.running_sum_last(np.zeros((4, 10, 0))), np.zeros((4, 10)))


def test_running_sum_last_adds_in_order_on_a_long_axis() -> None:
    x = np.tile([1e16, 1.0, -1e16, 1.0] * 3, (40, 1))

    same(bo.running_sum_last(x), np.cumsum(x, axis=-1)[..., -1])
    assert bo.running_sum_last(x)[0] == 1.0  # 1e16 + 1 = 1e16; - 1e16 = 0; + 1 = 1 ...


@pytest.mark.parametrize("shape", [*SHAPES, (40, 0), (3, 0), (4, 10, 0)])
def test_boolean_reductions_equal_numpy(shape: tuple[int, ...]) -> None:
    x = data(shape, seed=5) > 0.3

    same(bo.any_last(x), x.any(axis=-1))
    same(bo.all_last(x), x.all(axis=-1))
    same(bo.count_last(x), x.sum(axis=-1))


@pytest.mark.parametrize("value", [True, False])
def test_boolean_reductions_of_constant_rows(value: bool) -> None:
    x = np.full((40, 5), value)
    x[3, 2] = not value

    want_any = np.full(40, value)
    want_any[3] = True
    want_all = np.full(40, value)
    want_all[3] = False
    counts = np.full(40, 5 if value else 0)
    counts[3] = 4 if value else 1
    same(bo.any_last(x), want_any)
    same(bo.all_last(x), want_all)
    same(bo.count_last(x), counts)


def test_explicit_path_does_not_write_into_its_input() -> None:
    x = data((40, 4))
    b = x > 0
    keep, keep_b = x.copy(), b.copy()

    for helper in (bo.sum_last, bo.min_last, bo.max_last, bo.argmin_last, bo.running_sum_last):
        helper(x)
    bo.sum_rows(data((40, 4, 3)))
    for helper in (bo.any_last, bo.all_last, bo.count_last):
        helper(b)

    same(x, keep)
    same(b, keep_b)
