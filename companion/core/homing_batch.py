"""The homing law and the arrival test for N episodes at once (the batched lockstep engine).

:class:`BatchHomingLaw` is :class:`companion.core.homing.HomingLaw` on arrays with a
leading episode axis, and :class:`BatchArrivalMonitor` is
:class:`companion.core.arrival.ArrivalMonitor`; their maths are the core's own
broadcasting functions (:func:`companion.core.field.navigation_field_batch`,
:func:`companion.core.control.double_integrator_accel_batch`,
:func:`companion.core.control.gimbal_axis_batch`). What is composed here is what
the scalar classes compose, per episode:

- the field on the tracked subset (a mask over the mission's landmarks), with v*
  the subset's mean home bearing; no field with fewer than two tracked
  landmarks of distinct home bearings;
- the integral action on the field near home (per-episode integral with its zone,
  cap and reset, :class:`companion.core.homing.IntegralParams`);
- the acceleration law on the field (or on a peer's homing direction);
- the gimbal aim (``aim``, :mod:`companion.core.aim`): the mean of the tracked bearings
  and the remembered bearings of the landmarks lost, summed in the order the scalar law sums them (tracked
  in mission order, then the lost ones in the order they were first tracked),
  left alone while acquiring (:data:`companion.core.homing.ACQUIRE_S`); or (``enclosing``)
  the centre of the smallest cone holding the tracked bearings while none is lost;
- the bearing-only arrival condition and, in the monitor, its hold window.

The episodes share the control clock (the engine groups them so). Bearing-only
like the scalar law: the inputs are bearings, a mask and the reported velocity.

A safety filter (issue 13) goes between :meth:`BatchHomingLaw.step`'s acceleration
and the setpoint, as one more batched stage in the engine.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from companion.core.aim import Aim, enclosing_axis_batch
from companion.core.arrival import (
    STILL_DELTA_FACTOR,
    STILL_FACTOR,
    TAIL_PARTS,
    fixed_mean,
    tick_speed,
    to_fixed,
)
from companion.core.batchops import any_last, count_last, dot_last, max_last, norm_last
from companion.core.control import double_integrator_accel_batch, gimbal_axis_batch
from companion.core.field import FieldBatch, Guard, RangeProxy, Terminal, navigation_field_batch
from companion.core.gain_schedule import damping_scale
from companion.core.homing import ACQUIRE_S, MAX_INTEGRAL_STEP_S
from companion.core.types import FloatArray

BatchDirection = Callable[[FloatArray, FloatArray, np.ndarray], FloatArray]
"""(u (N, k, d), u_star (N, k, d), mask (N, k)) -> a homing direction (N, d) that replaces
the field in the acceleration law (a peer law from the literature)."""


@dataclass(frozen=True)
class BatchHomingParams:
    """:class:`companion.core.homing.HomingParams` of N episodes: arrays of shape (N,)
    (``home_bearings`` (N, k, d)); the field's two options are common to the batch.
    ``integral_time_s`` 0 turns the integral off; ``integral_cap`` is
    max_accel T_i / accel_gain, the integral's norm limit."""

    home_bearings: FloatArray
    eps: FloatArray
    guard_margin: FloatArray
    tangential_gain: FloatArray
    accel_gain: FloatArray
    damping_per_s: FloatArray
    max_accel_m_s2: FloatArray
    max_speed_m_s: FloatArray
    max_angle_rad: FloatArray
    max_delta: FloatArray
    arrival_max_speed_m_s: FloatArray
    integral_time_s: FloatArray
    integral_cap: FloatArray
    integral_zone: FloatArray
    terminal: Terminal
    range_proxy: RangeProxy
    aim: Aim = "mean"
    guard: Guard = "switch"

    def take(self, rows: np.ndarray) -> BatchHomingParams:
        """The constants of the episodes ``rows``."""
        return BatchHomingParams(
            home_bearings=self.home_bearings[rows], eps=self.eps[rows],
            guard_margin=self.guard_margin[rows], tangential_gain=self.tangential_gain[rows],
            accel_gain=self.accel_gain[rows],
            damping_per_s=self.damping_per_s[rows], max_accel_m_s2=self.max_accel_m_s2[rows],
            max_speed_m_s=self.max_speed_m_s[rows], max_angle_rad=self.max_angle_rad[rows],
            max_delta=self.max_delta[rows], arrival_max_speed_m_s=self.arrival_max_speed_m_s[rows],
            integral_time_s=self.integral_time_s[rows], integral_cap=self.integral_cap[rows],
            integral_zone=self.integral_zone[rows],
            terminal=self.terminal, range_proxy=self.range_proxy, aim=self.aim,
            guard=self.guard,
        )


@dataclass(frozen=True)
class BatchStep:
    """One evaluation of the law for N episodes (:class:`companion.core.homing.HomingStep`).

    Attributes
    ----------
    field : FieldBatch
        The field on each episode's tracked subset (meaningless where ``has_field`` is False).
    has_field : np.ndarray
        (N,) bool: two or more tracked landmarks with distinct home bearings.
    accel_ned_m_s2 : FloatArray
        (N, d) the setpoint where ``has_field``.
    aim_ned : FloatArray
        (N, d) the gimbal axis where ``aim_defined``.
    aim_defined : np.ndarray
        (N,) bool: HomingStep.gimbal_axis_ned is not None.
    all_visible : np.ndarray
        (N,) bool: every mission landmark is tracked (and there is a field).
    arrival_condition : np.ndarray
        (N,) bool: this instant passes the bearing-only arrival test.
    """

    field: FieldBatch
    has_field: np.ndarray
    accel_ned_m_s2: FloatArray
    aim_ned: FloatArray
    aim_defined: np.ndarray
    all_visible: np.ndarray
    arrival_condition: np.ndarray


class BatchHomingLaw:
    """:class:`companion.core.homing.HomingLaw` for N episodes (module docstring).

    Parameters
    ----------
    params
        The episodes' constants.
    direction
        None: the field flies; else a peer's homing direction (:data:`BatchDirection`),
        with the field still evaluated for the arrival test and the gimbal, as
        :class:`sim.bench.peers.PeerLaw` does.
    """

    def __init__(self, params: BatchHomingParams, direction: BatchDirection | None = None) -> None:
        self.params = params
        self.direction = direction
        n, k, d = params.home_bearings.shape
        self._remembered = np.zeros((n, k, d))
        self._have = np.zeros((n, k), dtype=bool)
        self._rank = np.zeros((n, k), dtype=np.int64)
        self._first_tracked_s = np.full(n, np.nan)
        self._integral = np.zeros((n, d))
        self._integral_t_s = np.full(n, np.nan)

    def take(self, rows: np.ndarray) -> None:
        """Keep the episodes ``rows``."""
        self.params = self.params.take(rows)
        self._remembered = self._remembered[rows]
        self._have = self._have[rows]
        self._rank = self._rank[rows]
        self._first_tracked_s = self._first_tracked_s[rows]
        self._integral = self._integral[rows]
        self._integral_t_s = self._integral_t_s[rows]

    def step(self, t_s: float, u: FloatArray, tracked: np.ndarray,
             velocity_m_s: FloatArray, gain_scale: FloatArray | None = None) -> BatchStep:
        """Evaluate the field and the control law on each episode's tracked bearings.

        Parameters
        ----------
        t_s
            The control time (common to the batch).
        u
            Unit bearings (N, k, d) in mission order; rows not ``tracked`` are ignored.
        tracked
            (N, k) bool: the landmarks the tracker offers now.
        velocity_m_s
            Reported velocity (N, d), NED m/s.
        gain_scale
            (N,) s of a gain schedule (:func:`companion.core.gain_schedule.scaled_gains`
            per episode); None: the gains as they are.
        """
        p = self.params
        gain, damping, cap = p.accel_gain, p.damping_per_s, p.integral_cap
        if gain_scale is not None:
            gain = gain * gain_scale
            damping = damping * damping_scale(gain_scale)
            cap = cap / gain_scale  # max_accel T_i / accel_gain on the scaled gain
        aim, aim_defined = self._aim(t_s, u, tracked)
        fb = navigation_field_batch(u, p.home_bearings, p.eps, p.terminal, p.range_proxy,
                                    p.guard_margin, tangential_gain=p.tangential_gain,
                                    mask=tracked, guard=p.guard)
        count = count_last(tracked)
        has_field = (count >= 2) & fb.has_pair
        all_visible = has_field & (count == tracked.shape[-1])
        command = self._integrate(fb.f, t_s, has_field, all_visible, cap)
        g = command if self.direction is None else self.direction(u, p.home_bearings, tracked)
        accel = double_integrator_accel_batch(g, velocity_m_s, gain, damping,
                                              p.max_accel_m_s2, p.max_speed_m_s)
        speed = norm_last(velocity_m_s)
        arrived = (all_visible & (fb.angle_to_home_rad < p.max_angle_rad)
                   & (fb.delta_abs_max < p.max_delta) & (speed < p.arrival_max_speed_m_s))
        return BatchStep(field=fb, has_field=has_field, accel_ned_m_s2=accel, aim_ned=aim,
                         aim_defined=aim_defined, all_visible=all_visible,
                         arrival_condition=arrived)

    def _integrate(self, f: FloatArray, t_s: float, has_field: np.ndarray,
                   all_visible: np.ndarray, cap: FloatArray) -> FloatArray:
        """HomingLaw._integrate per episode: f + I / T_i where the integral is on; I reset
        where there is no field, advanced by f dt inside the zone, capped at ``cap`` (N,)."""
        p = self.params
        on = p.integral_time_s > 0.0
        if not on.any():
            return f
        reset = on & ~has_field
        self._integral[reset] = 0.0
        self._integral_t_s[reset] = np.nan
        live = on & has_field
        last = self._integral_t_s
        grow = live & ~np.isnan(last) & all_visible & (norm_last(f) < p.integral_zone)
        if grow.any():
            dt = np.minimum(np.maximum(t_s - last, 0.0), MAX_INTEGRAL_STEP_S)
            integral = self._integral + f * dt[:, None]
            n = norm_last(integral)
            over = n > cap
            integral = np.where(over[:, None],
                                integral * (cap / np.where(over, n, 1.0))[:, None],
                                integral)
            self._integral = np.where(grow[:, None], integral, self._integral)
        self._integral_t_s = np.where(live, t_s, self._integral_t_s)
        out: FloatArray = np.where(
            live[:, None], f + self._integral / np.where(on, p.integral_time_s, 1.0)[:, None], f)
        return out

    def _aim(self, t_s: float, u: FloatArray, tracked: np.ndarray) -> tuple[FloatArray, np.ndarray]:
        """HomingLaw._aim per episode: remember, wait while acquiring, then the mean of the
        tracked bearings followed by the remembered bearings of the lost landmarks."""
        new = tracked & ~self._have
        if new.any():
            base = count_last(self._have)[..., None]
            self._rank = np.where(new, base + np.cumsum(new, axis=-1) - 1, self._rank)
            self._have |= new
        self._remembered = np.where(tracked[..., None], u, self._remembered)
        self._first_tracked_s = np.where(np.isnan(self._first_tracked_s) & any_last(tracked),
                                         t_s, self._first_tracked_s)
        k = tracked.shape[-1]
        acquiring = (count_last(self._have) < k) & (
            np.isnan(self._first_tracked_s) | (t_s - self._first_tracked_s < ACQUIRE_S))
        lost = self._have & ~tracked
        if self.params.aim == "enclosing" and not lost.any():
            # HomingLaw._enclosing: no landmark lost, so the tracked rows are the remembered.
            axis, _, ok = enclosing_axis_batch(u, tracked)
            return axis, ok & ~acquiring
        if self.params.aim == "enclosing":
            enc, _, enc_ok = enclosing_axis_batch(u, tracked)
            mean, mean_ok = self._mean_aim(u, tracked, lost)
            some_lost = any_last(lost)
            axis = np.where(some_lost[..., None], mean, enc)
            return axis, np.where(some_lost, mean_ok, enc_ok) & ~acquiring
        axis, ok = self._mean_aim(u, tracked, lost)
        return axis, ok & ~acquiring

    def _mean_aim(self, u: FloatArray, tracked: np.ndarray, lost: np.ndarray
                  ) -> tuple[FloatArray, np.ndarray]:
        """The mean rule's axis (HomingLaw._aim): tracked rows, then the lost ones by rank."""
        k = tracked.shape[-1]
        if lost.any():
            # vstack([u, *lost]) in the scalar law: tracked rows, then lost rows by rank.
            order = np.argsort(np.where(lost, self._rank, k), axis=-1, kind="stable")
            rows = np.take_along_axis(np.where(lost[..., None], self._remembered, 0.0),
                                      order[..., None], axis=-2)
            stacked = np.concatenate([np.where(tracked[..., None], u, 0.0), rows], axis=-2)
            axis, ok = gimbal_axis_batch(stacked)
            ok &= any_last(tracked | lost)
        else:
            axis, ok = gimbal_axis_batch(u, tracked)
            ok &= any_last(tracked)
        return axis, ok


class BatchArrivalMonitor:
    """:class:`companion.core.arrival.ArrivalMonitor` for N episodes on a common control clock.

    Each episode's window is the run of control ticks since it last reset; the
    scalar monitor pops samples while the second is at least ``hold_s`` old, so a
    full window is the ticks from J to now, J the last tick at least ``hold_s``
    before now (common to the batch), and an episode is ready when its run began
    at J or before. The samples (v, the delta_ij, the reported velocity) are kept as
    running sums in the scalar monitor's fixed point
    (:data:`companion.core.arrival.FIXED_POINT_SCALE`), one per tick in a ring, so that
    a window's sum, and each of its halves', is the difference of two running sums:
    exact integers, the same as the scalar monitor's sums over its deque, at a cost
    that does not grow with the window. Then the same tests: converged (the window's
    mean v and delta_ij), still by the bearings (the two halves agree within
    :data:`companion.core.arrival.STILL_FACTOR` and ``STILL_DELTA_FACTOR`` times the
    thresholds), still now (the same on the window's last ticks, :data:`TAIL_PARTS`),
    still by the autopilot (the mean reported velocity) and at every tick (a running count of
    the ticks whose speed given was at or above ``max_speed``: none in the window).

    Parameters
    ----------
    hold_s
        The hold window (common to the batch).
    smoothing
        ``window`` or ``none``, as the scalar monitor.
    n, d, pairs
        Episodes, bearing dimension, landmark pairs.
    max_ticks
        The longest window in control ticks (a bound on hold_s / dt + 2).
    still_now
        The still-now clause (common to the batch, as the scalar thresholds' ``still_now``).
    every_tick
        Test the velocity given at every tick where no tick speed is given (common to the
        batch, as the scalar thresholds' ``every_tick``).
    """

    def __init__(self, hold_s: float, smoothing: str, n: int, d: int, pairs: int,
                 max_ticks: int, still_now: bool = False, every_tick: bool = True) -> None:
        if smoothing not in ("window", "none"):
            raise ValueError(f"smoothing must be 'window' or 'none', got {smoothing!r}")
        self.hold_s = hold_s
        self.smoothing = smoothing
        self.still_now = still_now
        self.every_tick = every_tick
        # Running sums up to tick i at i mod R; a window of up to max_ticks + 1 ticks
        # needs the sum before its first tick too. Time first: a tick's write is one row.
        # Integer sums wrap on overflow; their differences stay exact.
        self._ring = max_ticks + 2
        self._v = np.zeros((self._ring, n, d), dtype=np.int64)
        self._vel = np.zeros((self._ring, n, d), dtype=np.int64)
        self._d = np.zeros((self._ring, n, pairs), dtype=np.int64)
        self._fast = np.zeros((self._ring, n), dtype=np.int64)
        self._since = np.full(n, -1, dtype=np.int64)
        self._since_s = np.full(n, np.nan)
        self._times: list[float] = []
        self._j = -1

    def take(self, rows: np.ndarray) -> None:
        """Keep the episodes ``rows``."""
        self._v = self._v[:, rows]
        self._vel = self._vel[:, rows]
        self._d = self._d[:, rows]
        self._fast = self._fast[:, rows]
        self._since = self._since[rows]
        self._since_s = self._since_s[rows]

    def update(self, t_s: float, step: BatchStep, velocity_m_s: FloatArray,
               max_angle_rad: FloatArray, max_delta: FloatArray,
               max_speed_m_s: FloatArray, tick_speed_m_s: FloatArray | None = None
               ) -> np.ndarray:
        """Feed one control tick (every episode) with the reported velocities (N, d); (N,)
        bool: the test has held for ``hold_s``. ``tick_speed_m_s`` (N,): the speed the
        every-tick clause tests, as the scalar monitor's (None: |velocity| with
        ``every_tick``, nothing without).

        Call once per control tick, in time order; an episode whose result no longer
        matters (declared already) may go on being fed.
        """
        now = len(self._times)
        self._times.append(t_s)
        times = self._times
        while self._j + 1 <= now and t_s - times[self._j + 1] >= self.hold_s:
            self._j += 1
        valid = step.has_field & step.all_visible
        if self.smoothing == "none":
            valid &= step.arrival_condition & (norm_last(velocity_m_s) < max_speed_m_s)
        fresh = valid & (self._since < 0)
        self._since = np.where(valid, np.where(fresh, now, self._since), -1)
        self._since_s = np.where(valid, np.where(fresh, t_s, self._since_s), np.nan)
        if self.smoothing == "none":
            out: np.ndarray = valid & (t_s - self._since_s >= self.hold_s)
            return out
        ring = self._ring
        slot, before = now % ring, (now - 1) % ring  # tick -1's sum (slot R - 1) is 0
        fb = step.field
        live = valid[:, None]
        for buf, x in ((self._v, fb.v), (self._vel, velocity_m_s), (self._d, fb.deltas)):
            np.add(buf[before], to_fixed(np.where(live, x, 0.0)), out=buf[slot])
        # Every tick's speed: the running count of ticks at or above max_speed (the scalar
        # monitor's, from the same floats: tick_speed).
        if tick_speed_m_s is None:
            tick_speed_m_s = (tick_speed(velocity_m_s) if self.every_tick
                              else np.zeros(valid.shape))
        fast = valid & (tick_speed_m_s >= max_speed_m_s)
        np.add(self._fast[before], fast.astype(np.int64), out=self._fast[slot])
        j = self._j
        if j < 0 or now - j + 1 >= ring:
            if j >= 0:
                raise ValueError("the hold window is longer than max_ticks")
            return np.zeros(valid.shape, dtype=bool)
        ready: np.ndarray = valid & (self._since <= j)
        if not ready.any():
            return ready
        rows = np.flatnonzero(ready)
        length = now - j + 1
        half = length // 2
        lo, mid = (j - 1) % ring, (j + half - 1) % ring

        def window(buf: np.ndarray, start: int, end: int, count: int) -> FloatArray:
            return fixed_mean(buf[end, rows] - buf[start, rows], count)

        pairs = fb.valid[rows]
        angle_max = max_angle_rad[rows]
        delta_max = max_delta[rows]
        converged = ((_angle(window(self._v, lo, slot, length), fb.v_star[rows]) < angle_max)
                     & (_worst(window(self._d, lo, slot, length), pairs) < delta_max))
        still = norm_last(window(self._vel, lo, slot, length)) < max_speed_m_s[rows]
        still &= self._fast[slot, rows] == self._fast[lo, rows]
        if half >= 1:
            first_v = window(self._v, lo, mid, half)
            second_v = window(self._v, mid, slot, length - half)
            # The deltas' drift over the valid pairs, as the scalar monitor: exact integer
            # totals per half, then the same float operations.
            count = np.maximum(pairs.sum(axis=-1), 1)
            d_lo, d_mid, d_now = self._d[lo, rows], self._d[mid, rows], self._d[slot, rows]
            first_d = fixed_mean(np.where(pairs, d_mid - d_lo, 0).sum(axis=-1), half)
            second_d = fixed_mean(np.where(pairs, d_now - d_mid, 0).sum(axis=-1), length - half)
            moved = np.abs(first_d / count - second_d / count)
            still &= ((_angle(first_v, second_v) < STILL_FACTOR * angle_max)
                      & (moved < STILL_DELTA_FACTOR * delta_max))
            tail = length // TAIL_PARTS
            if self.still_now and tail >= 2:
                # Still now: the halves of the window's last `tail` ticks (the scalar
                # monitor's _still_at_the_end), the thresholds over TAIL_PARTS.
                t_half = tail // 2
                t_lo, t_mid = (now - tail) % ring, (now - tail + t_half) % ring
                d_lo, d_mid = self._d[t_lo, rows], self._d[t_mid, rows]
                first_d = fixed_mean(np.where(pairs, d_mid - d_lo, 0).sum(axis=-1), t_half)
                second_d = fixed_mean(np.where(pairs, d_now - d_mid, 0).sum(axis=-1),
                                      tail - t_half)
                moved = np.abs(first_d / count - second_d / count)
                angle = _angle(window(self._v, t_lo, t_mid, t_half),
                               window(self._v, t_mid, slot, tail - t_half))
                still &= ((angle < STILL_FACTOR * angle_max / TAIL_PARTS)
                          & (moved < STILL_DELTA_FACTOR * delta_max / TAIL_PARTS))
        result = np.zeros(valid.shape, dtype=bool)
        result[rows] = converged & still
        return result


def _angle(a: FloatArray, b: FloatArray) -> FloatArray:
    """companion.core.measurement.angle_between per row: atan2(|a x b|, a . b), exactly 0 and pi
    for parallel and opposite rows; pi where either vector is (about) zero."""
    na = norm_last(a)
    nb = norm_last(b)
    ok = (na > 1e-12) & (nb > 1e-12)
    if a.shape[-1] == 3:
        cross = norm_last(np.cross(a, b))
    else:
        cross = np.abs(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0])
    out: FloatArray = np.where(ok, np.arctan2(cross, dot_last(a, b)), np.pi)
    return out


def _worst(d: FloatArray, valid: np.ndarray) -> FloatArray:
    """max |d| over the valid pairs, per row."""
    return max_last(np.where(valid, np.abs(d), 0.0))
