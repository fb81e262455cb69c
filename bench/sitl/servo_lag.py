"""A hobby servo's lag for ``--mount servo``: the angle follows the commanded one late and slowly.

ArduCopter SITL's servo outputs have no dynamics: the bench reads a pulse and the renderer puts
the camera there at once. A real servo gimbal's servo gets the pulse, starts after a latency
(the pulse period, the servo's dead band and its controller: typically 20-50 ms) and turns at
most at its slew rate (typically 60-300 deg/s under a camera's load; a datasheet's "0.1 s / 60
deg" is 600 deg/s unloaded). :class:`ServoLag` is that model, per axis:

- the command of time t acts at t + ``delay_s`` (a pure delay);
- the angle moves toward the acting command at ``slew_deg_s`` at most, and stops on it
  (rate-limited, no overshoot: a well-damped servo's position loop, first order in the limit
  of a stiff loop).

So a step of A deg commanded at t0 is answered with angle(t) = the old angle until
t0 + delay, then a ramp at the slew rate, on the new angle from t0 + delay + A / slew. The
commands are piecewise constant (one per SERVO_OUTPUT_RAW, the last one holding), so the
response is computed exactly between them, whatever the times the renderer asks at.
``slew_deg_s = inf`` and ``delay_s = 0`` give the instant servo (the newest command).

ArduCopter's own report (GIMBAL_DEVICE_ATTITUDE_STATUS, the demanded angles) does not see the
lag: the renderer's camera follows this model, the detector reads the report, and the
difference is the error a vehicle with such a gimbal has.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass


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
        """True for SITL's own servos (no delay, infinite slew)."""
        return math.isinf(self.slew_deg_s) and self.delay_s == 0.0

    def describe(self) -> dict[str, float | None]:
        """For the summary: slew (deg/s, None when instant) and delay (ms)."""
        return {"slew_deg_s": None if math.isinf(self.slew_deg_s) else self.slew_deg_s,
                "delay_ms": round(1000.0 * self.delay_s, 3)}


class ServoLag:
    """The angles (rad) of a set of servos through :class:`ServoDynamics` (module docstring).

    :meth:`command` takes the commanded angles with their time (s, any one clock);
    :meth:`angles_at` advances the servos to a time on that clock and returns where they are.
    Not thread-safe (the caller holds its lock). Asking for a time before the last one asked
    returns the last position (the servos do not run backwards).
    """

    def __init__(self, dynamics: ServoDynamics) -> None:
        self.dynamics = dynamics
        self._rate_rad_s = math.radians(dynamics.slew_deg_s)
        self._pending: deque[tuple[float, tuple[float, ...]]] = deque()
        self._pos: list[float] | None = None
        self._target: tuple[float, ...] = ()
        self._t_s = -math.inf

    def command(self, t_s: float, angles_rad: tuple[float, ...]) -> None:
        """The angles commanded at ``t_s``. The first command puts the servos there at once
        (they were there before the bench looked)."""
        if self._pos is None:
            self._pos, self._target, self._t_s = list(angles_rad), tuple(angles_rad), t_s
            return
        if self._pending and self._pending[-1][1] == angles_rad:
            return  # the same command again changes nothing
        if not self._pending and angles_rad == self._target:
            return
        self._pending.append((t_s + self.dynamics.delay_s, tuple(angles_rad)))

    def angles_at(self, t_s: float) -> tuple[float, ...] | None:
        """The servos' angles (rad) at ``t_s``; None before any command."""
        if self._pos is None:
            return None
        while self._pending and self._pending[0][0] <= t_s:
            t_act, target = self._pending.popleft()
            self._move(t_act)
            self._target = target
        self._move(t_s)
        return tuple(self._pos)

    def _move(self, t_s: float) -> None:
        """Toward the acting target from the last time to ``t_s``, at the slew rate at most."""
        assert self._pos is not None
        if math.isinf(self._rate_rad_s):  # instant: on the acting target, whatever the time
            self._pos, self._t_s = list(self._target), max(self._t_s, t_s)
            return
        dt = t_s - self._t_s
        if dt <= 0.0:
            return
        self._t_s = t_s
        step = self._rate_rad_s * dt
        self._pos = [p + max(-step, min(step, g - p)) for p, g in zip(self._pos, self._target,
                                                                       strict=True)]
