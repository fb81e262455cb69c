"""The safety filter's step for one vehicle in plain Python floats (the companion's fast path).

:func:`companion.core.safety.safety_filter_batch` and the estimators before it
(:func:`~companion.core.safety.lag_update_batch`, :func:`~companion.core.safety.range_update_batch`,
:func:`~companion.core.safety.compensate_batch`) broadcast over a batch: on one vehicle
(``homing fly``, the scalar lockstep engine) they pay numpy's per-call overhead on arrays of
k rows about two hundred times a tick (260 us at k = 4 on the benchmark machine). This module
is the same computation on floats, landmark by landmark, for the ``cone`` constraint: the
same operations in the same order (sums row after row in mission order, the products of each
term grouped as the batched expressions group them; a row not tracked contributes nothing,
where the batched code adds an exact 0), so the two agree to the last bit or within a few
units in the last place (tests/unit/core/test_safety_one.py compares them over random
inputs). The lag observers and range estimates are
:func:`companion.core.estimator_one.estimate_one` (the gain schedule's float path runs the
same). The transcendental functions (cos, sin, exp, log) are numpy's, as in the batched
code; sqrt is correctly rounded in both. The module docstring of
:mod:`companion.core.safety` is the maths.

Bearings of dimension 2 are carried as 3-vectors with a zero third coordinate: every
operation here is linear in the coordinates or a sum of their products, so the third stays 0
and adds an exact 0 to every dot product.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.core.estimator_one import Row, Vec, estimate_one

__all__ = ["OneResult", "Row", "Vec", "safety_step_one"]

_BIG = 1e9
_TINY = 1e-12


@dataclass(slots=True)
class OneResult:
    """What :func:`safety_step_one` returns (the fields of :class:`~companion.core.safety.SafetyBatch`
    for one vehicle, as floats)."""

    accel: Vec
    applies: bool
    active: bool
    infeasible: bool
    correction: float
    barrier: float
    margin: float
    worst: int


def safety_step_one(
    rho: list[float], var: list[float], err: list[Vec], lagged: list[Vec], dt_s: float,
    rows: list[Row], velocity: Vec, accel_nom: Vec, apply: bool, cos_limit: float,
    sin_limit: float, max_accel: float, reaction_s: float, gain_per_s: float,
    recovery_gain_per_s: float, brake_share: float, smoothing_rad: float, min_range_m: float,
    max_range_m: float, initial_range_m: float, velocity_error_m_s: float,
) -> OneResult:
    """One tick of :meth:`companion.core.safety.SafetyFilter.step` (``cone``) for one vehicle.

    ``rho``, ``var`` (k), ``err`` and ``lagged`` (k 3-vectors) are the filter's state in
    mission order, updated in place; ``rows`` the tracked landmarks in mission order;
    ``dt_s`` the time since the last tick (0 at the first); ``cos_limit``, ``sin_limit`` of
    fov / 2 - margin; the rest as :class:`companion.core.safety.SafetyParams`.
    """
    estimate_one(rho, var, err, lagged, dt_s, rows, velocity, min_range_m, max_range_m,
                 initial_range_m, velocity_error_m_s)
    w0, w1, w2 = velocity
    ve2 = velocity_error_m_s**2
    # Per tracked row: the compensated bearing and rate, and its 1 / range.
    us: list[Vec] = []
    uds: list[Vec] = []
    rs: list[float] = []
    for n, (u0, u1, u2), (r0, r1, r2), sigma, _ in rows:
        e0, e1, e2 = err[n]
        f0, f1, f2 = lagged[n]
        r = rho[n]
        vr = var[n]
        # compensate_batch
        d0, d1, d2 = w0 - f0, w1 - f1, w2 - f2
        ud = u0 * d0 + u1 * d1 + u2 * d2
        m0, m1, m2 = r0 - r * (d0 - u0 * ud), r1 - r * (d1 - u1 * ud), r2 - r * (d2 - u2 * ud)
        uw = u0 * w0 + u1 * w1 + u2 * w2
        a0, a1, a2 = w0 - u0 * uw, w1 - u1 * uw, w2 - u2 * uw
        o0, o1, o2 = -r * a0, -r * a1, -r * a2
        if math.isfinite(sigma):
            var_model = vr * (a0 * a0 + a1 * a1 + a2 * a2) + r * r * ve2
            weight = var_model / max(var_model + sigma * sigma, _TINY)
        else:
            weight = 0.0
        n0, n1, n2 = o0 + weight * (m0 - o0), o1 + weight * (m1 - o1), o2 + weight * (m2 - o2)
        ue = u0 * e0 + u1 * e1 + u2 * e2
        s0, s1, s2 = u0 - r * (e0 - u0 * ue), u1 - r * (e1 - u1 * ue), u2 - r * (e2 - u2 * ue)
        norm = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        c0, c1, c2 = (s0 / norm, s1 / norm, s2 / norm) if norm > _TINY else (u0, u1, u2)
        un = c0 * n0 + c1 * n1 + c2 * n2
        us.append((c0, c1, c2))
        uds.append((n0 - c0 * un, n1 - c1 * un, n2 - c2 * un))
        rs.append(r)
    return _filter_one(us, uds, rs, [row[0] for row in rows], len(rho), velocity, accel_nom, apply,
                       cos_limit, sin_limit, max_accel, reaction_s, gain_per_s,
                       recovery_gain_per_s, brake_share, smoothing_rad)


def _filter_one(us: list[Vec], uds: list[Vec], rs: list[float], index: list[int], k: int,
                velocity: Vec, accel_nom: Vec, apply: bool, cos_limit: float, sin_limit: float,
                max_accel: float, reaction_s: float, gain_per_s: float,
                recovery_gain_per_s: float, brake_share: float, smoothing_rad: float
                ) -> OneResult:
    """_cone_terms, the soft minimum and :func:`companion.core.safety.project` on floats."""
    fallback = OneResult(accel_nom, False, False, False, 0.0, math.inf, math.inf, -1)
    if not us:
        return fallback
    w0, w1, w2 = velocity
    s0 = s1 = s2 = 0.0
    for u0, u1, u2 in us:
        s0, s1, s2 = s0 + u0, s1 + u1, s2 + u2
    norm = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
    if not norm > 1e-9:
        return fallback
    v0, v1, v2 = s0 / norm, s1 / norm, s2 / norm
    sd0 = sd1 = sd2 = 0.0
    for a0, a1, a2 in uds:
        sd0, sd1, sd2 = sd0 + a0, sd1 + a1, sd2 + a2
    vs = v0 * sd0 + v1 * sd1 + v2 * sd2
    vd0, vd1, vd2 = (sd0 - v0 * vs) / norm, (sd1 - v1 * vs) / norm, (sd2 - v2 * vs) / norm
    vdvd = vd0 * vd0 + vd1 * vd1 + vd2 * vd2
    vs_n = vs / norm
    # Per row: cu, u0 (the rate's free part), q; sums s0 = sum u0_j, R and M = sum rho_j u_j u_j^T.
    cus: list[float] = []
    u0s: list[Vec] = []
    qs: list[Vec] = []
    z0 = z1 = z2 = 0.0
    big_r = 0.0
    m00 = m01 = m02 = m10 = m11 = m12 = m20 = m21 = m22 = 0.0
    for (u0, u1, u2), (a0, a1, a2), r in zip(us, uds, rs, strict=True):
        cu = u0 * v0 + u1 * v1 + u2 * v2
        closing = u0 * w0 + u1 * w1 + u2 * w2
        ud2 = a0 * a0 + a1 * a1 + a2 * a2
        c = 2.0 * r * closing
        x0, x1, x2 = c * a0 - u0 * ud2, c * a1 - u1 * ud2, c * a2 - u2 * ud2
        z0, z1, z2 = z0 + x0, z1 + x1, z2 + x2
        cus.append(cu)
        u0s.append((x0, x1, x2))
        qs.append(((u0 - v0 * cu) / norm, (u1 - v1 * cu) / norm, (u2 - v2 * cu) / norm))
        big_r = big_r + r
        p0, p1, p2 = r * u0, r * u1, r * u2
        m00, m01, m02 = m00 + p0 * u0, m01 + p0 * u1, m02 + p0 * u2
        m10, m11, m12 = m10 + p1 * u0, m11 + p1 * u1, m12 + p1 * u2
        m20, m21, m22 = m20 + p2 * u0, m21 + p2 * u1, m22 + p2 * u2
    bs = brake_share * max_accel
    kappa = 1.0 / smoothing_rad
    hbs: list[float] = []
    hds: list[float] = []
    coefs: list[float] = []
    dts: list[float] = []
    bts: list[Vec] = []
    hs: list[float] = []
    for (u0, u1, u2), (a0, a1, a2), r, cu, (x0, x1, x2), (q0, q1, q2) in zip(
            us, uds, rs, cus, u0s, qs, strict=True):
        dterm = ((v0 * x0 + v1 * x1 + v2 * x2) + (q0 * z0 + q1 * z1 + q2 * z2)
                 + 2.0 * (a0 * vd0 + a1 * vd1 + a2 * vd2)
                 - 2.0 * (u0 * vd0 + u1 * vd1 + u2 * vd2) * vs_n - cu * vdvd)
        mq0 = m00 * q0 + m01 * q1 + m02 * q2
        mq1 = m10 * q0 + m11 * q1 + m12 * q2
        mq2 = m20 * q0 + m21 * q1 + m22 * q2
        b0 = -(r * (v0 - u0 * cu) + big_r * q0 - mq0) / sin_limit
        b1 = -(r * (v1 - u1 * cu) + big_r * q1 - mq1) / sin_limit
        b2 = -(r * (v2 - u2 * cu) + big_r * q2 - mq2) / sin_limit
        h = (cu - cos_limit) / sin_limit
        hd = ((a0 * v0 + a1 * v1 + a2 * v2) + (u0 * vd0 + u1 * vd1 + u2 * vd2)) / sin_limit
        dterm = dterm / sin_limit
        bn = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
        beta = max(bs * bn, _TINY)
        m = max(-hd, 0.0)
        hbs.append(h + reaction_s * hd - m * m / (2.0 * beta))
        coefs.append(reaction_s + m / beta)
        hds.append(hd)
        dts.append(dterm)
        bts.append((b0, b1, b2))
        hs.append(h)
    # A landmark not tracked is _BIG in the batched minimum (and adds 0 to the sums).
    hmin = min(hbs) if len(index) == k else min(*hbs, _BIG)
    es = np.exp(np.array([-kappa * (hb - hmin) for hb in hbs])).tolist()
    z = 0.0
    for e in es:
        z = z + e
    barrier = hmin - float(np.log(z)) / kappa
    g0 = g1 = g2 = 0.0
    rest = 0.0
    for e, coef, (b0, b1, b2), hd, dterm in zip(es, coefs, bts, hds, dts, strict=True):
        lam = e / z
        lc = lam * coef
        g0, g1, g2 = g0 + lc * b0, g1 + lc * b1, g2 + lc * b2
        rest = rest + lam * (hd + coef * dterm)
    gamma = gain_per_s if barrier >= 0.0 else recovery_gain_per_s
    b = -gamma * barrier - rest
    if not apply:
        return fallback
    out, infeasible = _project(accel_nom, (g0, g1, g2), b, max_accel)
    c0, c1, c2 = out[0] - accel_nom[0], out[1] - accel_nom[1], out[2] - accel_nom[2]
    correction = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    worst = index[hbs.index(hmin)] if hmin in hbs else _first_untracked(index)
    return OneResult(out, True, correction > 0.0, infeasible, correction, barrier, min(hs),
                     worst)


def _first_untracked(index: list[int]) -> int:
    """The first mission row not in ``index`` (ascending)."""
    for n, i in enumerate(index):
        if i != n:
            return n
    return len(index)


def _project(a: Vec, g: Vec, b: float, max_accel: float) -> tuple[Vec, bool]:
    """:func:`companion.core.safety.project` on floats."""
    a0, a1, a2 = a
    g0, g1, g2 = g
    ga = g0 * a0 + g1 * a1 + g2 * a2
    gg = g0 * g0 + g1 * g1 + g2 * g2
    has_g = gg > _TINY
    if not ga < b:
        return a, False
    if not has_g:
        return a, True
    a2_ = max_accel * max_accel
    r2 = a2_ - b * b / gg
    if b > 0.0 and r2 <= 0.0:  # no acceleration within the limit meets the condition
        s = max_accel / math.sqrt(gg)
        return (s * g0, s * g1, s * g2), True
    c = (b - ga) / gg
    x0, x1, x2 = a0 + c * g0, a1 + c * g1, a2 + c * g2
    if x0 * x0 + x1 * x1 + x2 * x2 <= a2_:
        return (x0, x1, x2), False
    cb = b / gg
    p0, p1, p2 = cb * g0, cb * g1, cb * g2
    e0, e1, e2 = x0 - p0, x1 - p1, x2 - p2
    ne = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    if not ne > _TINY:
        return (p0, p1, p2), False
    s = math.sqrt(max(r2, 0.0)) / ne
    return (p0 + s * e0, p1 + s * e1, p2 + s * e2), False
