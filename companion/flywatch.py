"""What ``homing fly`` tells the people watching it (pure; time passed in).

- :class:`LandmarkWatch`: the landmark ids the camera reports against the mission's. An id
  the mission does not know, and a mission id not seen for ``timeouts.landmark_missing_s``
  while others are, each raise one :class:`LandmarkEvent` per id and state (``unknown``,
  ``missing``, then ``back`` when a missing one is seen again): the app turns each into a
  warning line, a STATUSTEXT, a flight-log event and the status' ``landmarks`` field. A
  mission whose ids do not match the camera's markers (A, B, D against A, B, C) is the first
  mistake a user makes, and ``homing check`` cannot see it: only the camera knows its ids.
- :class:`Narrator`: while waiting, every :data:`WAIT_REPORT_S`, what for (the heartbeat on
  which URL, bearings on which key from which endpoints, the mode the pilot must select);
  in flight, a one-line status every :data:`STATUS_LINE_S`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

WAIT_REPORT_S = 5.0
"""How often a waiting ``homing fly`` says what it waits for, s."""

STATUS_LINE_S = 2.0
"""How often a flying ``homing fly`` prints its status line, s."""


@dataclass(frozen=True, slots=True)
class LandmarkEvent:
    """``kind`` of landmark ``landmark_id``: unknown (not in the mission), missing (a mission
    id not seen for ``silent_s`` while others are), back (a missing one seen again)."""

    kind: Literal["unknown", "missing", "back"]
    landmark_id: str
    silent_s: float = 0.0

    def text(self) -> str:
        """The warning line."""
        if self.kind == "unknown":
            return (f"the camera reports landmark {self.landmark_id!r}, which the mission does "
                    "not list: ignored (check the camera's marker ids against the mission's "
                    "landmarks)")
        if self.kind == "missing":
            return (f"mission landmark {self.landmark_id!r} not seen for {self.silent_s:.1f} s "
                    "while others are (hidden, out of view, or not among the camera's markers)")
        return f"mission landmark {self.landmark_id!r} seen again"

    def statustext(self) -> str:
        """The pilot's STATUSTEXT (at most 50 characters; ids are short)."""
        word = {"unknown": "unknown id", "missing": "missing", "back": "back"}[self.kind]
        return f"homing: landmark {self.landmark_id} {word}"[:50]


class LandmarkWatch:
    """Landmark ids seen against the mission's (see the module docstring).

    Parameters
    ----------
    mission_ids
        The mission's landmark ids.
    missing_after_s
        A mission id unseen this long while another is seen is reported missing, s.
    """

    def __init__(self, mission_ids: Iterable[str], missing_after_s: float) -> None:
        self.mission_ids = tuple(mission_ids)
        self.missing_after_s = missing_after_s
        self._last_seen: dict[str, float] = {}
        self._first_seen_s: float | None = None
        self.unknown: set[str] = set()
        self.missing: set[str] = set()
        self._pending: list[LandmarkEvent] = []
        self._oldest_since_s = -math.inf
        """The oldest "since" (last seen, or the first sighting) of the ids not missing at the
        last full :meth:`check` (+inf if all are): until ``limit`` after it none can go missing."""

    def observe(self, ids: Iterable[str], now_s: float) -> None:
        """One camera frame's landmark ids, at ``now_s`` (the loop clock, s)."""
        known = set(self.mission_ids)
        # An id seen now has "since" now: the oldest can only be later, unless the clock went
        # back (a caller's clock) or an id comes back from missing; stay conservative.
        self._oldest_since_s = min(self._oldest_since_s, now_s)
        for lid in ids:
            if lid in known:
                self._last_seen[lid] = now_s
                if self._first_seen_s is None:
                    self._first_seen_s = now_s
                if lid in self.missing:
                    self.missing.discard(lid)
                    self._pending.append(LandmarkEvent("back", lid))
            elif lid not in self.unknown:
                self.unknown.add(lid)
                self._pending.append(LandmarkEvent("unknown", lid))

    def check(self, now_s: float) -> list[LandmarkEvent]:
        """The events since the last call (each id and state once)."""
        events, self._pending = self._pending, []
        if self._first_seen_s is None:
            return events
        limit = self.missing_after_s
        if now_s - self._oldest_since_s <= limit:
            # No id can be silent for longer than the limit yet: the oldest "since" of the
            # last full check only grows (observe() moves an id's forward; an id back from
            # missing is seen now), and a difference with a later time is no larger.
            return events
        others_seen = [lid for lid, t in self._last_seen.items() if now_s - t <= limit]
        oldest = math.inf
        for lid in self.mission_ids:
            if lid in self.missing:
                continue
            since = max(self._last_seen.get(lid, -math.inf), self._first_seen_s)
            silent = now_s - since
            if silent > limit and any(o != lid for o in others_seen):
                self.missing.add(lid)
                events.append(LandmarkEvent("missing", lid, silent))
            else:
                oldest = min(oldest, since)
        self._oldest_since_s = oldest
        return events

    def status(self) -> dict[str, list[str]]:
        """The status message's ``landmarks`` field: ids unknown to the mission, mission ids
        missing."""
        return {"unknown": sorted(self.unknown), "missing": sorted(self.missing)}


@dataclass(frozen=True, slots=True)
class Situation:
    """What the narrator reads at one tick (the app fills it)."""

    now_s: float
    state: str
    mavlink_url: str
    heartbeat: bool
    mode: str | None
    armed: bool
    control_mode: str
    bearings_key: str
    zenoh_endpoints: str
    bearings_age_s: float
    visible: tuple[str, ...]
    landmarks: int
    angle_to_home_deg: float | None
    speed_m_s: float
    accel_m_s2: float
    setpoints: int


class Narrator:
    """The waiting messages and the in-flight status line (see the module docstring)."""

    def __init__(self, start_s: float) -> None:
        self._start_s = start_s
        self._next_wait_s = start_s + WAIT_REPORT_S
        self._next_line_s = -math.inf

    def due(self, now_s: float, state: str) -> bool:
        """Whether :meth:`line` may say something now (the app builds the
        :class:`Situation` only then: not on every control tick)."""
        waiting = state in ("WAIT_LINK", "WAIT_MODE")
        return now_s >= (self._next_wait_s if waiting else self._next_line_s)

    def line(self, s: Situation) -> str | None:
        """The line to print now, or None."""
        waiting = s.state in ("WAIT_LINK", "WAIT_MODE")
        if waiting:
            self._next_line_s = -math.inf
            if s.now_s < self._next_wait_s:
                return None
            self._next_wait_s = s.now_s + WAIT_REPORT_S
            return self._waiting(s)
        self._next_wait_s = s.now_s + WAIT_REPORT_S
        if s.state in ("DONE", "ABORT") or s.now_s < self._next_line_s:
            return None
        self._next_line_s = s.now_s + STATUS_LINE_S
        angle = "-" if s.angle_to_home_deg is None else f"{s.angle_to_home_deg:.1f} deg"
        line = (f"{s.state}: {len(s.visible)}/{s.landmarks} landmarks"
                f"{' (' + ' '.join(s.visible) + ')' if s.visible else ''}, to home {angle}, "
                f"speed {s.speed_m_s:.2f} m/s, accel {s.accel_m_s2:.2f} m/s^2, "
                f"{s.setpoints} setpoints")
        bearings = self._bearings(s)
        return f"{line}; waiting for {bearings}" if bearings else line

    @staticmethod
    def _bearings(s: Situation) -> str | None:
        """``bearings on KEY from ENDPOINTS (none yet)`` when they are stale, else None."""
        if math.isfinite(s.bearings_age_s) and s.bearings_age_s <= 1.0:
            return None
        when = ("none yet" if not math.isfinite(s.bearings_age_s)
                else f"last {s.bearings_age_s:.0f} s ago")
        return f"bearings on {s.bearings_key} from {s.zenoh_endpoints} ({when})"

    def _waiting(self, s: Situation) -> str:
        waited = s.now_s - self._start_s
        parts = []
        if not s.heartbeat:
            parts.append(f"the autopilot's heartbeat on {s.mavlink_url}")
        bearings = self._bearings(s)
        if bearings:
            parts.append(bearings)
        if s.heartbeat and (s.mode != s.control_mode or not s.armed):
            now = f"{s.mode or 'unknown mode'}, {'armed' if s.armed else 'disarmed'}"
            parts.append(f"the pilot to arm and select {s.control_mode} (now {now})")
        what = "; ".join(parts) if parts else "the first control step"
        return f"waiting {waited:.0f} s for {what}"
