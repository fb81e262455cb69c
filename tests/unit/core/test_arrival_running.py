"""The arrival monitor's running window totals give the verdicts of summing the window anew.

ArrivalMonitor keeps fixed-point running totals of its window (the whole window and its first
half) instead of summing the window's samples every tick. Integer sums are exact, so every
verdict must be the one of the direct computation, which this file writes out independently
(the monitor as it was before the running totals: sum the deques at each tick, and the
still-now clause on the window's last third; the every-tick speed clause as the largest speed
given in the window). Streams near
convergence, so the verdicts flip: bearing noise, a slow drift, velocity bursts, jittered
control times, gaps in the visibility (resets), a change of the number of pairs.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pytest

from companion.core.arrival import (
    STILL_DELTA_FACTOR,
    STILL_FACTOR,
    TAIL_PARTS,
    ArrivalMonitor,
    ArrivalThresholds,
    fixed_mean,
    to_fixed,
)
from companion.core.field import FieldValue
from companion.core.homing import HomingStep
from companion.core.measurement import angle_between

TH = ArrivalThresholds(max_angle_rad=math.radians(1.0), max_delta=0.005, max_speed_m_s=0.2,
                       hold_s=0.5, still_now=True)


class DirectMonitor:
    """The window test computed from the window's samples at every tick."""

    def __init__(self, th: ArrivalThresholds) -> None:
        self.th = th
        self.t: deque[float] = deque()
        self.v: deque[np.ndarray] = deque()
        self.d: deque[np.ndarray] = deque()
        self.vel: deque[np.ndarray] = deque()
        self.speed: deque[float] = deque()

    def update(self, t_s: float, fv: FieldValue | None, all_visible: bool,
               velocity: np.ndarray) -> bool:
        th = self.th
        if fv is None or not all_visible or (self.d and self.d[-1].shape != fv.deltas.shape):
            for q in (self.t, self.v, self.d, self.vel, self.speed):
                q.clear()
            if fv is None or not all_visible:
                return False
        self.t.append(t_s)
        self.v.append(to_fixed(fv.v))
        self.d.append(to_fixed(fv.deltas))
        self.vel.append(to_fixed(velocity))
        self.speed.append(float(np.linalg.norm(velocity)))
        while len(self.t) > 1 and t_s - self.t[1] >= th.hold_s:
            for q in (self.t, self.v, self.d, self.vel, self.speed):
                q.popleft()
        if t_s - self.t[0] < th.hold_s:
            return False
        n = len(self.t)
        v, d, vel = np.array(self.v), np.array(self.d), np.array(self.vel)
        converged = (angle_between(fixed_mean(v.sum(axis=0), n), fv.v_star) < th.max_angle_rad
                     and float(np.abs(fixed_mean(d.sum(axis=0), n)).max()) < th.max_delta)
        mean_vel = fixed_mean(vel.sum(axis=0), n)
        if not converged or math.sqrt(float(mean_vel @ mean_vel)) >= th.max_speed_m_s:
            return False
        if th.every_tick and max(self.speed) >= th.max_speed_m_s:
            return False
        half = n // 2
        if half < 1:
            return True
        pairs = d.shape[1]
        moved = abs(float(fixed_mean(np.asarray(d[:half].sum()), half)) / pairs
                    - float(fixed_mean(np.asarray(d[half:].sum()), n - half)) / pairs)
        if not (angle_between(fixed_mean(v[:half].sum(axis=0), half),
                              fixed_mean(v[half:].sum(axis=0), n - half))
                < STILL_FACTOR * th.max_angle_rad and moved < STILL_DELTA_FACTOR * th.max_delta):
            return False
        # Still now: the same on the window's last n // TAIL_PARTS samples, thresholds / parts.
        m = n // TAIL_PARTS
        if m < 2:
            return True
        h = m // 2
        tv, td = v[n - m:], d[n - m:]
        moved = abs(float(fixed_mean(np.asarray(td[:h].sum()), h)) / pairs
                    - float(fixed_mean(np.asarray(td[h:].sum()), m - h)) / pairs)
        return (angle_between(fixed_mean(tv[:h].sum(axis=0), h),
                              fixed_mean(tv[h:].sum(axis=0), m - h))
                < STILL_FACTOR * th.max_angle_rad / TAIL_PARTS
                and moved < STILL_DELTA_FACTOR * th.max_delta / TAIL_PARTS)


def field(v: np.ndarray, deltas: np.ndarray) -> FieldValue:
    zero = np.zeros(3)
    return FieldValue(f=zero, f_t=zero, f_n=zero, v=v, v_star=np.array([0.0, 0.0, 1.0]),
                      delta_min=float(deltas.min()), pair=(0, 1), delta_range=0.0, g_t=0.0,
                      g_n=0.0, s=0.0, delta_abs_max=float(np.abs(deltas).max()),
                      max_pair_angle_rad=1.0, deltas=deltas)


@pytest.mark.parametrize("seed", range(6))
def test_running_totals_give_the_direct_verdict_at_every_tick(seed: int) -> None:
    rng = np.random.default_rng(seed)
    monitor, direct = ArrivalMonitor(TH), DirectMonitor(TH)
    t, pairs = 0.0, 3
    x, x_rate, c, c_rate = 0.0, 0.0, 0.0, 0.0  # v's offset from v* (rad), the deltas' offset
    verdicts = []
    for n in range(2500):
        t += 0.02 + rng.uniform(-0.012, 0.012)  # the window holds 17-50 samples
        if rng.random() < 0.003:
            pairs = int(rng.choice([1, 3, 6, 10]))  # another landmark count
        if n % 60 == 0:  # segments of stillness and of drifts the halves' tests see or not
            x_rate = math.radians(float(rng.choice([0.0, 0.5, 1.5, 3.0]))) * rng.choice([-1, 1])
            c_rate = float(rng.choice([0.0, 0.005, 0.01, 0.03])) * rng.choice([-1, 1])
        x = float(np.clip(x + 0.02 * x_rate, -math.radians(1.2), math.radians(1.2)))
        c = float(np.clip(c + 0.02 * c_rate, -0.006, 0.006))
        v = np.array([math.sin(x) + 0.001 * rng.normal(), 0.001 * rng.normal(), math.cos(x)])
        v /= np.linalg.norm(v)
        deltas = c + 0.001 * rng.normal(size=pairs)
        vel = rng.normal(scale=0.05, size=3) + (0.4 if rng.random() < 0.004 else 0.0)
        if n % 500 < 250:  # ticks near max_speed, so the every-tick clause decides some windows
            vel = vel + (0.12 if rng.random() < 0.005 else 0.0)
        visible = rng.random() > 0.004
        fv = None if rng.random() < 0.002 else field(v, deltas)
        got = monitor.update(t, HomingStep(fv, None, None, ("A",), visible, True, None), vel)
        want = direct.update(t, fv, visible, vel)
        assert got == want, f"tick {n}"
        verdicts.append(got)

    # both verdicts, many times (the still-now and every-tick clauses refuse more of it:
    # 10-73 True over the seeds)
    assert 5 < sum(verdicts) < len(verdicts) - 10


@pytest.mark.parametrize("seed", range(3))
def test_the_convergence_terms_are_the_window_means_of_numpy_to_the_bit(seed: int) -> None:
    """The monitor's convergence terms (the angle of the window's mean v to v*, the largest
    |mean delta_ij|) on plain floats are the floats of fixed_mean over the summed window
    (numpy), compared exactly: 1 to 120 pairs, deltas up to 2 in size, windows of 17-50."""
    rng = np.random.default_rng(100 + seed)
    monitor, direct = ArrivalMonitor(TH), DirectMonitor(TH)
    t, pairs, checked = 0.0, 3, 0
    for n in range(1500):
        t += 0.02 + rng.uniform(-0.012, 0.012)
        if n % 250 == 0:
            pairs = int(rng.choice([1, 6, 28, 120]))
        v = rng.normal(size=3) * rng.choice([1e-3, 1.0]) + np.array([0.0, 0.0, 1.0])
        v /= np.linalg.norm(v)
        deltas = rng.uniform(-2.0, 2.0, size=pairs) * rng.choice([1e-4, 1e-2, 1.0])
        fv = field(v, deltas)
        vel = rng.normal(scale=0.05, size=3)
        monitor.update(t, HomingStep(fv, None, None, ("A",), True, True, None), vel)
        direct.update(t, fv, True, vel)
        m = len(direct.t)
        want = (angle_between(fixed_mean(np.array(direct.v).sum(axis=0), m), fv.v_star),
                float(np.abs(fixed_mean(np.array(direct.d).sum(axis=0), m)).max()))
        assert monitor._converged_terms() == want, f"tick {n}"
        checked += 1
    assert checked == 1500
