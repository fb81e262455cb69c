"""Where the gimbal aims: the mean bearing, or the centre of the smallest enclosing cone.

The camera sees landmark i while angle(u_i, axis) <= fov / 2. The shipped rule aims at the
mean bearing v = s / |s|, s = sum_i u_i (:func:`companion.core.control.gimbal_axis`): cheap,
smooth, and it averages the bearings' noise over every landmark, but it is not the axis that
leaves the most room. The axis that does is the centre c of the *smallest enclosing cone*
of the bearings (the smallest spherical cap that holds them): it maximises min_i u_i . c,
so with it every landmark is at most the cone's half-angle r from the axis, r <= the
mean's worst angle, always. Where a few landmarks sit on one side (three landmarks, two of
them close), the mean is pulled toward the cluster and the room it leaves for the far one
is smaller by degrees: on the harsh bench's default-world start 4 the truth path leaves
0.75 deg around the mean and 3.25 deg around the enclosing cone's centre
(docs/safety.md).

**The enclosing cone, exactly.** The smallest cap holding points of a sphere (all in an
open hemisphere) is fixed by at most d of them (d = 2: its two extreme points, whose
bisector is the centre; d = 3: two points, the centre their midpoint, or three, the centre
the pole of the circle through them), as the smallest enclosing ball of points in the plane
is (Welzl 1991; the cap's centre is also the direction of the minimum-norm point of the
bearings' convex hull: max over |c| = 1 of min_i u_i . c). So the centre is among the
candidates: every bearing, every pair's normalised midpoint, and (d = 3) every triple's
pole (cross(u_j - u_i, u_l - u_i), signed toward the points); every candidate's worst
angle is at least r, and the true centre attains it, so the candidate with the largest
min_i u_i . c *is* the centre. k = 8 landmarks: 8 + 28 + 56 = 92 candidates, one numpy
call over a batch; exact, no iteration, no tolerance. The centre is a continuous function
of the bearings (the smallest enclosing cap is unique), so the aim does not jump.

**Noise.** The mean averages every bearing's noise (its error is about sigma / sqrt(k)
per axis); the enclosing centre depends on its two or three support points only (error
about sigma / sqrt(2)), so it buys room at the price of a noisier aim when many landmarks
are tracked. Both are measured on the harsh bench (docs/safety.md).

Everything broadcasts over leading batch axes, like
:func:`companion.core.control.gimbal_axis_batch`: the scalar law
(:class:`companion.core.homing.HomingLaw`) and the batched one
(:class:`companion.core.homing_batch.BatchHomingLaw`) call this one function on the same
layout (mission order, a mask), so the two engines aim alike.
"""

from __future__ import annotations

from functools import lru_cache
from itertools import combinations
from typing import Literal

import numpy as np

from companion.core.batchops import dot_last, norm_last
from companion.core.control import gimbal_axis_batch
from companion.core.types import FloatArray

Aim = Literal["mean", "enclosing"]
"""The gimbal rule: ``mean`` (the mean bearing, as shipped) or ``enclosing`` (the centre
of the smallest enclosing cone)."""

AIMS: tuple[Aim, ...] = ("mean", "enclosing")

_TINY = 1e-12


@lru_cache(maxsize=64)
def _candidates(k: int, d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row indices of the candidates' support points: (m, 3) with -1 for unused slots (a
    bearing, a pair, a triple); the count of points of each (m,); and (m, k) membership."""
    rows: list[tuple[int, int, int]] = [(i, -1, -1) for i in range(k)]
    rows += [(i, j, -1) for i, j in combinations(range(k), 2)]
    if d == 3:
        rows += [(i, j, m) for i, j, m in combinations(range(k), 3)]
    idx = np.array(rows, dtype=np.int64).reshape(-1, 3)
    count = (idx >= 0).sum(axis=1)
    member = np.zeros((len(rows), k), dtype=bool)
    for n, r in enumerate(rows):
        for i in r:
            if i >= 0:
                member[n, i] = True
    return idx, count, member


def enclosing_axis_batch(bearings: FloatArray, mask: np.ndarray | None = None
                         ) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """The centre of the smallest cone holding the bearings in ``mask`` (module docstring).

    Parameters
    ----------
    bearings
        (..., k, d) unit bearings, d = 2 or 3; rows out of ``mask`` are ignored.
    mask
        (..., k) the rows that count (None: all).

    Returns
    -------
    tuple
        axis (..., d) (0 where undefined), the cone's half-angle (..., ) rad (inf where
        undefined), defined (...) (some row in the mask).
    """
    u = np.asarray(bearings, dtype=np.float64)
    k, d = u.shape[-2], u.shape[-1]
    lead = u.shape[:-2]
    m = np.ones((*lead, k), dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    if k == 0:
        return np.zeros((*lead, d)), np.full(lead, np.inf), np.zeros(lead, dtype=bool)
    idx, count, member = _candidates(k, d)
    u = np.where(m[..., None], u, 0.0)
    a = u[..., idx[:, 0], :]
    b = u[..., np.maximum(idx[:, 1], 0), :]
    c3 = u[..., np.maximum(idx[:, 2], 0), :]
    pair = a + b
    if d == 3:
        e, f = b - a, c3 - a
        pole = np.stack([e[..., 1] * f[..., 2] - e[..., 2] * f[..., 1],
                         e[..., 2] * f[..., 0] - e[..., 0] * f[..., 2],
                         e[..., 0] * f[..., 1] - e[..., 1] * f[..., 0]], axis=-1)
        pole = pole * np.where(dot_last(pole, a) < 0.0, -1.0, 1.0)[..., None]
    else:
        pole = np.zeros_like(a)
    raw = np.where((count == 1)[:, None], a, np.where((count == 2)[:, None], pair, pole))
    n = norm_last(raw)
    usable = (n > 1e-9) & ~np.any(member & ~m[..., None, :], axis=-1)
    centre = raw / np.where(usable, n, 1.0)[..., None]
    # min over the mask's rows of u_r . c, per candidate: (..., m, k) -> (..., m).
    cos = np.einsum("...md,...kd->...mk", centre, u)
    cos = np.where(m[..., None, :], cos, np.inf)
    worst = np.min(cos, axis=-1)
    worst = np.where(usable, worst, -np.inf)
    best = np.argmax(worst, axis=-1)
    ok = np.any(m, axis=-1) & np.take_along_axis(usable, best[..., None], axis=-1)[..., 0]
    axis = np.take_along_axis(centre, best[..., None, None], axis=-2)[..., 0, :]
    cmax = np.take_along_axis(worst, best[..., None], axis=-1)[..., 0]
    radius = np.where(ok, np.arccos(np.clip(np.where(ok, cmax, 1.0), -1.0, 1.0)), np.inf)
    out: FloatArray = np.where(ok[..., None], axis, 0.0)
    return out, radius, ok


def enclosing_axis(bearings: FloatArray) -> FloatArray | None:
    """:func:`enclosing_axis_batch` of one set of bearings (k, d); None if undefined."""
    b = np.asarray(bearings, dtype=np.float64)
    if b.shape[0] == 0:
        return None
    axis, _, ok = enclosing_axis_batch(b)
    return axis if bool(ok) else None


def aim_axis_batch(aim: Aim, bearings: FloatArray, mask: np.ndarray | None = None
                   ) -> tuple[FloatArray, np.ndarray]:
    """The gimbal axis by rule ``aim`` over leading batch axes: (axis (..., d), defined (...))."""
    if aim == "enclosing":
        axis, _, ok = enclosing_axis_batch(bearings, mask)
        return axis, ok
    return gimbal_axis_batch(bearings, mask)
