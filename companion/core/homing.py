"""The homing law: tracked bearings + velocity -> field, acceleration, gimbal aim.

This is the one composition of the pure core that every loop runs: the real
companion (``companion.app``), the lockstep simulator (``sim.lockstep.engine``) and
the benchmarks. It never reads a position: its inputs are bearings (with
their landmark ids) and the velocity the autopilot reports, for the damping
term of section IV-D.

Landmarks out of view are left out: the field is evaluated on the tracked
subset with the matching rows of u* (so v* is the subset's mean home
bearing). The eps bound only grows on a subset (a minimum over fewer
pairs), so the mission's eps stays valid. With fewer than two tracked
landmarks of distinct home bearings there is no field: the step says so and
the supervisor stops the vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from companion.core.aim import Aim, enclosing_axis_batch
from companion.core.arrival import ArrivalThresholds
from companion.core.control import DoubleIntegratorGains, double_integrator_accel, gimbal_axis
from companion.core.field import (
    COINCIDENT_COS,
    FieldValue,
    Guard,
    RangeProxy,
    Terminal,
    navigation_field,
)
from companion.core.gain_schedule import scaled_gains
from companion.core.types import FloatArray, TrackedBearings


@dataclass(frozen=True, slots=True)
class IntegralParams:
    """Integral action on the field near home (mission ``control.integral_*``).

    The command becomes a = accel_gain (f + I / T_i) - damping v with I the time
    integral of f, taken only near home (|f| < ``zone``, every landmark tracked) and
    capped so that |accel_gain I / T_i| <= ``max_accel_m_s2`` (anti-windup). At rest the
    integral must stop changing, so f = 0: the vehicle settles at home whatever constant
    disturbance the damping and the autopilot add (a velocity-estimate bias b gives a
    force damping * b; a thrust or tilt error an offset). Without it the vehicle rests
    where accel_gain f = damping b (measured on ArduCopter SITL: 0.18 m out).

    Near home the field is f ~ -G e (G per metre, about 1/(sqrt(2) r) across the
    bearings, r the landmark range), so the loop is s^3 + damping s^2 + accel_gain G s +
    accel_gain G / T_i: stable for every G when T_i > 1 / damping (Routh), which the
    mission check enforces. ``time_s`` 0 turns it off.
    """

    time_s: float = 8.0
    max_accel_m_s2: float = 0.6
    zone: float = 0.15

    @property
    def enabled(self) -> bool:
        return self.time_s > 0.0


@dataclass(frozen=True, slots=True)
class HomingParams:
    """Everything the homing law needs from a mission."""

    landmark_ids: tuple[str, ...]
    home_bearings: FloatArray
    fov_rad: float
    eps: float
    terminal: Terminal = "linear"
    range_proxy: RangeProxy = "mean"
    guard_margin: float = 0.01
    tangential_gain: float = 3.0
    guard: Guard = "switch"
    """Below the guard margin: the push alone or the smaller of pull and push (mission
    ``field.guard``, :func:`companion.core.field.navigation_field`)."""
    gains: DoubleIntegratorGains = field(default_factory=DoubleIntegratorGains)
    arrival: ArrivalThresholds = field(default_factory=ArrivalThresholds)
    integral: IntegralParams = field(default_factory=IntegralParams)
    aim: Aim = "mean"
    """The gimbal rule (mission ``gimbal.aim``, :mod:`companion.core.aim`): the mean of the
    bearings (as shipped) or the centre of their smallest enclosing cone (while every
    landmark is tracked; the mean rule while one is lost, :meth:`HomingLaw._enclosing`)."""


@dataclass(frozen=True, slots=True)
class HomingStep:
    """One evaluation of the homing law.

    Attributes
    ----------
    field : FieldValue | None
        The field on the tracked subset; None when fewer than two usable landmarks.
    accel_ned_m_s2 : FloatArray | None
        The acceleration setpoint; None when there is no field (stop instead).
    gimbal_axis_ned : FloatArray | None
        Where the camera should point (mean bearing of the tracked landmarks).
    visible_ids : tuple[str, ...]
        The landmarks the field used.
    all_visible : bool
        Every mission landmark is tracked.
    arrival_condition : bool
        This instant passes the bearing-only arrival test (not yet held).
    fov_margin_deg : float | None
        phi_FOV minus the widest pairwise angle seen, degrees (None without a field).
    integral_accel_m_s2 : FloatArray | None
        The integral action's share of the command, accel_gain I / T_i (None when off).
    """

    field: FieldValue | None
    accel_ned_m_s2: FloatArray | None
    gimbal_axis_ned: FloatArray | None
    visible_ids: tuple[str, ...]
    all_visible: bool
    arrival_condition: bool
    fov_margin_deg: float | None
    integral_accel_m_s2: FloatArray | None = None


MAX_INTEGRAL_STEP_S = 0.2
"""A gap between steps longer than this counts as this long in the integral (a stalled loop
must not wind it up in one step)."""

ACQUIRE_S = 1.0
"""For this long after the first landmark is tracked, while some mission landmark has never been
tracked, the law leaves the gimbal where it is (``gimbal_axis_ned`` None)."""


class HomingLaw:
    """Bearings + velocity -> :class:`HomingStep` (pure; time comes in with the bearings).

    Its state is the gimbal's memory: the last tracked bearing of every mission
    landmark. The camera aims at the mean of the tracked bearings *and* the
    remembered bearings of landmarks not tracked now, so a landmark lost to an
    occlusion stays inside the cone and is found again; aiming at the tracked
    ones alone swings the cone away from the lost one (seen end to end: on the
    default world, landmark A occluded for 5 s never came back, and two
    landmarks do not fix the home).

    A landmark never tracked has nothing to remember, so at the start the
    camera is not re-aimed until every landmark has been tracked once, or for
    :data:`ACQUIRE_S` at most (a landmark hidden from the start must not hold the
    gimbal for ever). Without this, a landmark whose track confirms a frame
    later than the others (a dropout at 2 deg noise) was pushed out of the
    cone by the first aim at the other two and never seen again: the vehicle
    homed on two landmarks and never declared arrival (bench, default world).

    Parameters
    ----------
    params
        Mission-derived constants.
    """

    def __init__(self, params: HomingParams) -> None:
        self.params = params
        self._index = {lid: n for n, lid in enumerate(params.landmark_ids)}
        self._subsets: dict[tuple[str, ...], _Subset] = {}
        self._remembered: dict[str, FloatArray] = {}
        self._first_tracked_s: float | None = None
        self._integral = np.zeros(params.home_bearings.shape[1])
        self._integral_t_s: float | None = None
        self._last_aim: tuple[tuple[str, ...], FloatArray, float] | None = None

    def reset_integral(self) -> None:
        """Forget the integral action (the vehicle is not homing: stopped, held, handed over)."""
        self._integral = np.zeros_like(self._integral)
        self._integral_t_s = None

    def usable(self, tracked: TrackedBearings) -> tuple[list[int], list[int]]:
        """Rows of ``tracked`` and of u* for the tracked mission landmarks."""
        rows: list[int] = []
        home_rows: list[int] = []
        for r, lid in enumerate(tracked.landmark_ids):
            h = self._index.get(lid)
            if h is not None:
                rows.append(r)
                home_rows.append(h)
        return rows, home_rows

    def step(self, tracked: TrackedBearings, velocity_m_s: FloatArray, *,
             aim: bool = True, gain_scale: float = 1.0) -> HomingStep:
        """Evaluate the field and the control law on the tracked bearings.

        Parameters
        ----------
        tracked
            Unit bearings (NED) with ids, e.g. from the tracker at the control time.
        velocity_m_s
            Vehicle velocity reported by the autopilot, NED m/s.
        aim
            Compute the gimbal axis (``gimbal_axis_ned``). False leaves it None but still
            remembers the bearings the aim needs: a loop that commands the gimbal slower
            than it steps asks :meth:`aim_axis` when the gimbal is due (the enclosing aim
            costs more than the rest of the step at k = 16).
        gain_scale
            s of a gain schedule (:mod:`companion.core.gain_schedule`): this step flies
            :func:`~companion.core.gain_schedule.scaled_gains` of ``params.gains``; 1: as they are.
        """
        p = self.params
        g = p.gains if gain_scale == 1.0 else scaled_gains(p.gains, gain_scale)
        sub = self._subset(tracked)
        if not sub.rows:
            u = np.zeros((0, p.home_bearings.shape[1]))
        elif sub.all_rows:
            u = tracked.bearings_ned
        else:
            u = tracked.bearings_ned[sub.rows]
        ids = sub.ids
        self._remember(ids, u, tracked.stamp_s)
        self._last_aim = (ids, u, tracked.stamp_s)
        axis = self._axis(ids, u, tracked.stamp_s) if aim else None
        if len(sub.rows) < 2 or not sub.distinct:
            self.reset_integral()
            return HomingStep(None, None, axis, ids, False, False, None)
        fv = navigation_field(u, sub.u_star, p.eps, p.terminal, p.range_proxy, p.guard_margin,
                              tangential_gain=p.tangential_gain, guard=p.guard)
        all_visible = sub.all_visible
        command = fv.f
        integral_accel = None
        if p.integral.enabled:
            command = fv.f + self._integrate(fv.f, tracked.stamp_s, all_visible, gain_scale)
            integral_accel = g.accel_gain * (command - fv.f)
        accel = double_integrator_accel(command, velocity_m_s, g)
        speed = math.sqrt(float(velocity_m_s @ velocity_m_s))
        arrived = (
            all_visible
            and fv.angle_to_home_rad < p.arrival.max_angle_rad
            and fv.delta_abs_max < p.arrival.max_delta
            and speed < p.arrival.max_speed_m_s
        )
        margin = math.degrees(p.fov_rad - fv.max_pair_angle_rad)
        return HomingStep(fv, accel, axis, ids, all_visible, arrived, margin, integral_accel)

    def _integrate(self, f: FloatArray, t_s: float, all_visible: bool,
                   gain_scale: float) -> FloatArray:
        """Advance I by f dt inside the zone (frozen outside it); return I / T_i (IntegralParams);
        the cap on the step's gain, accel_gain times ``gain_scale`` (divided in the batched
        law's order, so the two engines round alike)."""
        ip = self.params.integral
        last = self._integral_t_s
        self._integral_t_s = t_s
        if last is not None and all_visible and math.sqrt(float(f @ f)) < ip.zone:
            dt = min(max(t_s - last, 0.0), MAX_INTEGRAL_STEP_S)
            integral = self._integral + f * dt
            cap = ip.max_accel_m_s2 * ip.time_s / self.params.gains.accel_gain / gain_scale
            norm = math.sqrt(float(integral @ integral))
            self._integral = integral * (cap / norm) if norm > cap else integral
        out: FloatArray = self._integral / ip.time_s
        return out


    def aim_axis(self) -> FloatArray | None:
        """The gimbal axis of the last :meth:`step` (what ``gimbal_axis_ned`` is with
        ``aim=True``); None before the first step."""
        if self._last_aim is None:
            return None
        return self._axis(*self._last_aim)

    def aim_bearings(self) -> FloatArray | None:
        """The bearings the gimbal's aim covers (NED unit, (k, 3)): the last step's tracked ones
        and the remembered ones of the landmarks lost since; None before the first step."""
        if self._last_aim is None or not self._remembered:
            return None
        return np.vstack(list(self._remembered.values()))

    def _remember(self, ids: tuple[str, ...], u: FloatArray, t_s: float) -> None:
        """The gimbal's memory: the last bearing of every landmark, the first tracking time."""
        for lid, b in zip(ids, u, strict=True):
            self._remembered[lid] = b
        if ids and self._first_tracked_s is None:
            self._first_tracked_s = t_s

    def _axis(self, ids: tuple[str, ...], u: FloatArray, t_s: float) -> FloatArray | None:
        """Gimbal axis: mean of the tracked bearings and the remembered ones of the others;
        None (leave the gimbal) while acquiring, see the class docstring."""
        if (len(self._remembered) < len(self.params.landmark_ids)
                and (self._first_tracked_s is None or t_s - self._first_tracked_s < ACQUIRE_S)):
            return None
        if len(self._remembered) == len(ids):
            return self._enclosing() if self.params.aim == "enclosing" else gimbal_axis(u)
        lost = [b for lid, b in self._remembered.items() if lid not in ids]
        return gimbal_axis(np.vstack([u, *lost]) if len(u) else np.vstack(lost))

    def _enclosing(self) -> FloatArray | None:
        """``aim: enclosing`` while every landmark ever tracked is tracked: the centre of the
        smallest cone holding them, on the batched law's layout (mission order and a mask,
        :func:`companion.core.aim.enclosing_axis_batch`), so both engines aim alike. While a
        landmark is lost the mean rule with its memory (class docstring) aims instead:
        measured on the harsh bench, the enclosing centre holds a lost landmark's stale
        bearing on the cone's rim, and three vehicles that the mean rule brought back to
        the lost landmark lost it for good (docs/safety.md)."""
        k = len(self.params.landmark_ids)
        d = self.params.home_bearings.shape[1]
        rows = np.zeros((k, d))
        mask = np.zeros(k, dtype=bool)
        for lid, b in self._remembered.items():
            n = self._index[lid]
            rows[n] = b
            mask[n] = True
        axis, _, ok = enclosing_axis_batch(rows, mask)
        return axis if bool(ok) else None

    def _subset(self, tracked: TrackedBearings) -> _Subset:
        """The usable rows of ``tracked`` and their u*, cached per tuple of tracked ids."""
        key = tracked.landmark_ids
        sub = self._subsets.get(key)
        if sub is None:
            rows, home_rows = self.usable(tracked)
            u_star = self.params.home_bearings[home_rows]
            u_star.setflags(write=False)
            sub = _Subset(
                rows=rows,
                ids=tuple(key[r] for r in rows),
                u_star=u_star,
                distinct=_has_distinct_pair(u_star),
                all_rows=rows == list(range(len(key))),
                all_visible=len(rows) == len(self.params.landmark_ids),
            )
            if len(self._subsets) >= _SUBSET_CACHE_SIZE:
                self._subsets.clear()
            self._subsets[key] = sub
        return sub


_SUBSET_CACHE_SIZE = 256


@dataclass(frozen=True, slots=True)
class _Subset:
    """The tracked landmarks the field uses, for one tuple of tracked ids."""

    rows: list[int]
    ids: tuple[str, ...]
    u_star: FloatArray
    distinct: bool
    all_rows: bool
    all_visible: bool


def _has_distinct_pair(u_star: FloatArray) -> bool:
    if u_star.shape[0] < 2:
        return False
    cos = u_star @ u_star.T
    return bool(np.any(cos[np.triu_indices(u_star.shape[0], 1)] < COINCIDENT_COS))
