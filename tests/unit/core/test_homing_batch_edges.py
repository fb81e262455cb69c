"""BatchArrivalMonitor and the batched law at their edges: the angle helper against the
scalar monitor's, the ring's exact bound, the half-window split, a two-sample window, the
verdict's dtype, smoothing "none" with episodes dropped, coincident home bearings and a short
integral time. Each case was found by a mutation run (tests/mutation, docs/testing.md): the
broad tick-by-tick comparisons of test_homing_batch.py pass for a program that is wrong here.

Expected values come from the scalar monitor (companion.core.arrival, math on Python floats)
or from the thresholds by hand, never from the batched code.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

from companion.core import homing_batch
from companion.core.aim import Aim
from companion.core.homing import HomingLaw
from companion.core.homing_batch import BatchArrivalMonitor, BatchHomingLaw
from companion.core.measurement import angle_between as scalar_angle
from companion.core.types import TrackedBearings
from tests.unit.core.test_homing_batch import (
    Scene,
    _Field,
    _Step,
    _v,
    batch_params,
    fly,
    hover_scene,
    make_scene,
    monitors,
)


def test_angle_matches_the_scalar_monitors_on_any_vectors() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(size=(400, 3)) * rng.uniform(0.1, 10.0, (400, 1))  # not unit vectors
    b = rng.normal(size=(400, 3)) * rng.uniform(0.1, 10.0, (400, 1))
    got = homing_batch._angle(a, b)
    want = [scalar_angle(x, y) for x, y in zip(a, b, strict=True)]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_angle_of_parallel_and_opposite_vectors_is_never_nan() -> None:
    # The atan2 form is exact: the cross term of parallel or opposite rows cancels to 0, whatever
    # the BLAS kernel does to the dot (an acos of the normalised dot is off by 2e-8 near pi).
    rng = np.random.default_rng(1)
    for d in (2, 3):
        a = rng.normal(size=(2000, d)) * rng.uniform(0.1, 10.0, (2000, 1))
        for b, want in ((a * 1.0, 0.0), (-a, math.pi)):
            got = homing_batch._angle(a, b)
            assert not np.isnan(got).any()
            assert (got == want).all()


def test_angle_with_a_zero_vector_is_pi() -> None:
    a = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0], [0.0, 0.0, 0.0]])
    b = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    with np.errstate(all="raise"):
        got = homing_batch._angle(a, b)
    assert got.dtype == np.float64
    assert got.tolist() == [math.pi, math.pi, math.pi]
    assert [scalar_angle(x, y) for x, y in zip(a, b, strict=True)] == [math.pi] * 3


def _feed_one(mon: BatchArrivalMonitor, tick: int, dt: float,
              angles_deg: list[float]) -> list[np.ndarray]:
    """One tick: every sample at home (deltas 0, still) but for v; [the verdicts]."""
    v = np.array([_v(a) for a in angles_deg])
    n = len(v)
    step = _Step(_Field(v, np.tile([0.0, 0.0, 1.0], (n, 1)), np.zeros((n, 3)),
                        np.ones((n, 3), dtype=bool)),
                 np.ones(n, dtype=bool), np.ones(n, dtype=bool), np.ones(n, dtype=bool))
    return [mon.update(tick * dt, step, np.zeros((n, 3)),  # type: ignore[arg-type]
                       np.full(n, math.radians(1.0)), np.full(n, 0.005), np.full(n, 0.2))]


def _feed(mon: BatchArrivalMonitor, ticks: int, dt: float,
          v_of: Callable[[int], list[float]]) -> list[np.ndarray]:
    """Ticks 0 to ``ticks`` - 1 with v at the angles ``v_of(tick)``; the verdicts per tick."""
    out: list[np.ndarray] = []
    for tick in range(ticks):
        out += _feed_one(mon, tick, dt, v_of(tick))
    return out


def test_ring_at_its_exact_bound_works_and_one_tick_shorter_refuses() -> None:
    # hold 1 s at 4 Hz: the first full window (ticks 0-4) is 5 ticks, so max_ticks 4 suffices
    # (the window plus the sum before it fit a ring of 6) and 3 is one too few.
    ok = BatchArrivalMonitor(1.0, "window", 1, 3, 3, max_ticks=4)
    verdicts = _feed(ok, 20, 0.25, lambda tick: [0.0])
    assert [bool(v[0]) for v in verdicts] == [False] * 4 + [True] * 16

    short = BatchArrivalMonitor(1.0, "window", 1, 3, 3, max_ticks=3)
    seen: list[np.ndarray] = []
    with pytest.raises(ValueError, match=r"^the hold window is longer than max_ticks$"):
        for tick in range(5):
            seen += _feed_one(short, tick, 0.25, [0.0])
    assert len(seen) == 4  # ticks 0-3 answered (no window yet), tick 4 refused


@pytest.mark.parametrize(("a_deg", "still"), [(0.255, False), (0.243, True)])
def test_half_windows_split_where_the_scalar_monitor_splits(a_deg: float, still: bool) -> None:
    # 51 samples (hold 1 s at 50 Hz): the scalar monitor's halves are samples 0-24 and 25-50.
    # The first 25 at +a, the last 26 at -a: the halves' means are 2a apart, against the
    # stillness threshold of 0.5 deg (STILL_FACTOR 0.5 x 1 deg). A split one sample early or
    # two late puts samples of the other side into a half and brings the means closer than
    # 0.5 deg.
    mon = BatchArrivalMonitor(1.0, "window", 1, 3, 3, max_ticks=53)
    verdicts = _feed(mon, 51, 0.02, lambda tick: [a_deg if tick < 25 else -a_deg])
    assert not any(bool(v[0]) for v in verdicts[:50])
    assert bool(verdicts[50][0]) is still


def test_a_two_sample_window_still_tests_its_halves() -> None:
    # hold 0.02 s at 50 Hz: two samples, halves of one each, 2.2 deg apart: not still.
    mon = BatchArrivalMonitor(0.02, "window", 2, 3, 3, max_ticks=3)
    verdicts = _feed(mon, 2, 0.02, lambda tick: [1.1 if tick == 0 else -1.1, 0.0])
    assert [bool(x) for x in verdicts[1]] == [False, True]


def test_verdicts_are_booleans() -> None:
    mon = BatchArrivalMonitor(1.0, "window", 2, 3, 3, max_ticks=6)
    verdicts = _feed(mon, 8, 0.25, lambda tick: [0.0, 5.0])
    assert all(v.dtype == np.bool_ for v in verdicts)  # before the window, and after
    assert verdicts[-1].tolist() == [True, False]


def test_smoothing_none_with_episodes_dropped_mid_run() -> None:
    verdicts = monitors(hover_scene(40, seed=2), "none", drop_at=35)

    assert any(any(row) for row in verdicts[35:])


def test_no_field_on_two_landmarks_of_one_home_bearing() -> None:
    # Landmarks 0 and 1 share a home bearing: with only them tracked there is no pair to
    # steer by (HomingLaw: _has_distinct_pair), with 0 and 2 there is.
    scene = make_scene(2, 3, 3, ticks=4, seed=3)
    for e, p in enumerate(scene.params):
        home = p.home_bearings.copy()
        home[1] = home[0]
        scene.params[e] = replace(p, home_bearings=home)
    law = BatchHomingLaw(batch_params(scene.params))
    tracked = np.array([[True, True, False], [True, False, True]])
    step = law.step(0.0, scene.u[0], tracked, scene.velocity[0])
    assert step.has_field.tolist() == [False, True]


def test_batch_law_with_an_integral_time_under_a_second() -> None:
    # The integral is on for any T_i > 0 (IntegralParams.enabled), not only above 1 s.
    scene = make_scene(8, 3, 3, ticks=60, seed=4, near=0.2)
    scene.params = [replace(p, integral=replace(p.integral, time_s=0.6))
                    if p.integral.enabled else p for p in scene.params]
    assert sum(p.integral.time_s == 0.6 for p in scene.params) >= 4
    fields, _ = fly(scene)
    assert fields > 0



def _aim_scene(n: int, lose_in_episode_1: bool, aim: Aim) -> Scene:
    """Bearings fixed in time: A and B close, C far to the side. Episode 0 never tracks C
    (the cone of A and B alone, and their mean, is +z; with C it would not be); episode 1
    tracks all three, and loses C after 0.5 s when asked (the mean rule with its memory)."""
    scene = make_scene(n, 3, 3, ticks=60, seed=7)
    rows = np.array([[0.2, 0.0, 1.0], [-0.2, 0.0, 1.0], [1.0, 0.0, 0.3]])
    u = rows / np.linalg.norm(rows, axis=-1, keepdims=True)
    scene.u = np.broadcast_to(u, scene.u.shape).copy()
    scene.tracked = np.ones(scene.tracked.shape, dtype=bool)
    scene.tracked[:, 0, 2] = False
    if lose_in_episode_1:
        scene.tracked[10:, 1, 2] = False
    scene.params = [replace(p, aim=aim) for p in scene.params]
    return scene


@pytest.mark.parametrize("aim", ["enclosing", "mean"])
@pytest.mark.parametrize(("n", "lose_in_episode_1", "drop_at"),
                         [(1, False, None), (2, True, None), (2, False, 30)])
def test_the_aim_leaves_out_a_landmark_never_tracked(aim: Aim, n: int, lose_in_episode_1: bool,
                                                     drop_at: int | None) -> None:
    # Past the acquisition wait (1 s) episode 0 aims with two of three landmarks: both laws
    # must aim at +z, not at an axis that also counts C; after a drop (take) the batch
    # keeps its aim rule.
    scene = _aim_scene(n, lose_in_episode_1, aim)
    fields, aims = fly(scene, drop_at=drop_at)
    assert fields > 0 and aims > 0
    law = HomingLaw(scene.params[0])
    for t in scene.times:
        step = law.step(TrackedBearings(float(t), ("L0", "L1"), scene.u[0, 0, :2]),
                        np.zeros(3))
    assert step.gimbal_axis_ned is not None
    np.testing.assert_allclose(step.gimbal_axis_ned, [0.0, 0.0, 1.0], atol=1e-12)
