"""When the control loop's next periodic step is due (:class:`TickGrid`, used by
:meth:`companion.app.Companion.run`); pure: the caller reads the monotonic clock.

The loop waits for a camera frame with the time to the next deadline as the timeout: a frame
is stepped at once, and with no frame a step runs at the deadline. The deadlines lie on a
grid of the control period ``T`` (monotonic seconds):

- a periodic step's successor is due one period after its *deadline*, whatever the wake-up
  and the step took: a late step does not push the later ones back, the grid catches up;
- a frame step that starts before the deadline starts a new grid at its own start (its
  successor is due ``T`` after it, so while the loop keeps up no setpoint follows the last
  by more than a period, and no predicted step runs just after a measured one);
- a frame step that starts after the deadline has passed (the wake-up came late and found a
  frame) takes that deadline's place on the grid;
- a step that starts a period or more after its deadline (a stall) stands for the last grid
  point before its start, and when a step ends after the next deadline, that deadline's
  step runs at once; the grid points that passed entirely are skipped
  (:attr:`TickGrid.skipped`): one late step, never a burst of them.

Before this grid (up to the fifth session of 2026-12-24) the next deadline was the end of
the step plus ``T``: every step's duration and every wake-up's lateness pushed all later
steps back, and the predicted step between two 30 Hz frames was lost whenever the frame
step's wake-up, its wall time and the next wake-up took more than 13.3 ms together (33.3 ms
between frames less the 20 ms period). On the 2-core test machine, interleaved: 58 setpoints
a second instead of 60 at load 8-13, and 42 instead of 59 with the companion at nice -5
beside six spinning processes (docs/benchmarks.md, "The control loop's rate under load").
"""

from __future__ import annotations

import math


class TickGrid:
    """The deadlines of the periodic steps (see the module docstring).

    Parameters
    ----------
    period_s
        The control period ``T``, s (``1 / control.rate_hz``).
    start_s
        The first deadline, monotonic s (the loop's start: a step at once).
    """

    __slots__ = ("_n", "_origin_s", "period_s", "skipped")

    def __init__(self, period_s: float, start_s: float) -> None:
        if not period_s > 0.0:
            raise ValueError(f"period_s must be > 0, got {period_s}")
        self.period_s = period_s
        self._origin_s = start_s
        self._n = 0  # deadline = origin + n * period: no sum of periods drifts
        self.skipped = 0
        """Grid points that passed entirely during a step (their steps never ran)."""

    @property
    def deadline_s(self) -> float:
        """The next periodic step's deadline, monotonic s."""
        return self._origin_s + self._n * self.period_s

    def timeout_s(self, now_s: float) -> float:
        """How long to wait for a frame from ``now_s``, s (0 when the deadline has passed)."""
        return max(0.0, self.deadline_s - now_s)

    def stepped(self, started_s: float, ended_s: float) -> None:
        """After a step that started (the wait returned) at ``started_s`` and ended at
        ``ended_s``, monotonic s: move the deadline to the step's successor."""
        if started_s < self.deadline_s:  # a frame before the deadline: a new grid from it
            self._origin_s, self._n = started_s, 1
        else:  # the deadline's step (periodic, or a frame found late): it stands for the
            # last grid point before its start (after a stall, those before it passed whole)
            behind = math.floor((started_s - self.deadline_s) / self.period_s)
            self._n += behind + 1
            self.skipped += behind
        late = ended_s - self.deadline_s
        if late > 0.0:  # the successor's deadline passed during the step: it runs at once
            missed = math.floor(late / self.period_s)
            self._n += missed
            self.skipped += missed

    def restart(self, now_s: float) -> None:
        """A step at once and a new grid from ``now_s`` (``--repeat``'s re-arm)."""
        self._origin_s, self._n = now_s, 0
