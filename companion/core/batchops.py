"""Reductions over a short axis that stay fast on a long batch axis.

numpy reduces along a short axis (3 coordinates, k landmarks, k(k-1)/2 pairs) with
one inner loop per output element, so ``x.sum(axis=-1)`` of a (2048, 3) array costs
five times three explicit additions, and ``min`` over (2048, 6) fourteen times five
explicit minima (measured). These helpers do the explicit version when there are many
outputs and call numpy otherwise; both give bitwise the same result: sums run left to
right as numpy runs them (numpy adds sequentially along a non-last axis and along a
last axis shorter than 8, the only sums these helpers take over the last axis), and
min, max, argmin (the first minimum), any and all do not depend on the order.
"""

from __future__ import annotations

import numpy as np

from companion.core.types import FloatArray

_MANY = 32
"""From this many output elements on, explicit element-wise operations are faster..."""

_SHORT = 8
"""... along an axis this long or shorter (beyond it, one numpy reduction is faster)."""


def _many(x: np.ndarray, axis: int) -> bool:
    return x.ndim > 1 and x.shape[axis] <= _SHORT and x.size // x.shape[axis] >= _MANY


def sum_last(x: FloatArray) -> FloatArray:
    """x.sum(axis=-1), left to right; the last axis must be shorter than 8."""
    n = x.shape[-1]
    if n >= 8:
        raise ValueError(f"sum_last is for short axes (< 8), got {n}")
    if n == 0 or not _many(x, -1):
        out: FloatArray = x.sum(axis=-1)
        return out
    acc = x[..., 0].copy()
    for i in range(1, n):
        acc += x[..., i]
    return acc


def dot_last(a: FloatArray, b: FloatArray) -> FloatArray:
    """(a * b).sum(axis=-1) over a short last axis (vectors of 2 or 3 coordinates)."""
    return sum_last(a * b)


def norm_last(x: FloatArray) -> FloatArray:
    """sqrt((x * x).sum(axis=-1)) over a short last axis."""
    out: FloatArray = np.sqrt(sum_last(x * x))
    return out


def sum_rows(x: FloatArray) -> FloatArray:
    """x.sum(axis=-2), row after row (as numpy sums along a non-last axis)."""
    n = x.shape[-2]
    if n == 0 or not _many(x, -2):
        out: FloatArray = x.sum(axis=-2)
        return out
    acc = x[..., 0, :].copy()
    for i in range(1, n):
        acc += x[..., i, :]
    return acc


def min_last(x: FloatArray) -> FloatArray:
    """x.min(axis=-1) (the axis non-empty)."""
    if not _many(x, -1):
        out: FloatArray = x.min(axis=-1)
        return out
    acc = x[..., 0].copy()
    for i in range(1, x.shape[-1]):
        np.minimum(acc, x[..., i], out=acc)
    return acc


def max_last(x: FloatArray) -> FloatArray:
    """x.max(axis=-1) (the axis non-empty)."""
    if not _many(x, -1):
        out: FloatArray = x.max(axis=-1)
        return out
    acc = x[..., 0].copy()
    for i in range(1, x.shape[-1]):
        np.maximum(acc, x[..., i], out=acc)
    return acc


def argmin_last(x: FloatArray) -> np.ndarray:
    """x.argmin(axis=-1): the index of the first minimum (the axis non-empty, no NaN)."""
    if not _many(x, -1):
        out: np.ndarray = x.argmin(axis=-1)
        return out
    best = x[..., 0].copy()
    index = np.zeros(best.shape, dtype=np.int64)
    for i in range(1, x.shape[-1]):
        lower = x[..., i] < best
        best = np.where(lower, x[..., i], best)
        index[lower] = i
    return index


def any_last(x: np.ndarray) -> np.ndarray:
    """x.any(axis=-1) for a boolean array."""
    if x.shape[-1] == 0 or not _many(x, -1):
        out: np.ndarray = np.asarray(x.any(axis=-1))
        return out
    acc = x[..., 0].copy()
    for i in range(1, x.shape[-1]):
        acc |= x[..., i]
    return acc


def all_last(x: np.ndarray) -> np.ndarray:
    """x.all(axis=-1) for a boolean array."""
    if x.shape[-1] == 0 or not _many(x, -1):
        out: np.ndarray = np.asarray(x.all(axis=-1))
        return out
    acc = x[..., 0].copy()
    for i in range(1, x.shape[-1]):
        acc &= x[..., i]
    return acc


def count_last(x: np.ndarray) -> np.ndarray:
    """x.sum(axis=-1) for a boolean array: how many are True."""
    if x.shape[-1] == 0 or not _many(x, -1):
        out: np.ndarray = x.sum(axis=-1)
        return out
    acc = x[..., 0].astype(np.int64)
    for i in range(1, x.shape[-1]):
        acc += x[..., i]
    return acc


def running_sum_last(x: FloatArray) -> FloatArray:
    """The sum over the last axis (any length) strictly left to right, as
    ``np.cumsum(x, axis=-1)[..., -1]`` (0 for an empty axis)."""
    n = x.shape[-1]
    if n == 0:
        return np.zeros(x.shape[:-1])
    if not _many(x, -1):
        out: FloatArray = np.cumsum(x, axis=-1)[..., -1]
        return out
    acc = x[..., 0].copy()
    for i in range(1, n):
        acc += x[..., i]
    return acc
