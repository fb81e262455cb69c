"""Bearing frame stamps against the companion's clocks: stale, future and wall-clock steps.

The bearings' ``stamp`` is the capture time in UNIX seconds (the camera pipeline's wall
clock); the companion's timeouts run on its monotonic clock. Two things break the link
between them, and this module notices both (pure: both clocks' readings are passed in):

- a stall: the process stopped (SIGSTOP, a swap storm) while the camera went on; on resume
  the transport hands over the backlog, frames seconds old that arrive *now*. Judged by
  arrival alone they look fresh. A frame whose stamp is more than ``max_age_s``
  (``timeouts.bearings_s``) behind the wall clock is *stale*: it must not count as a fresh
  bearing.
- a step of the wall clock (NTP, a GPS time fix): wall - monotonic changes at once. Stamps
  taken before the step are then far in the past (step forward) or in the future (step
  back); a tracker that orders frames by stamp would ignore every new frame after a step
  back until the wall clock caught up, and extrapolate its old tracks backwards meanwhile.
  A change of wall - monotonic by more than :data:`CLOCK_STEP_S` between two readings is a
  step: the caller forgets the tracks (their stamps are in the old time base). A frame more
  than :data:`MAX_LEAD_S` ahead of the wall clock is *future* and refused (a capture time
  cannot be after its arrival).

NTP slews at most 500 ppm (0.5 ms per second): far below :data:`CLOCK_STEP_S` between two
control ticks, and between two readings around a stall of seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

CLOCK_STEP_S = 0.1
"""A change of wall - monotonic larger than this between two readings is a clock step, s."""

MAX_LEAD_S = 0.1
"""Most a capture stamp may be ahead of the companion's wall clock (clock sync error), s."""

Verdict = Literal["ok", "stale", "future"]


@dataclass(slots=True)
class StampCheck:
    """Judges capture stamps (UNIX s) and watches wall - monotonic for steps.

    Parameters
    ----------
    max_age_s
        Oldest accepted stamp behind the wall clock, s (mission ``timeouts.bearings_s``).
    max_lead_s
        Furthest accepted stamp ahead of the wall clock, s.
    step_s
        Smallest change of wall - monotonic counted as a clock step, s.
    """

    max_age_s: float
    max_lead_s: float = MAX_LEAD_S
    step_s: float = CLOCK_STEP_S
    stale: int = 0
    future: int = 0
    steps: int = 0
    _offset_s: float = math.nan

    def clock_step(self, mono_s: float, wall_s: float) -> float:
        """The step of the wall clock since the last reading, s (0.0 when none), and count it.

        ``mono_s`` and ``wall_s`` are readings of the monotonic and the UNIX clock taken
        together.
        """
        offset = wall_s - mono_s
        previous, self._offset_s = self._offset_s, offset
        step = offset - previous
        if math.isnan(step) or abs(step) <= self.step_s:
            return 0.0
        self.steps += 1
        return step

    def verdict(self, stamp_s: float, wall_s: float) -> Verdict:
        """``ok``, ``stale`` (older than ``max_age_s``) or ``future`` (ahead by more than
        ``max_lead_s``, or not a finite number), counted."""
        age = wall_s - stamp_s
        if not math.isfinite(age) or age < -self.max_lead_s:
            self.future += 1
            return "future"
        if age > self.max_age_s:
            self.stale += 1
            return "stale"
        return "ok"
