"""The safety filter's float path for one vehicle (companion.core.safety_one, what
``SafetyFilter.step_tracked`` runs for shape ()) equals the batched path
(``SafetyFilter.step`` on a batch of one, ``safety_filter_batch`` and its estimators).

Random inputs, 2-D and 3-D, 1 to 8 landmarks, random subsets tracked, tracks without a rate
(infinite sigma) or without a lag yet (infinite lag), no command, a disabled filter, over
successive ticks so the range estimates and lag observers evolve on both sides.

Tolerance: none. The float path performs the batched path's operations in the same order
(IEEE-754 sums and products, each rounded once, no fused multiply-add in either: CPython
floats and numpy's element-wise loops both round every operation), sums rows in mission order
where the batched path adds an exact 0 for a row not tracked, and takes cos, sin, exp and log
from numpy as the batched path does; sqrt is correctly rounded in both. So every output and
every state is bitwise equal; a difference is a different computation.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from companion.core.safety import SafetyFilter, SafetyParams
from companion.core.types import TrackedBearings


def _pair(rng: np.random.Generator, d: int, k: int, params: SafetyParams
          ) -> tuple[SafetyFilter, SafetyFilter, tuple[str, ...]]:
    ids = tuple(f"L{i}" for i in range(k))
    fov = math.radians(rng.uniform(60.0, 120.0))
    amax = rng.uniform(1.0, 5.0)
    return (SafetyFilter(params, ids, d, fov, amax), SafetyFilter(params, ids, d, fov, amax, (1,)),
            ids)


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("seed", range(6))
def test_float_path_equals_the_batched_filter_bit_for_bit(d: int, seed: int) -> None:
    rng = np.random.default_rng(100 * d + seed)
    for _ in range(8):
        k = int(rng.integers(1, 9))
        params = SafetyParams(margin_rad=math.radians(rng.uniform(0.0, 5.0)),
                              enabled=bool(rng.random() < 0.9),
                              reaction_s=rng.uniform(0.1, 0.5),
                              velocity_error_m_s=rng.uniform(0.0, 0.3))
        one, batch, ids = _pair(rng, d, k, params)
        # Stepped alike but its state never read until the end: the float path keeps the
        # state in lists between ticks.
        quiet = SafetyFilter(params, ids, d, float(one.fov_rad), float(one.max_accel))
        centre = rng.normal(size=d)
        centre /= np.linalg.norm(centre)
        t = 10.0
        for _ in range(10):
            t += rng.uniform(0.0, 0.3)  # some steps longer than MAX_STEP_S
            mask = rng.random(k) < 0.8
            u = centre + rng.normal(scale=0.4, size=(k, d))
            u /= np.linalg.norm(u, axis=1)[:, None]
            rates = rng.normal(scale=0.3, size=(k, d))
            rates -= u * np.sum(u * rates, axis=1)[:, None]
            sigma = np.where(rng.random(k) < 0.1, np.inf, rng.uniform(1e-3, 0.05, k))
            lag = np.where(rng.random(k) < 0.1, np.inf, rng.uniform(0.0, 1.0, k))
            w = rng.normal(scale=2.0, size=d)
            a = rng.normal(size=d)
            a *= batch.max_accel[0] / np.linalg.norm(a) * rng.uniform(0.1, 1.0)
            has = bool(rng.random() < 0.9)
            rows = np.flatnonzero(mask)
            tracked = TrackedBearings(t, tuple(ids[i] for i in rows), u[rows], rates[rows],
                                      sigma[rows], lag[rows])
            got = one.step_tracked(tracked, w, a if has else None)
            hushed = quiet.step_tracked(tracked, w, a if has else None)
            assert (hushed.barrier_deg, hushed.worst) == (got.barrier_deg, got.worst)
            np.testing.assert_array_equal(np.asarray(hushed.accel_ned_m_s2, dtype=float),
                                          np.asarray(got.accel_ned_m_s2, dtype=float))
            want = batch.step(t, u[None], np.where(mask[:, None], rates, 0.0)[None],
                              np.where(mask, sigma, np.inf)[None],
                              np.where(mask, lag, np.inf)[None], mask[None], w[None], a[None],
                              np.array([has and params.enabled]))
            for name in ("rho", "var", "lag_err", "lagged", "last_t_s"):
                np.testing.assert_array_equal(getattr(one, name), getattr(batch, name)[0],
                                              err_msg=name)
        for name in ("rho", "var", "lag_err", "lagged", "last_t_s"):
            np.testing.assert_array_equal(getattr(quiet, name), getattr(batch, name)[0],
                                          err_msg=name)
            if not has:
                assert got.accel_ned_m_s2 is None
            elif not bool(want.applies[0]):
                np.testing.assert_array_equal(got.accel_ned_m_s2, a)
                assert not got.active and got.barrier_deg is None
            else:
                np.testing.assert_array_equal(got.accel_ned_m_s2, want.accel_ned_m_s2[0])
                assert got.active == bool(want.active[0])
                assert got.infeasible == bool(want.infeasible[0])
                assert got.correction_m_s2 == float(want.correction_m_s2[0])
                assert got.barrier_deg == math.degrees(float(want.barrier[0]))
                assert got.margin_deg == math.degrees(float(want.margin_rad[0]))
                assert got.worst == ids[int(want.worst[0])]


def test_float_path_covers_the_projections_cases() -> None:
    """The random inputs reach every branch of the closed-form QP on both paths: passed
    through, projected onto the plane, onto the disk's rim, and infeasible."""
    rng = np.random.default_rng(7)
    seen: set[str] = set()
    for _ in range(400):
        k = int(rng.integers(2, 6))
        params = SafetyParams(recovery_gain_per_s=rng.choice([2.0, 20.0, 200.0]))
        one, batch, ids = _pair(rng, 3, k, params)
        u = np.array([0.0, 0.0, 1.0]) + rng.normal(scale=0.6, size=(k, 3))
        u /= np.linalg.norm(u, axis=1)[:, None]
        w = rng.normal(scale=3.0, size=3)
        a = rng.normal(size=3)
        a *= batch.max_accel[0] / np.linalg.norm(a) * rng.uniform(0.1, 1.0)
        tracked = TrackedBearings(1.0, ids, u, np.zeros((k, 3)), np.full(k, 0.01), np.full(k, 0.3))
        got = one.step_tracked(tracked, w, a)
        want = batch.step(1.0, u[None], np.zeros((1, k, 3)), np.full((1, k), 0.01),
                          np.full((1, k), 0.3), np.ones((1, k), dtype=bool), w[None], a[None],
                          np.array([True]))
        assert got.accel_ned_m_s2 is not None
        np.testing.assert_array_equal(got.accel_ned_m_s2, want.accel_ned_m_s2[0])
        n = float(np.linalg.norm(got.accel_ned_m_s2))
        if got.infeasible:
            seen.add("infeasible")
        elif not got.active:
            seen.add("through")
        elif math.isclose(n, batch.max_accel[0], rel_tol=1e-9):
            seen.add("rim")
        else:
            seen.add("plane")
    assert seen == {"through", "plane", "rim", "infeasible"}


def test_pairwise_constraint_still_runs_the_batched_path() -> None:
    """Only ``cone`` has the float path; ``pairwise`` gives the batched answer."""
    rng = np.random.default_rng(3)
    params = replace(SafetyParams(), constraint="pairwise")
    one, batch, ids = _pair(rng, 3, 4, params)
    u = np.array([0.0, 0.0, 1.0]) + rng.normal(scale=0.5, size=(4, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    tracked = TrackedBearings(1.0, ids, u, np.zeros((4, 3)), np.full(4, 0.01), np.full(4, 0.3))
    a = np.array([1.0, 0.5, 0.0])
    got = one.step_tracked(tracked, np.array([2.0, 0.0, 0.0]), a)
    want = batch.step(1.0, u[None], np.zeros((1, 4, 3)), np.full((1, 4), 0.01),
                      np.full((1, 4), 0.3), np.ones((1, 4), dtype=bool),
                      np.array([[2.0, 0.0, 0.0]]), a[None], np.array([True]))
    np.testing.assert_array_equal(got.accel_ned_m_s2, want.accel_ned_m_s2[0])
