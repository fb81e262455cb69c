"""The flight state machine, as a transition table (pure; time passed in).

States::

    WAIT_LINK  no autopilot heartbeat (yet, or lost): send nothing
    WAIT_MODE  autopilot there, not armed in GUIDED / OFFBOARD: send nothing
               (PX4: stream stop setpoints, so the pilot can switch to OFFBOARD)
    HOMING     acceleration setpoints from the field
    HOLD       no fresh bearings, < 2 usable landmarks, or no velocity report:
               zero-velocity setpoints
    ARRIVED    arrival declared: zero-velocity setpoints until still (or 2 s),
               then the mission's ``arrival.then``
    STOPPING   SIGINT / SIGTERM: zero-velocity setpoints until still or 2 s
    DONE       finished: nothing more is sent; the app exits 0
    ABORT      the vehicle was disarmed under us: nothing is sent; exit 1

Every tick the app builds :class:`Inputs` and calls :meth:`Supervisor.step`;
the first rule in :data:`RULES` whose source states include the current
state and whose predicate holds fires (one transition per tick). The
:class:`Decision` says what to send: acceleration (``ACCEL``), the
zero-velocity stop of docs/interfaces.md (``STOP``: an autopilot holds the
last acceleration until its timeout, so braking by acceleration alone
overshoots), or nothing (``SILENT``); a hand-over intent (hold, land) once; a
STATUSTEXT for the pilot on every change ("homing: HOLD, bearings lost").

The companion never switches the mode back to GUIDED / OFFBOARD: the pilot
owns the mode; leaving it stops commanding within one control period.

Repeat (``homing fly --repeat``): :meth:`Supervisor.rearm` takes a DONE
supervisor back to WAIT_MODE, waiting for a take-back: the homing starts again
only once the autopilot has been seen out of GUIDED / OFFBOARD (the hand-over's
Hold or Land, a pilot's mode, a reboot) and then back in it, so a hand-over the
autopilot did not take does not start a second homing at once.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Literal


class State(Enum):
    WAIT_LINK = "WAIT_LINK"
    WAIT_MODE = "WAIT_MODE"
    HOMING = "HOMING"
    HOLD = "HOLD"
    ARRIVED = "ARRIVED"
    STOPPING = "STOPPING"
    DONE = "DONE"
    ABORT = "ABORT"


class Action(Enum):
    ACCEL = "accel"
    STOP = "stop"
    SILENT = "silent"


Handover = Literal["hold", "land"]
"""What the autopilot is asked to do after arrival (mission ``arrival.then``, but ``none``).
The supervisor asks for an intent; the MAVLink link names the mode per autopilot
(``companion.protocol.mavlink_events.INTENT_MODES``)."""

STOP_MAX_S = 2.0
"""Longest a stop (arrival or signal) sends zero-velocity setpoints before moving on."""

STILL_SPEED_M_S = 0.1
"""Speed under which the vehicle counts as still."""


@dataclass(frozen=True, slots=True)
class Inputs:
    """What the supervisor knows at one tick.

    Attributes
    ----------
    t_s : float
        The loop clock, s.
    link_ok : bool
        An autopilot heartbeat within ``timeouts.autopilot_s``.
    mode_ok : bool
        The autopilot is in GUIDED (ArduPilot) or OFFBOARD (PX4).
    armed : bool
        The autopilot reports armed.
    bearings_fresh : bool
        A bearing frame arrived within ``timeouts.bearings_s``.
    field_ok : bool
        At least two tracked landmarks with distinct home bearings (a field).
    velocity_ok : bool
        A fresh velocity report (the damping term needs it).
    arrived : bool
        The bearing-only arrival test has held for ``arrival.hold_s``.
    still : bool
        Reported speed below :data:`STILL_SPEED_M_S`.
    stop_requested : bool
        SIGINT or SIGTERM was received.
    """

    t_s: float
    link_ok: bool = False
    mode_ok: bool = False
    armed: bool = False
    bearings_fresh: bool = False
    field_ok: bool = False
    velocity_ok: bool = True
    arrived: bool = False
    still: bool = False
    stop_requested: bool = False


@dataclass(frozen=True, slots=True)
class Decision:
    """What to do this tick."""

    state: State
    action: Action
    changed: bool = False
    reason: str = ""
    handover: Handover | None = None
    finished: bool = False

    @property
    def statustext(self) -> str | None:
        """The pilot's line for a state change (<= 50 chars, the STATUSTEXT limit)."""
        if not self.changed:
            return None
        text = f"homing: {self.state.value}" + (f", {self.reason}" if self.reason else "")
        return text[:50]


Predicate = Callable[["Supervisor", Inputs], bool]


@dataclass(frozen=True, slots=True)
class Rule:
    """From any of ``sources``, when ``when`` holds, go to ``target`` (with ``reason``)."""

    sources: frozenset[State]
    when: Predicate
    target: State
    reason: str


ACTIVE = frozenset({State.WAIT_MODE, State.HOMING, State.HOLD})
FLYING = frozenset({State.HOMING, State.HOLD})
LIVE = frozenset(State) - {State.DONE, State.ABORT, State.STOPPING}


def _elapsed(sup: Supervisor, i: Inputs) -> float:
    return i.t_s - sup.entered_s


RULES: tuple[Rule, ...] = (
    Rule(LIVE - {State.WAIT_LINK}, lambda s, i: i.stop_requested and i.link_ok, State.STOPPING,
         "stop requested"),
    Rule(LIVE | {State.STOPPING}, lambda s, i: i.stop_requested and not i.link_ok, State.DONE,
         "stop requested, no link"),
    Rule(frozenset({State.WAIT_LINK}), lambda s, i: i.stop_requested, State.DONE,
         "stop requested"),
    Rule(frozenset({State.STOPPING}), lambda s, i: i.still or _elapsed(s, i) >= STOP_MAX_S,
         State.DONE, "stopped"),
    Rule(ACTIVE | {State.ARRIVED}, lambda s, i: not i.link_ok, State.WAIT_LINK,
         "autopilot lost"),
    Rule(FLYING | {State.ARRIVED}, lambda s, i: i.mode_ok and not i.armed, State.ABORT,
         "disarmed"),
    Rule(FLYING, lambda s, i: not i.mode_ok, State.WAIT_MODE, "pilot left the mode"),
    Rule(frozenset({State.WAIT_LINK}), lambda s, i: i.link_ok, State.WAIT_MODE, "autopilot seen"),
    Rule(frozenset({State.WAIT_MODE}), lambda s, i: i.mode_ok and i.armed and i.bearings_fresh
         and i.field_ok and i.velocity_ok and not s.awaiting_takeback, State.HOMING, "homing"),
    Rule(frozenset({State.WAIT_MODE}), lambda s, i: i.mode_ok and i.armed
         and not s.awaiting_takeback, State.HOLD, "in mode, no bearings"),
    Rule(frozenset({State.HOMING}), lambda s, i: i.arrived, State.ARRIVED, "arrived"),
    Rule(frozenset({State.HOMING}), lambda s, i: not i.bearings_fresh, State.HOLD,
         "bearings lost"),
    Rule(frozenset({State.HOMING}), lambda s, i: not i.field_ok, State.HOLD,
         "under 2 landmarks"),
    Rule(frozenset({State.HOMING}), lambda s, i: not i.velocity_ok, State.HOLD, "no velocity"),
    Rule(frozenset({State.HOLD}), lambda s, i: i.bearings_fresh and i.field_ok and i.velocity_ok,
         State.HOMING, "bearings back"),
    Rule(frozenset({State.ARRIVED}), lambda s, i: i.still or _elapsed(s, i) >= STOP_MAX_S,
         State.DONE, "arrived and still"),
)


_RULES_FROM: dict[State, tuple[Rule, ...]] = {
    state: tuple(rule for rule in RULES if state in rule.sources) for state in State}
"""The rules that leave each state, in :data:`RULES`' order (the same first match: one lookup
per step instead of a set test per rule, issue 22)."""


class Supervisor:
    """Runs :data:`RULES`; holds the state and when it was entered.

    Parameters
    ----------
    autopilot
        ``ardupilot`` or ``px4``: whether WAIT_MODE pre-streams stop setpoints (PX4
        enters OFFBOARD only behind a setpoint stream).
    then
        The mission's ``arrival.then``: ``hold``, ``land`` or ``none``; the hand-over
        intent of the :class:`Decision` that ends ARRIVED.
    start_s
        The clock at construction.
    """

    def __init__(self, autopilot: str = "ardupilot", then: str = "hold", start_s: float = 0.0) -> None:
        self.autopilot = autopilot
        self.then = then
        self.state = State.WAIT_LINK
        self.entered_s = start_s
        self.awaiting_takeback: bool = False
        """After :meth:`rearm`: the autopilot has not yet been seen out of the control mode."""

    def rearm(self, t_s: float, left_mode: bool = False) -> Decision:
        """DONE (after arrival) -> WAIT_MODE: home again on the pilot's next take-back (the
        mode left, then GUIDED / OFFBOARD again); ``left_mode``: the autopilot has already been
        seen out of it (the hand-over was confirmed). Only from DONE; the decision to log."""
        if self.state is not State.DONE:
            raise ValueError(f"rearm from {self.state.value}: only a finished flight re-arms")
        self.state = State.WAIT_MODE
        self.entered_s = t_s
        self.awaiting_takeback = not left_mode
        return Decision(self.state, self._action(), True, "re-armed, waiting for the take-back")

    def step(self, inputs: Inputs) -> Decision:
        """Apply the first matching rule, then say what to send this tick."""
        if self.awaiting_takeback and not (inputs.link_ok and inputs.mode_ok):
            self.awaiting_takeback = False  # out of the mode (or rebooting): a take-back next
        for rule in _RULES_FROM[self.state]:
            if rule.when(self, inputs):
                # The stop after arrival is done: hand over per arrival.then (once).
                handover = self.state is State.ARRIVED and rule.target is State.DONE
                self.state = rule.target
                self.entered_s = inputs.t_s
                return Decision(self.state, self._action(), True, rule.reason,
                                handover=self._handover() if handover else None,
                                finished=self.state in (State.DONE, State.ABORT))
        return Decision(self.state, self._action(),
                        finished=self.state in (State.DONE, State.ABORT))

    def _handover(self) -> Handover | None:
        if self.then == "hold":
            return "hold"
        if self.then == "land":
            return "land"
        return None

    def _action(self) -> Action:
        s = self.state
        if s is State.HOMING:
            return Action.ACCEL
        if s in (State.HOLD, State.STOPPING, State.ARRIVED):
            return Action.STOP
        if s is State.WAIT_MODE and self.autopilot == "px4":
            return Action.STOP
        return Action.SILENT
