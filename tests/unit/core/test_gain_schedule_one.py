"""The gain schedule's float path for one vehicle (``RangeGainSchedule.step_tracked`` on shape
(), companion.core.estimator_one) equals the batched path (``RangeGainSchedule.step`` on a
batch of one: lag_update_batch, the parallax gate, range_update_batch, scale_from_rho), the
code the batched lockstep engine runs.

Random inputs (Hypothesis draws the structure, a seeded generator the numbers): 2-D and 3-D, 1
to 16 landmarks (from 8 on numpy sums the scale's mean pairwise, which the float path follows),
random subsets tracked, ids not in the mission, tracks without a rate (the hold-last ablation)
or without a lag yet, a vehicle still, creeping below the gate, or moving, steps longer than
the prediction's cap and stamps stepping back, over successive ticks so the estimates, the
lag observers and the held scale evolve on both sides.

Tolerance: none. The float path performs the batched path's operations in the same order
(IEEE-754 sums and products, each rounded once, no fused multiply-add in either: CPython floats
and numpy's element-wise loops both round every operation; sqrt correctly rounded in both),
and the scale's sum over the landmarks in numpy's own order (sum_numpy, compared with
numpy.sum below). So every state and output is bitwise equal; a difference is a different
computation.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core.estimator_one import sum_numpy
from companion.core.gain_schedule import GainScheduleParams, RangeGainSchedule
from companion.core.safety import mission_rows
from companion.core.types import TrackedBearings

STATE = ("rho", "var", "lag_err", "lagged", "last_t_s", "scale")


def _velocity(rng: np.random.Generator, d: int, gate: float) -> np.ndarray:
    """Still, creeping below the gate, about at it, or moving (the hold's cases)."""
    kind = rng.integers(4)
    w = rng.normal(size=d)
    w /= np.linalg.norm(w)
    if kind == 0:
        return np.zeros(d)
    if kind == 1:
        return w * gate * rng.uniform(0.0, 0.99)
    if kind == 2:
        return w * gate * rng.uniform(0.9, 1.5)
    return w * rng.uniform(0.5, 4.0)


def _tick(rng: np.random.Generator, t: float, ids: tuple[str, ...], d: int, centre: np.ndarray,
          gate: float) -> tuple[TrackedBearings, np.ndarray]:
    k = len(ids)
    mask = rng.random(k) < 0.8
    u = centre + rng.normal(scale=0.4, size=(k, d))
    u /= np.linalg.norm(u, axis=1)[:, None]
    # Rates of very different sizes: the inverse ranges spread over decades, so numpy's
    # pairwise sum over 8 or more of them rounds otherwise than a sum left to right.
    rates = rng.normal(size=(k, d)) * 10.0 ** rng.uniform(-3.0, 0.5, (k, 1))
    rates -= u * np.sum(u * rates, axis=1)[:, None]
    sigma = np.where(rng.random(k) < 0.1, np.inf, rng.uniform(1e-4, 0.05, k))
    lag = np.where(rng.random(k) < 0.1, np.inf, rng.uniform(0.0, 1.0, k))
    rows = list(np.flatnonzero(mask))
    names = [ids[i] for i in rows]
    order = rng.permutation(len(rows))  # the tracker's order need not be the mission's
    rows = [rows[i] for i in order]
    names = [names[i] for i in order]
    u_t, r_t, s_t, l_t = u[rows], rates[rows], sigma[rows], lag[rows]
    if rng.random() < 0.2:  # a landmark the mission does not know
        names.append("X")
        u_t = np.vstack([u_t, u[:1]])
        r_t, s_t, l_t = np.vstack([r_t, rates[:1]]), np.append(s_t, 0.01), np.append(l_t, 0.3)
    if rng.random() < 0.1:  # the hold-last ablation: no rates
        tracked = TrackedBearings(t, tuple(names), u_t.reshape(-1, d))
    else:
        tracked = TrackedBearings(t, tuple(names), u_t.reshape(-1, d), r_t.reshape(-1, d), s_t,
                                  l_t if rng.random() < 0.9 else None)
    return tracked, _velocity(rng, d, gate)


def _params(rng: np.random.Generator) -> GainScheduleParams:
    lo = rng.uniform(0.2, 2.0)
    return GainScheduleParams(mode="range", reference_range_m=rng.uniform(0.5, 40.0),
                              min_scale=rng.uniform(0.05, 1.0), min_range_m=lo,
                              max_range_m=lo * rng.uniform(2.0, 2000.0),
                              velocity_error_m_s=rng.choice([0.0, rng.uniform(0.0, 0.3)]))


@settings(max_examples=40, deadline=None)
@given(d=st.sampled_from([2, 3]), k=st.integers(1, 16), seed=st.integers(0, 2**32 - 1),
       ticks=st.integers(1, 14))
def test_float_path_equals_the_batched_schedule_bit_for_bit(d: int, k: int, seed: int,
                                                              ticks: int) -> None:
    rng = np.random.default_rng(seed)
    params = _params(rng)
    ids = tuple(f"L{i}" for i in range(k))
    one = RangeGainSchedule(params, ids, d)
    # Stepped alike but never read until the end: its state stays in lists throughout.
    quiet = RangeGainSchedule(params, ids, d)
    batch = RangeGainSchedule(params, ids, d, shape=(1,))
    index = {lid: n for n, lid in enumerate(ids)}
    centre = rng.normal(size=d)
    centre /= np.linalg.norm(centre)
    t = 10.0
    for _ in range(ticks):
        t += rng.choice([rng.uniform(0.0, 0.3), -0.05, 0.0])
        tracked, w = _tick(rng, t, ids, d, centre, params.min_parallax_m_s)
        got = one.step_tracked(tracked, w)
        hushed = quiet.step_tracked(tracked, w)
        u, rates, sigma, lag, mask = mission_rows(tracked, index, d)
        want = batch.step(tracked.stamp_s, u[None], rates[None], sigma[None], lag[None],
                          mask[None], w[None])
        assert isinstance(got, float)
        assert got == float(want[0]) or (math.isnan(got) and math.isnan(float(want[0])))
        assert hushed == got or (math.isnan(got) and math.isnan(hushed))
        assert one.range_m() == _range_m(batch)
        for name in STATE:
            np.testing.assert_array_equal(getattr(one, name), getattr(batch, name)[0],
                                          err_msg=name)
    assert quiet.range_m() == _range_m(batch)
    for name in STATE:
        np.testing.assert_array_equal(getattr(quiet, name), getattr(batch, name)[0],
                                      err_msg=name)


def _range_m(batch: RangeGainSchedule) -> float | None:
    """RangeGainSchedule.range_m of the batch's one vehicle, as numpy computes it."""
    rho = batch.rho[0][np.isfinite(batch.rho[0])]
    if rho.size == 0:
        return None
    mean = float(rho.mean())
    return 1.0 / mean if mean > 0.0 else math.inf


def test_the_random_ticks_reach_the_gate_the_hold_the_floor_and_the_previous_scale() -> None:
    """The generator above reaches every case of the schedule (on the batched path, which
    the float path equals): a row held still, a row gated out of learning while the vehicle
    moves, a row learning, the floor, the mission's gains (s = 1), a scale between, and no
    estimate (the previous scale kept)."""
    seen: set[str] = set()
    rng = np.random.default_rng(11)
    for _ in range(60):
        params = _params(rng)
        d, k = int(rng.choice([2, 3])), int(rng.integers(1, 17))
        ids = tuple(f"L{i}" for i in range(k))
        batch = RangeGainSchedule(params, ids, d, shape=(1,))
        index = {lid: n for n, lid in enumerate(ids)}
        centre = rng.normal(size=d)
        centre /= np.linalg.norm(centre)
        t = 10.0
        for _ in range(12):
            t += rng.uniform(0.0, 0.3)
            tracked, w = _tick(rng, t, ids, d, centre, params.min_parallax_m_s)
            u, rates, sigma, lag, mask = mission_rows(tracked, index, d)
            before = batch.rho[0].copy(), float(batch.scale[0])
            gate = params.min_parallax_m_s
            s = float(batch.step(t, u[None], rates[None], sigma[None], lag[None], mask[None],
                                 w[None])[0])
            started = mask & np.isfinite(before[0])
            wf = batch.lagged[0]
            across = np.sqrt(np.maximum(np.sum(wf * wf, -1) - np.sum(u * wf, -1) ** 2, 0.0))
            if np.linalg.norm(w) < gate and started.any():
                assert np.array_equal(batch.rho[0][started], before[0][started])
                seen.add("held")
            elif np.any(started & (across < gate)):
                seen.add("gated")
            if np.any(started & (across >= gate) & np.isfinite(sigma)):
                seen.add("learning")
            if not np.any(mask & np.isfinite(batch.rho[0])):
                assert s == before[1]
                seen.add("previous")
            elif s == params.min_scale:
                seen.add("floor")
            elif s == 1.0:
                seen.add("one")
            else:
                seen.add("between")
    assert seen == {"held", "gated", "learning", "previous", "floor", "one", "between"}


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6, allow_nan=False) | st.floats(-1e-6, 1e-6),
                max_size=300))
def test_sum_numpy_is_numpy_s_sum(values: list[float]) -> None:
    assert sum_numpy(values) == float(np.sum(np.array(values, dtype=np.float64)))


def test_sum_numpy_follows_numpy_s_pairwise_order() -> None:
    """Lengths where numpy's pairwise sum and a sum left to right differ (8-129 values and the
    halves beyond): the float sum is numpy's every time."""
    rng = np.random.default_rng(5)
    differ = 0
    for n in range(300):
        values = (rng.standard_normal(n) * 10.0 ** rng.integers(-8, 8, n)).tolist()
        left = 0.0
        for x in values:
            left += x
        want = float(np.sum(np.array(values)))
        assert sum_numpy(values) == want
        differ += left != want
    assert differ > 100  # the order matters on these inputs
