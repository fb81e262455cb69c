"""A servo gimbal without feedback: where its servos are, from the angles demanded of them.

ArduPilot's servo mount (MNT1_TYPE 1) reports in GIMBAL_DEVICE_ATTITUDE_STATUS the angles it
DEMANDS of its servos, not the ones they have ("no feedback from gimbal"). A hobby servo gets
its pulse, starts after a latency (the pulse period, its dead band and its controller:
typically 20-50 ms) and turns at most at its slew rate (typically 60-300 deg/s under a camera's
load; a datasheet's "0.1 s / 60 deg" is 600 deg/s unloaded). While it catches up the camera is
not where the report says. :class:`ServoLag` predicts where it is, per axis:

- the demand of time t acts at t + ``delay_s`` (a pure delay);
- the angle moves toward the acting demand at ``slew_deg_s`` at most, and stops on it
  (rate-limited, no overshoot: a well-damped servo's position loop in the limit of a stiff
  loop).

So a step of A deg demanded at t0 is answered with angle(t) = the old angle until t0 + delay,
then a ramp at the slew rate, on the new angle from t0 + delay + A / slew. The demands are
piecewise constant (one per report, the last one holding), so the response is computed
exactly between them, whatever the times it is asked at. ``slew_deg_s = inf`` and
``delay_s = 0`` give the instant servo (the newest demand).

``homing detect`` uses it with ``attitude.servo_slew_deg_s`` / ``attitude.servo_delay_ms``
(:mod:`companion.detect.attitude`); the bench's simulated servos (``bench/sitl``) are the same
model, so the detector's model and the bench's servo agree when configured alike.

The report is a quaternion (``from_euler(roll, pitch, yaw)`` of the three servo angles: pan on
the airframe, tilt on the pan, roll on the tilt); :func:`servo_angles` takes it back to the
three angles, ZYX with the tilt within +-90 deg (ArduPilot's pitch range). Looking straight
down (tilt -90 deg) pan and roll turn the camera about the same axis and the quaternion says
only their sum: there the roll is kept at the previous report's and the pan takes the rest,
which gives the camera the demanded attitude once the servos arrive.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from companion.core.types import FloatArray

LOCK_COS = 1e-3
"""|cos(tilt)| under this is the gimbal lock of :func:`servo_angles` (tilt within 0.057 deg
of +-90): roll and pan are then not separable (a float32 quaternion's 1e-7 error would turn
their split by 1e-4 rad or more)."""
REWIND_S = 1.0
"""How far before the newest time asked :meth:`ServoLag.angles_at` stays exact (s)."""


@dataclass(frozen=True)
class ServoDynamics:
    """The servos' slew rate (deg/s, > 0; inf: instant) and latency (s, >= 0), all axes alike."""

    slew_deg_s: float = math.inf
    delay_s: float = 0.0

    def __post_init__(self) -> None:
        if not self.slew_deg_s > 0.0 or not (math.isfinite(self.delay_s) and self.delay_s >= 0.0):
            raise ValueError(f"servo slew must be > 0 deg/s and delay >= 0 s, got "
                             f"{self.slew_deg_s} deg/s and {self.delay_s} s")

    @property
    def instant(self) -> bool:
        """True for servos that are where their demand says at once (no delay, infinite slew)."""
        return math.isinf(self.slew_deg_s) and self.delay_s == 0.0

    def describe(self) -> dict[str, float | None]:
        """For summaries: slew (deg/s, None when instant) and delay (ms)."""
        return {"slew_deg_s": None if math.isinf(self.slew_deg_s) else self.slew_deg_s,
                "delay_ms": round(1000.0 * self.delay_s, 3)}


def _move(pos: list[float], target: tuple[float, ...], dt_s: float, rate_rad_s: float
          ) -> list[float]:
    """``pos`` after ``dt_s`` toward ``target`` at ``rate_rad_s`` at most per axis (rad)."""
    if math.isinf(rate_rad_s):
        return list(target)
    if dt_s <= 0.0:
        return pos
    step = rate_rad_s * dt_s
    return [p + max(-step, min(step, g - p)) for p, g in zip(pos, target, strict=True)]


class ServoLag:
    """The angles (rad) of a set of servos through :class:`ServoDynamics` (module docstring).

    :meth:`command` takes the demanded angles with their time (s, any one clock, in order);
    :meth:`angles_at` returns where the servos are at a time on that clock: exact for any time
    from ``rewind_s`` before the newest one asked on (a frame captured before the newest
    report); earlier than that, the oldest state kept. Not thread-safe (the caller holds its
    lock).
    """

    def __init__(self, dynamics: ServoDynamics, rewind_s: float = REWIND_S) -> None:
        self.dynamics = dynamics
        self.rewind_s = rewind_s
        self._rate_rad_s = math.radians(dynamics.slew_deg_s)
        self._pending: deque[tuple[float, tuple[float, ...]]] = deque()
        """Demands not yet folded into the base state: (time they act, angles)."""
        self._pos: list[float] | None = None
        self._target: tuple[float, ...] = ()
        self._t_s = -math.inf
        """The base state: the servos at ``_pos`` at ``_t_s``, moving toward ``_target``."""

    def command(self, t_s: float, angles_rad: tuple[float, ...]) -> None:
        """The angles demanded at ``t_s``. The first demand puts the servos there at once
        (they were there before anyone looked)."""
        angles = tuple(angles_rad)
        if self._pos is None:
            self._pos, self._target, self._t_s = list(angles), angles, t_s
            return
        last = self._pending[-1][1] if self._pending else self._target
        if angles == last:
            return  # the same demand again changes nothing
        t_act = t_s + self.dynamics.delay_s
        if self._pending:
            t_act = max(t_act, self._pending[-1][0])  # a demand acts after the ones before it
        self._pending.append((t_act, angles))
        self._advance(t_s - self.rewind_s - self.dynamics.delay_s)  # bound the queue

    def angles_at(self, t_s: float) -> tuple[float, ...] | None:
        """The servos' angles (rad) at ``t_s``; None before any demand."""
        if self._pos is None:
            return None
        if t_s <= self._t_s:
            return tuple(self._pos)
        pos, target, t = list(self._pos), self._target, self._t_s
        for t_act, demand in self._pending:
            if t_act > t_s:
                break
            pos, target, t = _move(pos, target, t_act - t, self._rate_rad_s), demand, t_act
        out = tuple(_move(pos, target, t_s - t, self._rate_rad_s))
        self._advance(t_s - self.rewind_s)
        return out

    def _advance(self, t_s: float) -> None:
        """Fold the demands acting up to ``t_s`` into the base state, moved on to ``t_s``."""
        assert self._pos is not None
        if t_s <= self._t_s:
            return
        while self._pending and self._pending[0][0] <= t_s:
            t_act, demand = self._pending.popleft()
            self._pos = _move(self._pos, self._target, t_act - self._t_s, self._rate_rad_s)
            self._target, self._t_s = demand, t_act
        self._pos = _move(self._pos, self._target, t_s - self._t_s, self._rate_rad_s)
        self._t_s = t_s


def servo_angles(q: FloatArray, previous_roll_rad: float = 0.0) -> tuple[float, float, float]:
    """(roll, tilt, pan) in rad of a body-frame mount quaternion [w, x, y, z] (the servo angles
    ArduPilot's servo mount reports as ``from_euler(roll, tilt, pan)``): ZYX Euler angles, tilt
    in [-90, 90] deg, roll and pan in (-180, 180]. In the gimbal lock (module docstring) the
    roll is ``previous_roll_rad`` and the pan is the rest of the turn about the optical axis."""
    w, x, y, z = (float(c) for c in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    sin_t = 2.0 * (w * y - z * x)
    a, b = 2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)  # cos(tilt) (sin, cos)(roll)
    cos_t = math.hypot(a, b)
    tilt = math.atan2(sin_t, cos_t)
    if cos_t >= LOCK_COS:
        roll = math.atan2(a, b)
        pan = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return roll, tilt, pan
    roll = previous_roll_rad
    if tilt < 0.0:  # straight down: the quaternion holds roll + pan
        turn = 2.0 * math.atan2(x + z, w - y)
        pan = turn - roll
    else:  # straight up: pan - roll
        turn = 2.0 * math.atan2(z - x, w + y)
        pan = turn + roll
    return roll, tilt, math.remainder(pan, 2.0 * math.pi)
