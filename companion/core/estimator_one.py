"""The inverse-range estimator of one vehicle in plain Python floats (shared by the float paths).

The safety filter (:mod:`companion.core.safety_one`) and the gain schedule
(:class:`companion.core.gain_schedule.RangeGainSchedule`) each keep, per landmark, a
tracker-lag observer (:func:`companion.core.safety.lag_update_batch`) and an inverse-range
filter (:func:`companion.core.safety.range_update_batch`); the module docstring of
:mod:`companion.core.safety` is the maths. On one vehicle (``homing fly``, the scalar lockstep
engine) the batched functions pay numpy's per-call overhead on arrays of k rows; this module is
the same computation on floats, landmark by landmark: :func:`estimate_one` is both float paths'
one statement of it, with the gain schedule's parallax gate and hold as an option. It performs
the batched expressions' operations in the same order (dot products coordinate after
coordinate, each product grouped as the batched expression groups it), so the states agree to
the last bit (tests/unit/core/test_safety_one.py, tests/unit/core/test_gain_schedule_one.py).

Bearings of dimension 2 are carried as 3-vectors with a zero third coordinate: every
operation is linear in the coordinates or a sum of their products, so the third stays 0 and
adds an exact 0 to every dot product.
"""

from __future__ import annotations

import math

import numpy as np

from companion.core.types import TrackedBearings

Vec = tuple[float, float, float]

Row = tuple[int, Vec, Vec, float, float]
"""One tracked landmark's inputs: mission index, bearing, rate (1/s), rate sigma (1/s) and rate
lag (s) (inf sigma: no rate; inf lag: no rate yet)."""

_TINY = 1e-12
MAX_STEP_S = 0.2
MIN_LAG_S = 0.05
MAX_LAG_S = 2.0
ZERO: Vec = (0.0, 0.0, 0.0)


def vec3(x: list[float]) -> Vec:
    """A 3-vector of floats (a 2-D one padded with 0, module docstring)."""
    return (x[0], x[1], x[2]) if len(x) == 3 else (x[0], x[1], 0.0)


_LAST: list[tuple[TrackedBearings | None, dict[str, int], list[Row]]] = [(None, {}, [])]
"""(One entry:) the last :func:`tracked_rows` call's tracker output, index and rows: the safety filter and
the gain schedule lay out the same tracker output in the same tick."""


def tracked_rows(tracked: TrackedBearings, index: dict[str, int]) -> list[Row]:
    """The tracker's output as :data:`Row` s in mission order (``index``: id -> mission row),
    as :func:`companion.core.safety.mission_rows` lays it out: landmarks not in the mission
    ignored; without rates (the hold-last ablation) rate 0 and an infinite sigma; without lags
    an infinite lag; an id given twice, its last row.

    The list is shared (read it, do not change it): the last call's is returned again for
    the same ``tracked`` object (a frozen dataclass whose arrays nobody writes) and an equal
    ``index``, the second layout of a tick."""
    last = _LAST[0]
    if last[0] is tracked and last[1] == index:
        return last[2]
    ul = tracked.bearings_ned.tolist()
    has_rates = tracked.rates_ned is not None and tracked.rate_sigma is not None
    rl = tracked.rates_ned.tolist() if tracked.rates_ned is not None and has_rates else None
    sl = tracked.rate_sigma.tolist() if tracked.rate_sigma is not None and has_rates else None
    ll = tracked.rate_lag_s.tolist() if tracked.rate_lag_s is not None else None
    rows: list[Row] = []
    ascending = True
    before = -1
    for r, lid in enumerate(tracked.landmark_ids):
        n = index.get(lid)
        if n is None:
            continue
        ascending = ascending and n > before
        before = n
        rows.append((n, vec3(ul[r]), vec3(rl[r]) if rl is not None else ZERO,
                     sl[r] if sl is not None else math.inf,
                     ll[r] if ll is not None else math.inf))
    if not ascending:  # mission order; an id given twice keeps its last row
        found = {row[0]: row for row in rows}
        rows = [found[n] for n in sorted(found)]
    _LAST[0] = (tracked, index, rows)
    return rows


def estimate_one(rho: list[float], var: list[float], err: list[Vec], lagged: list[Vec],
                 dt_s: float, rows: list[Row], velocity: Vec, min_range_m: float,
                 max_range_m: float, initial_range_m: float, velocity_error_m_s: float,
                 gate_m_s: float | None = None) -> None:
    """One tick of the lag observers and the inverse-range filters of one vehicle, in place.

    ``rho``, ``var`` (k; NaN: not started), ``err`` and ``lagged`` (k 3-vectors) are the state
    in mission order; ``rows`` the tracked landmarks in mission order; ``dt_s`` the time since
    the last tick, s (0 at the first; clipped to [0, :data:`MAX_STEP_S`]); ``velocity`` the
    reported velocity, NED m/s; the range bounds, the initial range and the velocity error as
    :class:`companion.core.safety.SafetyParams`.

    ``gate_m_s`` None: every tracked row predicts and learns (the safety filter's
    :meth:`~companion.core.safety.SafetyFilter.step`). A speed: the gain schedule's gate and
    hold (:meth:`companion.core.gain_schedule.RangeGainSchedule.step`): a row learns from its
    rate only while the lagged velocity across its bearing is at least ``gate_m_s``, and a
    started row moves at all only while the reported speed is at least ``gate_m_s`` (else it
    keeps rho and var exactly).

    Rows not tracked: observers reset to 0, estimates kept.
    """
    dt = min(max(dt_s, 0.0), MAX_STEP_S)
    w0, w1, w2 = velocity
    tracked = {row[0] for row in rows}
    for n in range(len(rho)):
        if n not in tracked:
            err[n] = ZERO
            lagged[n] = ZERO
    lo = 1.0 / max_range_m
    hi = 1.0 / min_range_m
    var_max = (hi - lo) ** 2
    rho0 = 1.0 / initial_range_m
    ve = velocity_error_m_s
    ve2 = velocity_error_m_s**2
    moving = gate_m_s is None or math.sqrt(w0 * w0 + w1 * w1 + w2 * w2) >= gate_m_s
    for n, (u0, u1, u2), (r0, r1, r2), rate_sigma, lag_s in rows:
        # lag_update_batch
        if math.isfinite(lag_s):
            lag = min(max(lag_s, MIN_LAG_S), MAX_LAG_S)
            k1 = 2.0 / lag
            k2 = 2.0 / (lag * lag)
            e0, e1, e2 = err[n]
            f0, f1, f2 = lagged[n]
            f0, f1, f2 = f0 + k2 * e0 * dt, f1 + k2 * e1 * dt, f2 + k2 * e2 * dt
            err[n] = (e0 + (w0 - f0 - k1 * e0) * dt, e1 + (w1 - f1 - k1 * e1) * dt,
                      e2 + (w2 - f2 - k1 * e2) * dt)
            lagged[n] = (f0, f1, f2)
        else:
            f0 = f1 = f2 = 0.0
            err[n] = lagged[n] = ZERO
        # range_update_batch
        r = rho[n]
        vr = var[n]
        start = math.isnan(r)
        if not (moving or start):
            continue  # held: a still (or slow) vehicle's ranges do not change
        along = u0 * f0 + u1 * f1 + u2 * f2
        across2 = max(f0 * f0 + f1 * f1 + f2 * f2 - along * along, 0.0)
        # Too little parallax to learn from: as an infinite sigma.
        sigma = (math.inf if gate_m_s is not None and not math.sqrt(across2) >= gate_m_s
                 else rate_sigma)
        if start:
            r = rho0
            vr = rho0 * rho0
        else:
            closing = u0 * w0 + u1 * w1 + u2 * w2
            grow = 1.0 + 2.0 * r * closing * dt
            pred = r + r * r * closing * dt
            t = r * r * ve
            s = 0.05 * r
            q = (t * t + s * s) * dt
            vr = vr * grow * grow + q
            r = pred
        if math.isfinite(sigma):
            hy = -(f0 * r0 + f1 * r1 + f2 * r2)
            noise = max(sigma * sigma + r * r * ve2, _TINY)
            lag_i = max(lag_s, MIN_LAG_S) if math.isfinite(lag_s) else math.inf
            share = min(1.0, dt / lag_i)
            info = across2 / noise * share
            new_var = 1.0 / (1.0 / max(vr, _TINY) + info)
            r = r + new_var * share * (hy - across2 * r) / noise
            vr = new_var
        rho[n] = min(max(r, lo), hi)
        var[n] = min(vr, var_max)


def sum_numpy(values: list[float]) -> float:
    """``numpy.sum`` of a contiguous float64 array of ``values``, rounded as numpy rounds it:
    left to right below 8 values, else numpy's pairwise summation (8 running sums combined
    as a tree, the rest added after; halves summed apart above 128 values).
    tests/unit/core/test_gain_schedule_one.py compares it with ``numpy.sum``."""
    n = len(values)
    if n < 8:
        res = 0.0
        for x in values:
            res += x
        return res
    if n <= 128:
        r = values[:8]
        i = 8
        top = n - n % 8
        while i < top:
            for j in range(8):
                r[j] += values[i + j]
            i += 8
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        for x in values[top:]:
            res += x
        return res
    half = n // 2
    half -= half % 8
    return sum_numpy(values[:half]) + sum_numpy(values[half:])


def as_arrays(rho: list[float], var: list[float], err: list[Vec], lagged: list[Vec], dim: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The float state as the batched code's arrays: (k,), (k,), (k, dim), (k, dim)."""
    return (np.array(rho), np.array(var),
            np.array(err)[:, :dim] if err else np.zeros((0, dim)),
            np.array(lagged)[:, :dim] if lagged else np.zeros((0, dim)))
