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

The general form (CONTRACT section 7), of which the paper is the default case:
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

Everything is vectorised over pairs (no Python loop) and always finite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np

from companion.core.types import FloatArray

Terminal = Literal["paper", "linear"]
RangeProxy = Literal["min", "mean"]

COINCIDENT_COS = 1.0 - 1e-12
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
    if x <= 0.0:
        return 0.0
    if x >= eps:
        return 1.0
    r = x / eps
    return r * r * (3.0 - 2.0 * r)


def ramp(x: float, eps: float) -> float:
    """The saturated ramp x -> min(1, max(0, x / eps)) (``terminal="linear"``)."""
    if x <= 0.0:
        return 0.0
    return 1.0 if x >= eps else x / eps


_TERMINALS = {"paper": bump, "linear": ramp}


@lru_cache(maxsize=64)
def _pairs(k: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the upper triangle (i < j) for k landmarks."""
    i, j = np.triu_indices(k, 1)
    i.setflags(write=False)
    j.setflags(write=False)
    return i, j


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


def _unit_list(x: list[float]) -> list[float]:
    """x / |x| for a short vector of floats; zeros where |x| <= _TINY or not finite."""
    n = math.sqrt(sum(a * a for a in x))
    if n <= _TINY or not math.isfinite(n):
        return [0.0] * len(x)
    return [a / n for a in x]


@dataclass(frozen=True, slots=True)
class _HomeTerms:
    """What the field needs of u* alone, computed once per set of home bearings."""

    finite: bool
    v_star: list[float]
    v_star_array: FloatArray
    flat: np.ndarray  # flat indices of the (i < j) pairs into a (k, k) matrix
    cos: FloatArray  # u_i*.u_j* over all pairs
    valid: np.ndarray | None  # mask of pairs with distinct desired bearings; None: all
    i: np.ndarray  # row and column of the valid pairs
    j: np.ndarray


_HOME_CACHE: dict[tuple[tuple[int, ...], bytes], _HomeTerms] = {}
_HOME_CACHE_SIZE = 256


def _home_terms(u_star: FloatArray) -> _HomeTerms:
    """:class:`_HomeTerms` of ``u_star``, cached by value (a mission has few landmark subsets)."""
    key = (u_star.shape, u_star.tobytes())
    got = _HOME_CACHE.get(key)
    if got is not None:
        return got
    k = u_star.shape[0]
    sum_star = u_star.sum(axis=0).tolist()
    v_star = _unit_list(sum_star)
    i, j = _pairs(k)
    cos = (u_star @ u_star.T)[i, j]
    ok = cos < COINCIDENT_COS
    valid = None if ok.all() else ok
    flat = i * k + j
    v_star_array = np.array(v_star)
    for a in (flat, cos, v_star_array):
        a.setflags(write=False)
    terms = _HomeTerms(
        finite=all(math.isfinite(a) for a in sum_star),
        v_star=v_star,
        v_star_array=v_star_array,
        flat=flat,
        cos=cos,
        valid=valid,
        i=i if valid is None else i[valid],
        j=j if valid is None else j[valid],
    )
    if len(_HOME_CACHE) >= _HOME_CACHE_SIZE:
        _HOME_CACHE.clear()
    _HOME_CACHE[key] = terms
    return terms


def navigation_field(
    u: FloatArray,
    u_star: FloatArray,
    eps: float,
    terminal: Terminal = "paper",
    range_proxy: RangeProxy = "min",
    guard_margin: float = 0.0,
    *,
    tangential_gain: float = 1.0,
) -> FieldValue:
    """Evaluate the navigation field from bearings alone.

    With the keyword defaults this is the paper exactly (eq. (flowadj)); the
    mission defaults (``terminal="linear"``, ``range_proxy="mean"``,
    ``guard_margin=0.01``) are the robust field (module docstring).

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
        stiffness of the tangential pull (an extension of CONTRACT section 7).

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
    if u.ndim != 2 or u.shape != u_star.shape or u.shape[1] not in (2, 3) or u.shape[0] < 1:
        raise ValueError(f"u and u_star must both have shape (k, d), d in 2, 3; got {u.shape}, "
                         f"{u_star.shape}")
    h = _TERMINALS.get(terminal)
    if h is None:
        raise ValueError(f"terminal must be 'paper' or 'linear', got {terminal!r}")
    if range_proxy not in ("min", "mean"):
        raise ValueError(f"range_proxy must be 'min' or 'mean', got {range_proxy!r}")
    if not eps > 0.0:
        raise ValueError(f"eps must be positive, got {eps}")
    if not guard_margin >= 0.0:
        raise ValueError(f"guard_margin must be >= 0, got {guard_margin}")
    if not tangential_gain > 0.0:
        raise ValueError(f"tangential_gain must be positive, got {tangential_gain}")
    k, d = u.shape
    sum_u = u.sum(axis=0).tolist()
    home = _home_terms(u_star)
    # A NaN or inf anywhere in the bearings reaches these sums.
    if not (home.finite and all(math.isfinite(a) for a in sum_u)):
        raise ValueError("bearings must be finite")

    # 3-vectors as Python floats: a numpy call per 3-vector costs more than the arithmetic.
    v = _unit_list(sum_u)
    v_star = home.v_star
    c = sum(a * b for a, b in zip(v, v_star, strict=True))
    v_defined = any(v)

    # eq. (flowt): P(v) v* = v* - v (v.v*) for unit v; undefined (so 0) without v.
    f_t = [-(b - a * c) for a, b in zip(v, v_star, strict=True)] if v_defined else [0.0] * d
    f_t_unit = _unit_list(f_t)

    cos_now = np.take(u @ u.T, home.flat)
    max_angle = math.acos(min(1.0, max(-1.0, float(cos_now.min())))) if k > 1 else 0.0
    delta = cos_now - home.cos
    if home.valid is not None:
        delta = delta[home.valid]
    i, j = home.i, home.j
    if delta.size:
        p = int(delta.argmin())
        delta_min = float(delta[p])
        pair = (int(i[p]), int(j[p]))
        delta_range = delta_min if range_proxy == "min" else float(delta.sum()) / delta.size
        delta_abs_max = max(-delta_min, float(delta.max()))
    else:
        delta_min = 0.0
        pair = (-1, -1)
        delta_range = 0.0
        delta_abs_max = 0.0

    # eq. (flown): sign(delta_i^j^) v.
    f_n = [math.copysign(1.0, delta_min) * a for a in v] if delta_min != 0.0 else [0.0] * d

    g_t = min(1.0, tangential_gain * math.sqrt(max(0.0, 1.0 - c)))
    if delta_min >= -guard_margin:
        s = max(0.0, c) * math.copysign(h(abs(delta_range), eps), delta_range)
        if delta_range == 0.0:
            s = 0.0
    else:
        s = -h(-(delta_min + guard_margin), eps)
    f = [g_t * a + s * b for a, b in zip(f_t_unit, v, strict=True)]
    return FieldValue(
        f=np.array(f),
        f_t=np.array(f_t),
        f_n=np.array(f_n),
        v=np.array(v),
        v_star=home.v_star_array,
        delta_min=delta_min,
        pair=pair,
        delta_range=delta_range,
        g_t=g_t,
        g_n=abs(s),
        s=s,
        delta_abs_max=delta_abs_max,
        max_pair_angle_rad=max_angle,
        deltas=delta,
    )
