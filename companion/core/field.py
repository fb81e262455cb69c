"""The navigation field of Karimian & Tron, "Bearing-Only Navigation with Field
of View Constraints", section III, in 2-D and 3-D, and its general form.

Notation (the paper's): u_i are the current unit bearings to the k landmarks,
u_i* the desired (home) ones, in the same order.

- v = sum u_i / |sum u_i|, v* = sum u_i* / |sum u_i*|                 (eq. v)
- delta_ij = u_i.u_j - u_i*.u_j*                                     (eq. delta)
- (i^, j^) = argmin over pairs with u_i* != u_j* of delta_ij         (eq. chosenpair)
- f_t = -P(v) v*,  P(v) = I - v v^T / |v|^2                          (eq. flowt)
- f_n = sign(delta_i^j^) v                                           (eq. flown)
- f° = f / |f|, and f° = 0 where |f| = 0 or f is undefined           (Definition)
- b_eps(x) = 0 (x <= 0), 3x²/eps² - 2x³/eps³ (0 <= x <= eps), 1      (eq. bump)
- g_t = min(1, sqrt(1 - v.v*)),
  g_n = max(0, v.v*) b_eps(delta) + b_eps(-delta)                    (eq. flowadj)
- f = g_t f_t° + g_n f_n°

The general form (docs/interfaces.md), of which the paper is the default case:
over the pairs with distinct desired bearings, delta_min = min delta_ij and
delta_range = delta_min (``range_proxy="min"``) or the mean of those delta_ij
(``"mean"``); h = b_eps (``terminal="paper"``) or the saturated ramp
x -> min(1, max(0, x / eps)) (``"linear"``); m = ``guard_margin``::

    s = max(0, v.v*) sign(delta_range) h(|delta_range|)   if delta_min >= -m
    s = -h(-(delta_min + m))                               otherwise
    f = g_t f_t° + s v,   g_t = min(1, sqrt(1 - v.v*)),   g_n = |s|

With m = 0, ``min`` and ``paper`` this is eq. (flowadj) term by term: for
delta > 0 only b_eps(delta) is non-zero and f_n° = +v; for delta < 0 only
b_eps(-delta) is and f_n° = -v.

``guard="min"`` (an extension; ``"switch"``, the form above, is the default) takes, below
the margin, the smaller of the two: s = min(pull, -h(-(delta_min + m))), the pull being the
first line's. With ``"switch"`` and m > 0 (or ``mean``) s jumps at delta_min = -m from the
pull to -h(0) = 0, and where the pull repels too (delta_range < 0) the field has a spurious
near-zero on that boundary on the line v = v*, 0.04-0.22 m from home on the bench's worlds,
where a soft law settles and no arrival test can pass (|delta| = m there). With ``"min"`` s
is continuous there whenever the pull repels, and it is unchanged deeper in (the push
saturates at -1) and wherever the pull attracts. With ``min``, m = 0 and either terminal
it is the paper still: the pull below 0 is -max(0, v.v*) h(-delta) >= -h(-delta).

Everything is vectorised over pairs (no Python loop) and always finite, and
broadcasts over a leading batch axis (:func:`navigation_field_batch`, with a mask
for the landmarks each episode tracks): the batched lockstep engine evaluates the
field of many episodes in one call of the same code that ``navigation_field``
runs for one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np

from companion.core.batchops import (
    any_last,
    argmin_last,
    count_last,
    dot_last,
    max_last,
    min_last,
    norm_last,
    running_sum_last,
    sum_rows,
)
from companion.core.field_one import COINCIDENT_COS as _COINCIDENT_COS
from companion.core.field_one import HomeOne, field_one, home_one
from companion.core.types import FloatArray

Terminal = Literal["paper", "linear"]
RangeProxy = Literal["min", "mean"]
Guard = Literal["switch", "min"]

COINCIDENT_COS = _COINCIDENT_COS
"""Two desired bearings with a cosine above this count as equal in eq. (chosenpair)."""

_TINY = 1e-12
"""Norms at or below this are 'zero' for the Definition of f° (and for v)."""


@dataclass(frozen=True, slots=True)
class FieldValue:
    """The navigation field and its terms at one set of bearings.

    Attributes
    ----------
    f : FloatArray
        The combined field f = g_t f_t° + s v, shape (d,).
    f_t, f_n : FloatArray
        The un-normalised tangential and normal fields, eqs. (flowt), (flown).
        Zero where undefined (v undefined at the geometric median).
    v, v_star : FloatArray
        Normalised sums of current and desired bearings (zero if undefined).
    delta_min : float
        delta_{i^ j^}, the minimum of eq. (delta) over pairs with distinct
        desired bearings (0 if there is no such pair).
    pair : tuple[int, int]
        (i^, j^) of eq. (chosenpair), i < j; (-1, -1) if there is no valid pair.
    delta_range : float
        The proxy that pulls toward the landmarks: delta_min or the mean delta.
    g_t, g_n : float
        Gains of eq. (flowadj) (g_n = |s| in the general form).
    s : float
        Signed normal gain: f's component along v.
    delta_abs_max : float
        max over valid pairs of |delta_ij| (used by the arrival test).
    max_pair_angle_rad : float
        The widest angle between any two current bearings (FOV margin).
    deltas : FloatArray
        delta_ij over the pairs with distinct desired bearings, in (i, j)
        row-major order (i < j), for the arrival test's averages.
    """

    f: FloatArray
    f_t: FloatArray
    f_n: FloatArray
    v: FloatArray
    v_star: FloatArray
    delta_min: float
    pair: tuple[int, int]
    delta_range: float
    g_t: float
    g_n: float
    s: float
    delta_abs_max: float
    max_pair_angle_rad: float
    deltas: FloatArray

    @property
    def angle_to_home_rad(self) -> float:
        """angle(v, v*), radians."""
        c = float(self.v @ self.v_star)
        return math.acos(min(1.0, max(-1.0, c)))


def bump(x: float, eps: float) -> float:
    """The paper's cubic bump b_eps of eq. (bump): 0, 3x²/eps² - 2x³/eps³, 1."""
    return float(_bump(np.float64(x), eps))


def ramp(x: float, eps: float) -> float:
    """The saturated ramp x -> min(1, max(0, x / eps)) (``terminal="linear"``)."""
    return float(_ramp(np.float64(x), eps))


def _bump(x: FloatArray | np.float64, eps: FloatArray | float) -> FloatArray:
    # r clipped to [0, 1]: r² (3 - 2r) is then exactly 0 at or below 0 and 1 at or above eps.
    r = np.minimum(1.0, np.maximum(0.0, x / eps))
    out: FloatArray = r * r * (3.0 - 2.0 * r)
    return out


def _ramp(x: FloatArray | np.float64, eps: FloatArray | float) -> FloatArray:
    out: FloatArray = np.minimum(1.0, np.maximum(0.0, x / eps))
    return out


_TERMINALS = {"paper": _bump, "linear": _ramp}


@lru_cache(maxsize=64)
def _pairs(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the upper triangle (i < j) for k landmarks."""
    i, j = np.triu_indices(k, 1)
    i.setflags(write=False)
    j.setflags(write=False)
    return i, j


def pair_indices(k: int) -> tuple[np.ndarray, np.ndarray]:
    """(i, j) of the k(k-1)/2 pairs i < j in row-major order: the order of ``deltas``."""
    return _pairs(k)


def eps_upper_bound(u_star: FloatArray, fov_rad: float) -> float:
    """Section IV-C: eps must be below min over p != q of u_p*.u_q* - cos(phi_FOV).

    Parameters
    ----------
    u_star : FloatArray
        Desired unit bearings, shape (k, d), k >= 2.
    fov_rad : float
        phi_FOV, full apex angle of the camera cone, radians.
    """
    u_star = np.asarray(u_star, dtype=np.float64)
    i, j = _pairs(u_star.shape[0])
    cos = (u_star @ u_star.T)[i, j]
    return float(cos.min() - math.cos(fov_rad))


def _unit(x: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """(x / |x| along the last axis, |x| > _TINY); zeros where |x| <= _TINY (Definition of f°).

    ``x`` is finite (the caller checked), so an infinite norm can only come from overflow,
    and x / inf is the 0 the Definition asks for too.
    """
    n = norm_last(x)[..., None]
    ok = n > _TINY
    out: FloatArray = x / np.where(ok, n, np.inf)
    return out, ok[..., 0]


@dataclass(frozen=True, slots=True)
class _HomeTerms:
    """What the field needs of u* alone: computed once per set of home bearings when
    there is no mask (a mission has few landmark subsets)."""

    finite: bool
    sum_star: FloatArray
    v_star: FloatArray
    cos: FloatArray  # u_i*.u_j* over all pairs
    distinct: np.ndarray  # pairs with distinct desired bearings
    all_distinct: bool


_HOME_CACHE: dict[tuple[tuple[int, ...], bytes], _HomeTerms] = {}
_HOME_CACHE_SIZE = 256


def _home_terms(u_star: FloatArray) -> _HomeTerms:
    i, j = _pairs(u_star.shape[-2])
    cos = dot_last(u_star[..., i, :], u_star[..., j, :])
    distinct = cos < COINCIDENT_COS
    sum_star = sum_rows(u_star)
    return _HomeTerms(finite=math.isfinite(sum_star.sum()), sum_star=sum_star,
                      v_star=_unit(sum_star)[0], cos=cos, distinct=distinct,
                      all_distinct=bool(distinct.all()))


def _home_terms_cached(u_star: FloatArray) -> _HomeTerms:
    key = (u_star.shape, u_star.tobytes())
    got = _HOME_CACHE.get(key)
    if got is None:
        got = _home_terms(u_star)
        for a in (got.sum_star, got.v_star, got.cos, got.distinct):
            a.setflags(write=False)
        if len(_HOME_CACHE) >= _HOME_CACHE_SIZE:
            _HOME_CACHE.clear()
        _HOME_CACHE[key] = got
    return got


@dataclass(frozen=True, slots=True)
class FieldBatch:
    """The navigation field and its terms over a leading batch shape B (``u`` was (B, k, d)).

    The attributes of :class:`FieldValue` as arrays, shapes (B, d) for vectors and (B,)
    for scalars, plus:

    Attributes
    ----------
    pair_index : np.ndarray
        (B,) int: the index of (i^, j^) in :func:`pair_indices` order (rows of ``u``, of
        all k rows also under a mask); meaningless where ``has_pair`` is False.
    has_pair : np.ndarray
        (B,) bool: there is a valid pair (else delta_min = delta_range = 0).
    deltas : FloatArray
        (B, k(k-1)/2): delta_ij over every pair in :func:`pair_indices` order, 0 where
        the pair is not valid.
    valid : np.ndarray
        (B, k(k-1)/2) bool: both rows in the mask and distinct desired bearings.
    """

    f: FloatArray
    f_t: FloatArray
    f_n: FloatArray
    v: FloatArray
    v_star: FloatArray
    delta_min: FloatArray
    pair_index: np.ndarray
    has_pair: np.ndarray
    delta_range: FloatArray
    g_t: FloatArray
    s: FloatArray
    delta_abs_max: FloatArray
    max_pair_angle_rad: FloatArray
    deltas: FloatArray
    valid: np.ndarray

    @property
    def g_n(self) -> FloatArray:
        """|s|, (B,)."""
        out: FloatArray = np.abs(self.s)
        return out

    @property
    def pair(self) -> np.ndarray:
        """(B, 2) int: (i^, j^) of eq. (chosenpair), (-1, -1) where there is no valid pair."""
        i, j = _pairs(self.v.shape[-1] and round(0.5 + math.sqrt(0.25 + 2 * self.deltas.shape[-1])))
        if i.size == 0:  # one landmark: no pair to index
            none: np.ndarray = np.full((*self.has_pair.shape, 2), -1)
            return none
        out: np.ndarray = np.where(self.has_pair[..., None],
                                   np.stack([i[self.pair_index], j[self.pair_index]], axis=-1), -1)
        return out

    @property
    def angle_to_home_rad(self) -> FloatArray:
        """angle(v, v*), radians, (B,)."""
        out: FloatArray = np.arccos(np.minimum(1.0, np.maximum(-1.0, dot_last(self.v, self.v_star))))
        return out


def _check_options(terminal: str, range_proxy: str, eps: float | FloatArray,
                   guard_margin: float | FloatArray, tangential_gain: float | FloatArray,
                   guard: str = "switch") -> Callable[[FloatArray, float | FloatArray], FloatArray]:
    """The terminal h; ValueError for an unknown option or a constant out of range."""
    h = _TERMINALS.get(terminal)
    if h is None:
        raise ValueError(f"terminal must be 'paper' or 'linear', got {terminal!r}")
    if range_proxy not in ("min", "mean"):
        raise ValueError(f"range_proxy must be 'min' or 'mean', got {range_proxy!r}")
    if guard not in ("switch", "min"):
        raise ValueError(f"guard must be 'switch' or 'min', got {guard!r}")
    if not (eps > 0.0 if isinstance(eps, float | int) else np.all(np.greater(eps, 0.0))):
        raise ValueError(f"eps must be positive, got {eps}")
    if not (guard_margin >= 0.0 if isinstance(guard_margin, float | int)
            else np.all(np.greater_equal(guard_margin, 0.0))):
        raise ValueError(f"guard_margin must be >= 0, got {guard_margin}")
    if not (tangential_gain > 0.0 if isinstance(tangential_gain, float | int)
            else np.all(np.greater(tangential_gain, 0.0))):
        raise ValueError(f"tangential_gain must be positive, got {tangential_gain}")
    return h


def navigation_field_batch(
    u: FloatArray,
    u_star: FloatArray,
    eps: float | FloatArray,
    terminal: Terminal = "paper",
    range_proxy: RangeProxy = "min",
    guard_margin: float | FloatArray = 0.0,
    *,
    tangential_gain: float | FloatArray = 1.0,
    mask: np.ndarray | None = None,
    guard: Guard = "switch",
) -> FieldBatch:
    """:func:`navigation_field` over a leading batch shape: the one implementation of the field.

    ``navigation_field(u, u_star, ...)`` on (k, d) is this function on one set of
    bearings. Here ``u`` and ``u_star`` are (B, k, d) (B any leading shape, also none;
    ``u_star`` may also be (k, d), shared), ``eps``, ``guard_margin`` and
    ``tangential_gain`` scalars or arrays of shape B (``guard`` common to the batch), and
    ``mask`` (B, k) picks the rows
    each field is evaluated on (the landmarks tracked now): the field of the masked rows
    alone, with v* their mean home bearing, exactly as if they were passed without the
    others. Sums run in row
    order (a row left out adds an exact 0) and the pairs' mean is a running sum, so a
    masked evaluation rounds exactly as the same rows passed alone.

    Raises
    ------
    ValueError
        As :func:`navigation_field`.
    """
    u = np.asarray(u, dtype=np.float64)
    u_star = np.asarray(u_star, dtype=np.float64)
    if (u.ndim < 2 or u_star.shape[-2:] != u.shape[-2:] or u.shape[-1] not in (2, 3)
            or u.shape[-2] < 1):
        raise ValueError(f"u and u_star must both have shape (..., k, d), d in 2, 3; got "
                         f"{u.shape}, {u_star.shape}")
    h = _check_options(terminal, range_proxy, eps, guard_margin, tangential_gain, guard)
    k = u.shape[-2]
    i, j = _pairs(k)
    if mask is None:
        home = _home_terms_cached(u_star) if u_star.ndim == 2 else _home_terms(u_star)
        both = None
        valid = home.distinct
        all_valid = home.all_distinct
    else:
        m = np.asarray(mask, dtype=bool)
        u = np.where(m[..., None], u, 0.0)
        home = _home_terms(np.where(m[..., None], u_star, 0.0))
        both = m[..., i] & m[..., j]
        valid = both & home.distinct
        all_valid = False
    sum_u = sum_rows(u)
    # A NaN or inf anywhere in the bearings reaches these sums.
    if not (home.finite and math.isfinite(sum_u.sum())):
        raise ValueError("bearings must be finite")

    v, v_defined = _unit(sum_u)
    v_star = home.v_star
    c = dot_last(v, v_star)

    # eq. (flowt): P(v) v* = v* - v (v.v*) for unit v; undefined (so 0) without v.
    f_t = np.where(v_defined[..., None], -(v_star - v * c[..., None]), 0.0)
    f_t_unit, _ = _unit(f_t)

    cos_now = dot_last(u[..., i, :], u[..., j, :])
    if k < 2:
        widest = np.full(cos_now.shape[:-1], np.inf)
    elif both is None:
        widest = min_last(cos_now)
    else:
        widest = min_last(np.where(both, cos_now, np.inf))
    max_angle = np.arccos(np.minimum(1.0, np.maximum(-1.0, widest)))
    if k < 2 or both is not None:
        max_angle = np.where(widest == np.inf, 0.0, max_angle)
    delta = cos_now - home.cos
    has: np.ndarray
    if k < 2:  # no pair (and an empty all() is True: test k first)
        has = np.zeros(delta.shape[:-1], dtype=bool)
        delta_min = np.zeros(has.shape)
        p = np.zeros(has.shape, dtype=np.int64)
        top = np.zeros(has.shape)
    elif all_valid:
        has = np.ones(delta.shape[:-1], dtype=bool)
        delta_min = min_last(delta)
        p = argmin_last(delta)
        top = max_last(delta)
    else:
        delta = np.where(valid, delta, 0.0)
        has = np.asarray(any_last(np.broadcast_to(valid, delta.shape)))
        low = np.where(valid, delta, np.inf)
        p = argmin_last(low)
        delta_min = np.where(has, min_last(low), 0.0)
        top = max_last(np.where(valid, delta, -np.inf))
    delta_abs_max = np.where(has, np.maximum(-delta_min, top), 0.0)
    if range_proxy == "min":
        delta_range = delta_min
    else:
        count = count_last(np.broadcast_to(valid, delta.shape)) if not all_valid else delta.shape[-1]
        delta_range = np.where(has, running_sum_last(delta) / np.maximum(count, 1), 0.0) \
            if k > 1 else np.zeros(has.shape)

    # eq. (flown): sign(delta_i^j^) v (0 where delta is 0).
    f_n = np.sign(delta_min)[..., None] * v

    g_t = np.minimum(1.0, tangential_gain * np.sqrt(np.maximum(0.0, 1.0 - c)))
    margin = guard_margin
    # h(0) = 0 for both terminals, so s = 0 where delta_range = 0 as the general form says.
    pull = np.maximum(0.0, c) * np.copysign(h(np.abs(delta_range), eps), delta_range)
    push = -h(-(delta_min + margin), eps)
    if guard == "min":
        push = np.minimum(pull, push)
    s = np.where(delta_min >= -margin, pull, push)
    f = g_t[..., None] * f_t_unit + s[..., None] * v
    return FieldBatch(
        f=f, f_t=f_t, f_n=f_n, v=v, v_star=v_star, delta_min=delta_min, pair_index=p,
        has_pair=has, delta_range=delta_range, g_t=g_t, s=s, delta_abs_max=delta_abs_max,
        max_pair_angle_rad=max_angle, deltas=delta,
        valid=valid if valid.shape == delta.shape else np.broadcast_to(valid, delta.shape),
    )


def navigation_field(
    u: FloatArray,
    u_star: FloatArray,
    eps: float,
    terminal: Terminal = "paper",
    range_proxy: RangeProxy = "min",
    guard_margin: float = 0.0,
    *,
    tangential_gain: float = 1.0,
    guard: Guard = "switch",
) -> FieldValue:
    """Evaluate the navigation field from bearings alone.

    With the keyword defaults this is the paper exactly (eq. (flowadj)); the
    mission defaults (``terminal="linear"``, ``range_proxy="mean"``,
    ``guard_margin=0.01``) are the robust field (module docstring). It is
    :func:`navigation_field_batch` on one set of bearings.

    Parameters
    ----------
    u : FloatArray
        Current unit bearings to the landmarks, shape (k, d), d in {2, 3}.
    u_star : FloatArray
        Desired unit bearings, same shape and landmark order.
    eps : float
        Width of b_eps or of the ramp, in cosine units; > 0.
    terminal : {"paper", "linear"}
        h: the paper's cubic bump, or the saturated ramp.
    range_proxy : {"min", "mean"}
        delta_range: the chosen pair's delta (paper), or the mean over pairs.
    guard_margin : float
        m >= 0, cosine units: the FOV-guard branch starts at delta_min < -m.
    tangential_gain : float
        c_t > 0 in g_t = min(1, c_t sqrt(1 - v.v*)); 1 is the paper. Near home g_t is
        about c_t theta / sqrt(2) (theta the angle between v and v*), so c_t scales the
        stiffness of the tangential pull (an extension of docs/interfaces.md).
    guard : {"switch", "min"}
        Below the margin: the guard's push alone (the general form), or the smaller of the
        pull and the push (continuous at delta_min = -m where the pull repels; an
        extension, module docstring).

    Returns
    -------
    FieldValue
        Always finite.

    Raises
    ------
    ValueError
        Shapes differ, k < 1, d not in {2, 3}, a non-finite bearing, eps <= 0,
        or an unknown option.
    """
    u = np.asarray(u, dtype=np.float64)
    u_star = np.asarray(u_star, dtype=np.float64)
    if u.ndim != 2 or u.shape != u_star.shape:
        raise ValueError(f"u and u_star must both have shape (k, d), d in 2, 3; got {u.shape}, "
                         f"{u_star.shape}")
    if u.shape[1] in (2, 3) and u.shape[0] >= 1:
        return _navigation_field_floats(u, u_star, eps, terminal, range_proxy, guard_margin,
                                        tangential_gain, guard)
    b = navigation_field_batch(u, u_star, eps, terminal, range_proxy, guard_margin,
                               tangential_gain=tangential_gain, guard=guard)
    has = bool(b.has_pair)
    i, j = _pairs(u.shape[0])
    p = int(b.pair_index)
    return FieldValue(
        f=b.f,
        f_t=b.f_t,
        f_n=b.f_n,
        v=b.v,
        v_star=b.v_star,
        delta_min=float(b.delta_min),
        pair=(int(i[p]), int(j[p])) if has else (-1, -1),
        delta_range=float(b.delta_range),
        g_t=float(b.g_t),
        g_n=abs(float(b.s)),
        s=float(b.s),
        delta_abs_max=float(b.delta_abs_max),
        max_pair_angle_rad=float(b.max_pair_angle_rad),
        deltas=b.deltas if b.valid.all() else b.deltas[b.valid],
    )


_HOME_ONE: dict[tuple[tuple[int, ...], bytes], tuple[HomeOne, FloatArray]] = {}
_check_options_once = lru_cache(maxsize=64)(_check_options)
""":func:`_check_options` for the same few settings every tick (an invalid one raises on
every call: lru_cache keeps no exception)."""


@lru_cache(maxsize=64)
def _pair_list(k: int) -> list[tuple[int, int]]:
    """:func:`_pairs` as (i, j) Python ints, in its order."""
    i, j = _pairs(k)
    return list(zip(i.tolist(), j.tolist(), strict=True))


def _navigation_field_floats(u: FloatArray, u_star: FloatArray, eps: float, terminal: Terminal,
                             range_proxy: RangeProxy, guard_margin: float,
                             tangential_gain: float, guard: Guard = "switch") -> FieldValue:
    """:func:`navigation_field` by :func:`companion.core.field_one.field_one`: the batched
    field's operations on floats (the same rounding), without numpy's per-call overhead."""
    try:
        _check_options_once(terminal, range_proxy, eps, guard_margin, tangential_gain, guard)
    except TypeError:  # an array among them (not hashable), or a wrong type: checked as is
        _check_options(terminal, range_proxy, eps, guard_margin, tangential_gain, guard)
    k, d = u.shape
    pairs = _pairs(k)
    key = (u_star.shape, u_star.tobytes())
    got = _HOME_ONE.get(key)
    if got is None:
        home = home_one(u_star, pairs)
        v_star = np.array(home.v_star[:d])
        v_star.setflags(write=False)
        got = (home, v_star)
        if len(_HOME_ONE) >= _HOME_CACHE_SIZE:
            _HOME_ONE.clear()
        _HOME_ONE[key] = got
    home, v_star = got
    one = field_one(u, home, pairs, eps, terminal == "linear", range_proxy == "mean",
                    guard_margin, tangential_gain, guard == "min")
    if one is None:
        raise ValueError("bearings must be finite")
    return FieldValue(
        f=np.array(one.f[:d]), f_t=np.array(one.f_t[:d]), f_n=np.array(one.f_n[:d]),
        v=np.array(one.v[:d]), v_star=v_star, delta_min=one.delta_min,
        pair=_pair_list(k)[one.pair_index] if one.has_pair else (-1, -1),
        delta_range=one.delta_range, g_t=one.g_t, g_n=abs(one.s), s=one.s,
        delta_abs_max=one.delta_abs_max, max_pair_angle_rad=one.max_pair_angle_rad,
        deltas=np.asarray(one.deltas),  # field_one's own array, made for this call
    )
