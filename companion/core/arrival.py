"""The bearing-only arrival test (docs/configuration.md), held for ``hold_s``.

:class:`ArrivalMonitor` turns the homing law's steps (:class:`companion.core.homing.HomingStep`)
into the verdict the supervisor acts on; :class:`ArrivalThresholds` are the mission's
``arrival`` keys in SI units. Pure: time is passed in.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from itertools import islice
from typing import Protocol

import numpy as np

from companion.core.field import FieldValue
from companion.core.measurement import angle_between
from companion.core.types import FloatArray


class LawStep(Protocol):
    """What the test reads of one step of the homing law (:class:`companion.core.homing.HomingStep`)."""

    @property
    def field(self) -> FieldValue | None: ...

    @property
    def all_visible(self) -> bool: ...

    @property
    def arrival_condition(self) -> bool: ...


@dataclass(frozen=True, slots=True)
class ArrivalThresholds:
    """Bearing-only arrival test (mission ``arrival``), radians / cosine units / m/s / s."""

    max_angle_rad: float = math.radians(1.0)
    max_delta: float = 0.005
    max_speed_m_s: float = 0.2
    hold_s: float = 1.0
    still_now: bool = False  # the still-now clause (TAIL_PARTS); mission arrival.still_now
    every_tick: bool = True  # the reported speed under max_speed at every tick (no tick speed
    # given); mission arrival.every_tick


STILL_FACTOR = 0.5
"""The bearing stillness test's angle threshold, in units of ``max_angle``: the two
half-windows' mean v may be ``max_angle`` / 2 apart. A steady drift moves a half-window's mean
by half of what it moves the bearings over the whole window, so this bounds the bearings'
motion over ``hold_s`` by about the convergence tolerance itself: a vehicle that would leave
the converged region within one hold window is not still. At 17 m from the landmarks
(configs/worlds/px4_sih.yaml) 0.5 deg of v per second is 0.15 m/s across the bearings."""

STILL_DELTA_FACTOR = 0.5
"""The same for the delta_ij, in units of ``max_delta``, on the halves' means averaged over the
pairs: the deltas see the motion along the bearings (a climb at home hardly turns v but moves
every delta_ij one way; 0.2 m/s for 0.5 s at 17 m moves them by about 0.005), while their noise
averages down over the pairs (the largest pair's, as v's test is taken, left 2 of 6 noisy
starts on configs/worlds/six.yaml, 15 pairs, undeclared). Measured (random starts of px4_sih in
lockstep, noise 0 / 0.5 deg, issue 21): with both factors 2 (the largest pair), as until then,
19 / 13 of 40 declarations were made at a truth speed above 0.2 m/s (fastest 0.42 m/s); with
the angle factor 0.5 and the delta factor 2, 12 / 14 of 40; with both 0.5, over the pairs, 2 /
5 of 20 (fastest 0.30 m/s), every start declared; six.yaml and default.yaml: 20 / 20 declared,
none above 0.2 m/s."""


TAIL_PARTS = 3
"""The stillness test again on the window's last 1 / ``TAIL_PARTS`` (its two halves agree
within the thresholds above divided by ``TAIL_PARTS``): the same bound on the bearings' rate
(a steady drift moves a sub-window's half-means apart by half of what it moves the bearings
over the sub-window), measured at the window's end instead of over the whole window. The
whole-window halves see a window's mean drift; a vehicle that sat still at a turning point
and moves off in the window's last few tenths of a second passes them, and was declared
there at a truth speed above 0.2 m/s. Measured (configs/worlds/px4_sih.yaml in lockstep,
bench/arrival_declarations.py, 40 starts, 120 s; docs/results.md, "Arrival: still now"):
noise off, 0 of 39 declarations above 0.2 m/s (2 of 40 without the clause); 0.5 deg, 4 of
30 (11 of 40), fewer declared (30 of 40 against 40). With the last half instead, or the
tail's thresholds 1.5 times looser, noise-off declarations above 0.2 m/s came back."""

FIXED_POINT_SCALE = 2.0**32
"""The window's samples are summed in fixed point, in units of 2**-32 (2.3e-10 of a unit
bearing component, a radian or a m/s, far below any threshold): integer sums are exact
in any order, so the batched engine (:class:`companion.core.homing_batch.BatchArrivalMonitor`)
takes a window's sum as the difference of two running sums, in O(1) per tick, and gets
the same means as this monitor bit for bit."""


def tick_speed(velocity_m_s: FloatArray) -> FloatArray:
    """|v| over the last axis (m/s), by the same element-wise operations whatever the leading
    shape (the column products added in order, then the square root), so the scalar monitor's
    (d,) and the batched monitor's (N, d) give the same floats bit for bit."""
    v = np.asarray(velocity_m_s, dtype=np.float64)
    sq = v[..., 0] * v[..., 0]
    for i in range(1, v.shape[-1]):
        sq = sq + v[..., i] * v[..., i]
    out: FloatArray = np.sqrt(sq)
    return out


def inertial_tick_speed(velocity_m_s: FloatArray, running: np.ndarray | bool,
                        sigma_m_s: FloatArray | float = 0.0, sigmas: float = 0.0) -> FloatArray:
    """The speed the every-tick clause tests where the inertial velocity is configured
    (``control.velocity_source: bearings_inertial``), m/s over the leading shape: the speed of
    the velocity the test is given where the filter runs (its own, or the block while it is not
    settled), infinite where it does not run and the test falls back on the autopilot's
    report: the companion then damps on the report, and a window on it is not a promise
    (docs/results.md, "Arrival at every tick").

    ``sigmas`` > 0 (mission ``arrival.speed_sigmas``): the filter's speed plus ``sigmas`` times
    its velocity 1-sigma ``sigma_m_s`` (the filter's ``velocity_sigma()``, its worst
    direction), an upper bound on the speed the filter cannot rule out: a filter that lags a
    vehicle speeding up near home reads it under ``max_speed`` while it is not (PX4 flavour of
    the standard bench, 2 deg: 0.184 / 0.148 m/s read, 0.212 / 0.200 m/s true, sigma
    0.07 m/s; docs/results.md, "Arrival: the filter's uncertainty"). The same floats in every
    shape (one product and one sum per element)."""
    speed = tick_speed(velocity_m_s)
    if sigmas > 0.0:
        speed = speed + sigmas * np.where(running, sigma_m_s, 0.0)
    out: FloatArray = np.where(running, speed, np.inf)
    return out


def to_fixed(x: FloatArray) -> np.ndarray:
    """``x`` (finite) in fixed point: int64 units of 1 / :data:`FIXED_POINT_SCALE`."""
    out: np.ndarray = np.rint(np.asarray(x, dtype=np.float64) * FIXED_POINT_SCALE).astype(np.int64)
    return out


def fixed_mean(total: np.ndarray, count: int) -> FloatArray:
    """The mean of ``count`` fixed-point samples whose exact sum is ``total``."""
    out: FloatArray = total.astype(np.float64) / FIXED_POINT_SCALE / count
    return out


class ArrivalMonitor:
    """The bearing-only arrival test of docs/configuration.md, held for ``hold_s``.

    Each control step contributes (v, the delta_ij, the reported velocity) while every
    mission landmark is tracked. With ``smoothing="window"`` (the default) arrival is
    declared once the samples span ``hold_s`` and, over that window:

    - converged: the angle between the window's mean v and v* is below ``max_angle``
      and the largest |mean delta_ij| is below ``max_delta``;
    - still, by the bearings: the first and second halves of the window agree (the
      angle between their mean v below ``max_angle`` / 2, their mean delta_ij, averaged
      over the pairs, within ``max_delta`` / 2: :data:`STILL_FACTOR`,
      :data:`STILL_DELTA_FACTOR`), so the bearings moved less than the
      convergence tolerance over ``hold_s``; this is the witness that sees a drift the
      reported velocity hides (a biased estimate, or an autopilot that holds its biased
      estimate at zero while the vehicle moves);
    - still now (``still_now``, mission ``arrival.still_now``, off by default): the same
      halves test on the window's last 1 / :data:`TAIL_PARTS` with the thresholds divided
      by :data:`TAIL_PARTS` (the same bound on the bearings' rate, at
      the window's end: a vehicle that moves off in the window's last tenths of a second
      passes the whole-window halves);
    - still, by the autopilot: the norm of the window's mean reported velocity is
      below ``max_speed``;
    - still at every tick: the speed at each sample of the window is below ``max_speed``
      too. A vehicle ringing about home with a period near ``hold_s`` has a window mean
      velocity near zero and bearings whose halves agree while it passes home at its peak
      speed: on the PX4 flavour of the standard bench (paper_fig3_3d, landmarks 3 m away,
      noise off) three declarations at 0.21-0.24 m/s true had windows whose mean inertial
      velocity was 0.03-0.04 m/s and largest 0.21-0.25 m/s; a fourth, and two at 2 deg
      (0.24-0.30 m/s, one 0.40 m from home), were made on windows in which the inertial
      filter had stopped and the test read PX4's report (docs/results.md, "Arrival at every
      tick"). The speed tested is the caller's ``tick_speed_m_s``: where the inertial
      velocity is configured, its speed where it runs and infinity where it falls back on
      the report (:func:`inertial_tick_speed`); elsewhere the reported speed with
      ``every_tick`` (mission ``arrival.every_tick``: true by default, ArduCopter's report
      has 0.02 m/s of white noise on the twin; false among PX4's defaults, whose report
      walks 0.2 m/s) and nothing without.

    Averaging takes the camera noise out of the test: an instantaneous max over
    k(k-1)/2 noisy pairs is biased upward by the noise and rarely holds for a second
    (measured: at home, 0.3 deg noise, six landmarks, the tracked max |delta| has median
    0.0055). The reported velocity is averaged too: a real EKF's velocity is noisy
    (PX4 SITL hovering: spread 0.1-0.3 m/s), so an instantaneous speed test resets the
    window for ever, while the bearing halves see the motion the estimate's error hides
    (PX4 SITL: declared while it reported 0.15 m/s and drifted 0.2 m/s); the every-tick
    clause bounds each sample where the velocity is smooth enough for it (above). A bias
    of the reported velocity (ArduCopter SITL: 0.022 m/s) stays in the mean: set
    ``max_speed`` above what the autopilot reads hovering.
    ``smoothing="none"`` tests each instant, as written in the contract. Time is passed in.
    """

    def __init__(self, thresholds: ArrivalThresholds, smoothing: str = "window") -> None:
        if smoothing not in ("window", "none"):
            raise ValueError(f"smoothing must be 'window' or 'none', got {smoothing!r}")
        self.thresholds = thresholds
        self.smoothing = smoothing
        self._t: deque[float] = deque()
        # The window's samples in fixed point (to_fixed).
        self._v: deque[np.ndarray] = deque()
        self._d: deque[np.ndarray] = deque()
        self._vel: deque[np.ndarray] = deque()
        self._fast: deque[int] = deque()
        """Per sample 1 where the velocity given was at or above ``max_speed`` (every_tick)."""
        self._n_fast = 0
        self._v_star: FloatArray | None = None
        # Running fixed-point totals of the window (exact: the same integers as summing the
        # deques, in O(1) per tick instead of O(window)): v, the deltas and the velocity over
        # the whole window; v and the deltas' grand total over its first ``_half`` samples.
        self._sum_v = self._sum_d = self._sum_vel = self._first_v = np.zeros(0, np.int64)
        self._first_d = 0
        self._half = 0

    def update(self, t_s: float, step: LawStep, velocity_m_s: FloatArray,
               tick_speed_m_s: float | None = None) -> bool:
        """Feed one control step at ``t_s`` with the reported velocity (NED m/s); True once
        the test has held for ``hold_s``.

        ``tick_speed_m_s``: the speed the every-tick clause tests at this tick (m/s; the
        caller's, :func:`inertial_tick_speed` where the inertial velocity is configured);
        None: ``|velocity_m_s|`` with ``every_tick``, nothing without."""
        th = self.thresholds
        fv = step.field
        if fv is None or not step.all_visible:
            self.reset()
            return False
        if self.smoothing == "none":
            speed = math.sqrt(float(velocity_m_s @ velocity_m_s))
            if not step.arrival_condition or speed >= th.max_speed_m_s:
                self.reset()
                return False
            if not self._t:
                self._t.append(t_s)
            return t_s - self._t[0] >= th.hold_s
        if self._v_star is not None and self._d and self._d[-1].shape != fv.deltas.shape:
            self.reset()
        # One conversion for the three (the same integers as converting each: to_fixed works
        # element by element), then views of it.
        dim, pairs = fv.v.shape[0], fv.deltas.shape[0]
        x = to_fixed(np.concatenate((fv.v, fv.deltas, velocity_m_s)))
        v, d, vel = x[:dim], x[dim:dim + pairs], x[dim + pairs:]
        if self._t:
            self._sum_v = self._sum_v + v
            self._sum_d = self._sum_d + d
            self._sum_vel = self._sum_vel + vel
        else:
            self._sum_v, self._sum_d, self._sum_vel = v, d, vel
            self._first_v, self._first_d, self._half = np.zeros_like(v), 0, 0
        self._t.append(t_s)
        self._v.append(v)
        self._d.append(d)
        self._vel.append(vel)
        speed = (tick_speed_m_s if tick_speed_m_s is not None
                 else float(tick_speed(velocity_m_s)) if th.every_tick else 0.0)
        fast = int(speed >= th.max_speed_m_s)
        self._fast.append(fast)
        self._n_fast += fast
        self._v_star = fv.v_star
        while len(self._t) > 1 and t_s - self._t[1] >= th.hold_s:
            self._t.popleft()
            old_v, old_d = self._v.popleft(), self._d.popleft()
            self._sum_v = self._sum_v - old_v
            self._sum_d = self._sum_d - old_d
            self._sum_vel = self._sum_vel - self._vel.popleft()
            self._n_fast -= self._fast.popleft()
            if self._half:  # the oldest sample was in the first half
                self._half -= 1
                self._first_v = self._first_v - old_v
                self._first_d -= int(old_d.sum())
        if t_s - self._t[0] < th.hold_s:
            return False
        return self._converged() and self._still()

    def _converged(self) -> bool:
        th = self.thresholds
        angle, delta_max = self._converged_terms()
        return angle < th.max_angle_rad and delta_max < th.max_delta

    def _converged_terms(self) -> tuple[float, float]:
        """The angle between the window's mean v and v* (rad) and the largest |mean delta_ij|:
        :func:`fixed_mean` on plain floats (an int's conversion, then the same two divisions),
        and the largest |total| converted once (the conversion and the divisions by positive
        numbers are monotone, so the largest mean is the largest total's): the same floats as
        the arrays' means, with fewer numpy calls (issue 22: with the single conversion in
        :meth:`update`, 14 -> 11 us per update at k = 4 by bench/arrival_ab.py)."""
        assert self._v_star is not None
        n = len(self._t)
        mean_v = [float(x) / FIXED_POINT_SCALE / n for x in self._sum_v.tolist()]
        delta_max = float(int(np.abs(self._sum_d).max())) / FIXED_POINT_SCALE / n
        return angle_between(mean_v, self._v_star), delta_max

    def _still(self) -> bool:
        th = self.thresholds
        n = len(self._t)
        mean_vel = fixed_mean(self._sum_vel, n)
        if math.sqrt(float(mean_vel @ mean_vel)) >= th.max_speed_m_s:
            return False
        if self._n_fast:
            return False
        half = n // 2
        if half < 1:
            return True
        self._move_half(half)
        first_v = fixed_mean(self._first_v, half)
        second_v = fixed_mean(self._sum_v - self._first_v, n - half)
        # The deltas' drift: the halves' means over every pair (exact fixed-point totals), so
        # that a drift along the bearings, which moves the deltas together, stands out of the
        # noise, which averages down over the pairs.
        pairs = self._sum_d.shape[0]
        first_d = self._first_d
        second_d = int(self._sum_d.sum()) - first_d
        moved = abs(float(fixed_mean(np.asarray(first_d), half)) / pairs
                    - float(fixed_mean(np.asarray(second_d), n - half)) / pairs)
        return angle_between(first_v, second_v) < STILL_FACTOR * th.max_angle_rad and \
            moved < STILL_DELTA_FACTOR * th.max_delta and \
            (not th.still_now or self._still_at_the_end())

    def _still_at_the_end(self) -> bool:
        """The halves test on the window's last ``n // TAIL_PARTS`` samples, its thresholds
        divided by :data:`TAIL_PARTS` (exact integer sums over the deques' tail, so the batched
        monitor's differences of running sums give the same means)."""
        th = self.thresholds
        n = len(self._t)
        tail = n // TAIL_PARTS
        if tail < 2:
            return True
        half = tail // 2
        start = n - tail
        first_v = sum(islice(self._v, start, start + half), np.zeros_like(self._sum_v))
        second_v = sum(islice(self._v, start + half, n), np.zeros_like(self._sum_v))
        first_d = sum(int(d.sum()) for d in islice(self._d, start, start + half))
        second_d = sum(int(d.sum()) for d in islice(self._d, start + half, n))
        pairs = self._sum_d.shape[0]
        moved = abs(float(fixed_mean(np.asarray(first_d), half)) / pairs
                    - float(fixed_mean(np.asarray(second_d), tail - half)) / pairs)
        angle = angle_between(fixed_mean(first_v, half), fixed_mean(second_v, tail - half))
        return angle < STILL_FACTOR * th.max_angle_rad / TAIL_PARTS and \
            moved < STILL_DELTA_FACTOR * th.max_delta / TAIL_PARTS

    def _move_half(self, half: int) -> None:
        """Make the first-half totals cover the window's first ``half`` samples (they only
        grow: each sample dropped from the window's front leaves the first half too)."""
        while self._half < half:
            v, d = self._v[self._half], self._d[self._half]
            self._first_v = self._first_v + v
            self._first_d += int(d.sum())
            self._half += 1
        while self._half > half:
            self._half -= 1
            v, d = self._v[self._half], self._d[self._half]
            self._first_v = self._first_v - v
            self._first_d -= int(d.sum())

    def reset(self) -> None:
        self._half = 0
        self._t.clear()
        self._v.clear()
        self._d.clear()
        self._vel.clear()
        self._fast.clear()
        self._n_fast = 0
