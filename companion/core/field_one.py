"""The navigation field of one set of bearings in plain Python floats (the companion's fast path).

:func:`companion.core.field.navigation_field_batch` is the one statement of the field (its
module docstring is the maths); on one set of k bearings it pays numpy's per-call overhead
some sixty times (about 50 us at k = 4 on the benchmark machine), more than the arithmetic.
:func:`field_one` is the same computation on floats for :func:`companion.core.field.navigation_field`
(no mask): the same operations in the same order (sums row after row; dot products
coordinate after coordinate, as numpy sums an axis shorter than 8; the pairs in
:func:`companion.core.field.pair_indices` order; the mean of the deltas a running sum), so it
rounds as the batched code does. tests/unit/core/test_field_one.py compares the two over random
inputs in 2-D and 3-D. Bearings of dimension 2 are carried with a zero third coordinate, which
adds an exact 0 to every sum.

Above :data:`NUMPY_PAIRS_FROM` landmarks the pairs (k (k - 1) / 2 dot products) are taken by
numpy on the whole upper triangle at once, as the batched code takes them, and the rest stays
on floats.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

COINCIDENT_COS = 1.0 - 1e-12
_TINY = 1e-12

NUMPY_PAIRS_FROM = 10
"""From this many landmarks on, the pairwise cosines come from one numpy product over the
pairs (k = 10: 45 pairs), below it from a loop on floats (measured faster there; the whole field, min of
30 x 100 calls on the benchmark machine: k = 8 17 us with the loop, 20 us with numpy;
k = 12 25 and 21 us; k = 16 34 and 23 us)."""

Vec = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class HomeOne:
    """What the field needs of u* alone, as floats (per set of home bearings, cached)."""

    finite: bool
    v_star: Vec
    cos: list[float]
    distinct: list[bool]
    all_distinct: bool
    count: int  # pairs with distinct home bearings
    cos_array: np.ndarray
    distinct_array: np.ndarray


@dataclass(frozen=True, slots=True)
class FieldOne:
    """The terms of :class:`companion.core.field.FieldValue` as floats (vectors padded to 3)."""

    f: Vec
    f_t: Vec
    f_n: Vec
    v: Vec
    delta_min: float
    pair_index: int
    has_pair: bool
    delta_range: float
    g_t: float
    s: float
    delta_abs_max: float
    max_pair_angle_rad: float
    deltas: np.ndarray


def _rows(x: list[list[float]]) -> list[Vec]:
    if x and len(x[0]) == 2:
        return [(r[0], r[1], 0.0) for r in x]
    return [(r[0], r[1], r[2]) for r in x]


def _sum(rows: list[Vec]) -> Vec:
    s0 = s1 = s2 = 0.0
    for a0, a1, a2 in rows:
        s0, s1, s2 = s0 + a0, s1 + a1, s2 + a2
    return s0, s1, s2


def _unit(x: Vec) -> tuple[Vec, bool]:
    n = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
    if n > _TINY:
        return (x[0] / n, x[1] / n, x[2] / n), True
    return (0.0, 0.0, 0.0), False


def _pair_cos(rows: list[Vec], u: np.ndarray, pairs: tuple[np.ndarray, np.ndarray]) -> list[float]:
    """u_i . u_j over the pairs i < j in row-major order."""
    k = len(rows)
    if k >= NUMPY_PAIRS_FROM:
        # The batched code's (u_i * u_j) summed over the coordinates in order; numpy's own
        # sum over a short last axis costs one inner loop per pair.
        i, j = pairs
        x = u[i] * u[j]
        total = x[:, 0] + x[:, 1]
        if x.shape[1] == 3:
            total += x[:, 2]
        out: list[float] = total.tolist()
        return out
    cos = []
    for a in range(k):
        a0, a1, a2 = rows[a]
        for b in range(a + 1, k):
            b0, b1, b2 = rows[b]
            cos.append(a0 * b0 + a1 * b1 + a2 * b2)
    return cos


def home_one(u_star: np.ndarray, pairs: tuple[np.ndarray, np.ndarray]) -> HomeOne:
    """The home terms of (k, d) home bearings."""
    rows = _rows(u_star.tolist())
    s = _sum(rows)
    cos = _pair_cos(rows, u_star, pairs)
    distinct = [c < COINCIDENT_COS for c in cos]
    cos_array = np.array(cos, dtype=np.float64)
    distinct_array = np.array(distinct, dtype=bool)
    for x in (cos_array, distinct_array):
        x.setflags(write=False)
    return HomeOne(finite=math.isfinite(s[0] + s[1] + s[2]), v_star=_unit(s)[0], cos=cos,
                   distinct=distinct, all_distinct=all(distinct), count=sum(distinct),
                   cos_array=cos_array, distinct_array=distinct_array)


def field_one(u: np.ndarray, home: HomeOne, pairs: tuple[np.ndarray, np.ndarray], eps: float,
              linear: bool, mean: bool, guard_margin: float, tangential_gain: float,
              guard_min: bool = False) -> FieldOne | None:
    """The field of (k, d) bearings ``u`` against ``home`` (:func:`home_one`); None if a
    bearing is not finite. ``linear``: the ramp (else the paper's bump); ``mean``: the mean
    delta pulls (else the minimum); ``guard_min``: below the margin s is the smaller of the
    pull and the guard's push (``guard="min"`` in companion.core.field), else the push."""
    rows = _rows(u.tolist())
    k = len(rows)
    s = _sum(rows)
    if not (home.finite and math.isfinite(s[0] + s[1] + s[2])):
        return None
    v, v_defined = _unit(s)
    w0, w1, w2 = home.v_star
    v0, v1, v2 = v
    c = v0 * w0 + v1 * w1 + v2 * w2
    f_t = (-(w0 - v0 * c), -(w1 - v1 * c), -(w2 - v2 * c)) if v_defined else (0.0, 0.0, 0.0)
    t0, t1, t2 = _unit(f_t)[0]
    if k >= NUMPY_PAIRS_FROM:
        max_angle, deltas, has, delta_min, p, top, total = _pair_terms_numpy(u, home, pairs)
    else:
        max_angle, deltas, has, delta_min, p, top, total = _pair_terms_floats(rows, u, home,
                                                                              pairs)
    delta_abs_max = max(-delta_min, top) if has else 0.0
    if not mean:
        delta_range = delta_min
    elif k > 1 and has:
        delta_range = total / max(home.count, 1)
    else:
        delta_range = 0.0
    sign = 1.0 if delta_min > 0.0 else (-1.0 if delta_min < 0.0 else 0.0)
    g_t = min(1.0, tangential_gain * math.sqrt(max(0.0, 1.0 - c)))
    if delta_min >= -guard_margin:
        sv = max(0.0, c) * math.copysign(_h(abs(delta_range), eps, linear), delta_range)
    elif guard_min:
        sv = min(max(0.0, c) * math.copysign(_h(abs(delta_range), eps, linear), delta_range),
                 -_h(-(delta_min + guard_margin), eps, linear))
    else:
        sv = -_h(-(delta_min + guard_margin), eps, linear)
    f = (g_t * t0 + sv * v0, g_t * t1 + sv * v1, g_t * t2 + sv * v2)
    return FieldOne(f=f, f_t=f_t, f_n=(sign * v0, sign * v1, sign * v2), v=v,
                    delta_min=delta_min, pair_index=p, has_pair=has, delta_range=delta_range,
                    g_t=g_t, s=sv, delta_abs_max=delta_abs_max, max_pair_angle_rad=max_angle,
                    deltas=deltas)


PairTerms = tuple[float, np.ndarray, bool, float, int, float, float]
"""The widest angle, the valid deltas, whether there is a valid pair, delta_min, the index of
its pair, the largest valid delta and the running sum of the deltas (0 for a pair left out)."""


def _pair_terms_floats(rows: list[Vec], u: np.ndarray, home: HomeOne,
                       pairs: tuple[np.ndarray, np.ndarray]) -> PairTerms:
    cos_now = _pair_cos(rows, u, pairs)
    if len(rows) < 2:
        return 0.0, np.zeros(0), False, 0.0, 0, 0.0, 0.0
    max_angle = float(np.arccos(min(1.0, max(-1.0, min(cos_now)))))
    delta = [a - b for a, b in zip(cos_now, home.cos, strict=True)]
    if home.all_distinct:
        delta_min = min(delta)
        total = 0.0
        for x in delta:
            total = total + x
        return (max_angle, np.array(delta), True, delta_min, delta.index(delta_min), max(delta),
                total)
    valid = home.distinct
    delta = [x if ok else 0.0 for x, ok in zip(delta, valid, strict=True)]
    has = any(valid)
    low = [x if ok else math.inf for x, ok in zip(delta, valid, strict=True)]
    top = max(x if ok else -math.inf for x, ok in zip(delta, valid, strict=True))
    total = 0.0
    for x in delta:
        total = total + x
    return (max_angle, np.array([x for x, ok in zip(delta, valid, strict=True) if ok]), has,
            min(low) if has else 0.0, low.index(min(low)), top, total)


def _pair_terms_numpy(u: np.ndarray, home: HomeOne, pairs: tuple[np.ndarray, np.ndarray]
                      ) -> PairTerms:
    """As :func:`_pair_terms_floats` with one numpy operation over all the pairs per step
    (many landmarks); the same reductions as the batched code (min, max and argmin do not
    depend on the order; the sum runs left to right as ``np.cumsum`` runs it)."""
    i, j = pairs
    x = u[i] * u[j]
    cos_now = x[:, 0] + x[:, 1]
    if x.shape[1] == 3:
        cos_now += x[:, 2]
    max_angle = float(np.arccos(min(1.0, max(-1.0, float(cos_now.min())))))
    delta = cos_now - home.cos_array
    if home.all_distinct:
        p = int(delta.argmin())
        return (max_angle, delta, True, float(delta[p]), p, float(delta.max()),
                float(np.cumsum(delta)[-1]))
    valid = home.distinct_array
    delta = np.where(valid, delta, 0.0)
    has = home.count > 0
    low = np.where(valid, delta, np.inf)
    p = int(low.argmin())
    return (max_angle, delta[valid], has, float(low[p]) if has else 0.0, p,
            float(np.where(valid, delta, -np.inf).max()), float(np.cumsum(delta)[-1]))


def _h(x: float, eps: float, linear: bool) -> float:
    """The terminal h: the ramp min(1, max(0, x / eps)), or the bump r^2 (3 - 2 r) of it."""
    r = min(1.0, max(0.0, x / eps))
    return r if linear else r * r * (3.0 - 2.0 * r)
