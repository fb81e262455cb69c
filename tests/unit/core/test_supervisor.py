"""The supervisor's transition table: one test per rule of issue 5 section 1."""

from __future__ import annotations

from dataclasses import replace

import pytest

from companion.core.supervisor import RULES, STOP_MAX_S, Action, Inputs, State, Supervisor

FLYING = Inputs(t_s=0.0, link_ok=True, mode_ok=True, armed=True, bearings_fresh=True,
                field_ok=True)


def homing(autopilot: str = "ardupilot", then: str = "hold") -> Supervisor:
    sup = Supervisor(autopilot, then)
    sup.step(replace(FLYING, link_ok=True, mode_ok=False))
    d = sup.step(FLYING)
    assert d.state is State.HOMING and d.action is Action.ACCEL
    return sup


def test_supervisor_starts_silent_waiting_for_the_link() -> None:
    sup = Supervisor()
    d = sup.step(Inputs(t_s=0.0))
    assert d.state is State.WAIT_LINK and d.action is Action.SILENT


def test_supervisor_waits_for_the_pilot_to_select_the_mode() -> None:
    sup = Supervisor()
    d = sup.step(replace(FLYING, mode_ok=False))
    assert d.state is State.WAIT_MODE and d.action is Action.SILENT
    assert d.statustext == "homing: WAIT_MODE, autopilot seen"


def test_supervisor_px4_prestreams_stop_setpoints_before_offboard() -> None:
    sup = Supervisor("px4")
    d = sup.step(replace(FLYING, mode_ok=False))
    assert d.state is State.WAIT_MODE and d.action is Action.STOP


@pytest.mark.parametrize("lost", ["bearings_fresh", "field_ok", "velocity_ok"])
def test_supervisor_holds_with_zero_velocity_when_bearings_go_and_resumes(lost: str) -> None:
    sup = homing()
    d = sup.step(replace(FLYING, t_s=1.0, **{lost: False}))
    assert d.state is State.HOLD and d.action is Action.STOP and d.changed
    assert d.statustext is not None and d.statustext.startswith("homing: HOLD")
    d = sup.step(replace(FLYING, t_s=1.02, **{lost: False}))
    assert d.state is State.HOLD and d.action is Action.STOP and not d.changed
    d = sup.step(replace(FLYING, t_s=3.0))
    assert d.state is State.HOMING and d.action is Action.ACCEL


def test_supervisor_stops_commanding_when_the_autopilot_is_lost_and_resumes() -> None:
    sup = homing()
    d = sup.step(replace(FLYING, t_s=1.0, link_ok=False))
    assert d.state is State.WAIT_LINK and d.action is Action.SILENT
    d = sup.step(replace(FLYING, t_s=5.0))
    assert d.state is State.WAIT_MODE and d.action is Action.SILENT
    d = sup.step(replace(FLYING, t_s=5.02))
    assert d.state is State.HOMING


def test_supervisor_goes_silent_the_tick_the_pilot_leaves_guided_and_never_switches_back() -> None:
    sup = homing()
    d = sup.step(replace(FLYING, t_s=1.0, mode_ok=False))
    assert d.state is State.WAIT_MODE and d.action is Action.SILENT
    assert d.handover is None
    for t in (1.02, 2.0, 4.0):
        d = sup.step(replace(FLYING, t_s=t, mode_ok=False))
        assert d.action is Action.SILENT and d.handover is None
    d = sup.step(replace(FLYING, t_s=4.02))
    assert d.state is State.HOMING


@pytest.mark.parametrize(("autopilot", "then", "intent"), [
    ("ardupilot", "hold", "hold"), ("ardupilot", "land", "land"), ("ardupilot", "none", None),
    ("px4", "hold", "hold"), ("px4", "land", "land"), ("px4", "none", None)])
def test_supervisor_arrival_stops_then_hands_over(autopilot: str, then: str,
                                                  intent: str | None) -> None:
    sup = homing(autopilot, then)
    d = sup.step(replace(FLYING, t_s=10.0, arrived=True))
    assert d.state is State.ARRIVED and d.action is Action.STOP
    d = sup.step(replace(FLYING, t_s=10.5, arrived=True))
    assert d.state is State.ARRIVED and d.action is Action.STOP  # not yet still
    d = sup.step(replace(FLYING, t_s=10.6, still=True))
    assert d.state is State.DONE and d.action is Action.SILENT and d.finished
    assert d.handover == intent


def test_supervisor_arrival_stop_is_bounded_in_time() -> None:
    sup = homing()
    sup.step(replace(FLYING, t_s=10.0, arrived=True))
    d = sup.step(replace(FLYING, t_s=10.0 + STOP_MAX_S))
    assert d.state is State.DONE


def test_supervisor_signal_stops_with_zero_velocity_until_still_or_2_s() -> None:
    sup = homing()
    d = sup.step(replace(FLYING, t_s=3.0, stop_requested=True))
    assert d.state is State.STOPPING and d.action is Action.STOP
    d = sup.step(replace(FLYING, t_s=4.0, stop_requested=True))
    assert d.action is Action.STOP
    d = sup.step(replace(FLYING, t_s=5.0, stop_requested=True))
    assert d.state is State.DONE and d.finished and d.action is Action.SILENT
    sup = homing()
    sup.step(replace(FLYING, t_s=3.0, stop_requested=True))
    d = sup.step(replace(FLYING, t_s=3.1, stop_requested=True, still=True))
    assert d.state is State.DONE


def test_supervisor_signal_without_a_link_ends_at_once() -> None:
    d = Supervisor().step(Inputs(t_s=0.0, stop_requested=True))
    assert d.state is State.DONE and d.finished


def test_supervisor_aborts_silently_when_disarmed_under_it() -> None:
    sup = homing()
    d = sup.step(replace(FLYING, t_s=2.0, armed=False))
    assert d.state is State.ABORT and d.action is Action.SILENT and d.finished


W, M, H, D = State.WAIT_LINK, State.WAIT_MODE, State.HOMING, State.HOLD
ARR, STP, DONE, ABORT = State.ARRIVED, State.STOPPING, State.DONE, State.ABORT
OK = {"link_ok": True, "mode_ok": True, "armed": True, "bearings_fresh": True, "field_ok": True,
      "velocity_ok": True}

# Every transition of the module docstring, written from it (not from RULES), one per rule and
# source state: (from, inputs, seconds in the state, to, reason).
TRANSITIONS: list[tuple[State, dict[str, bool], float, State, str]] = [
    *[(s, {**OK, "stop_requested": True}, 0.5, STP, "stop requested") for s in (M, H, D, ARR)],
    *[(s, {**OK, "link_ok": False, "stop_requested": True}, 0.5, DONE, "stop requested, no link")
      for s in (W, M, H, D, ARR, STP)],
    (W, {**OK, "stop_requested": True}, 0.5, DONE, "stop requested"),
    (STP, {**OK, "stop_requested": True, "still": True}, 0.5, DONE, "stopped"),
    (STP, {**OK, "stop_requested": True}, STOP_MAX_S, DONE, "stopped"),
    *[(s, {**OK, "link_ok": False}, 0.5, W, "autopilot lost") for s in (M, H, D, ARR)],
    *[(s, {**OK, "armed": False}, 0.5, ABORT, "disarmed") for s in (H, D, ARR)],
    *[(s, {**OK, "mode_ok": False}, 0.5, M, "pilot left the mode") for s in (H, D)],
    (W, OK, 0.5, M, "autopilot seen"),
    (M, OK, 0.5, H, "homing"),
    *[(M, {**OK, lost: False}, 0.5, D, "in mode, no bearings")
      for lost in ("bearings_fresh", "field_ok", "velocity_ok")],
    (H, {**OK, "arrived": True}, 0.5, ARR, "arrived"),
    (H, {**OK, "bearings_fresh": False}, 0.5, D, "bearings lost"),
    (H, {**OK, "field_ok": False}, 0.5, D, "under 2 landmarks"),
    (H, {**OK, "velocity_ok": False}, 0.5, D, "no velocity"),
    (D, OK, 0.5, H, "bearings back"),
    (ARR, {**OK, "still": True}, 0.5, DONE, "arrived and still"),
    (ARR, OK, STOP_MAX_S, DONE, "arrived and still"),
]
ACTION = {H: Action.ACCEL, D: Action.STOP, ARR: Action.STOP, STP: Action.STOP}


@pytest.mark.parametrize(("source", "inputs", "elapsed_s", "target", "reason"), TRANSITIONS,
                         ids=[f"{t[0].value}-{t[4]}-{n}" for n, t in enumerate(TRANSITIONS)])
def test_supervisor_transition(source: State, inputs: dict[str, bool], elapsed_s: float,
                               target: State, reason: str) -> None:
    sup = Supervisor("ardupilot", "land", start_s=10.0)
    sup.state = source

    d = sup.step(Inputs(t_s=10.0 + elapsed_s, **inputs))

    assert (d.state, d.reason, d.changed) == (target, reason, True)
    assert d.action is ACTION.get(target, Action.SILENT)
    assert d.finished is (target in (DONE, ABORT))
    assert d.handover == ("land" if (source, target) == (ARR, DONE) else None)
    assert sup.entered_s == 10.0 + elapsed_s


@pytest.mark.parametrize(("source", "inputs", "elapsed_s"), [
    (W, {}, 5.0), (M, {**OK, "armed": False}, 5.0), (H, OK, 5.0), (D, {**OK, "field_ok": False}, 5.0),
    (ARR, OK, STOP_MAX_S - 0.01), (STP, {**OK, "stop_requested": True}, STOP_MAX_S - 0.01),
    (DONE, {**OK, "stop_requested": True}, 5.0), (ABORT, {**OK, "link_ok": False}, 5.0)])
def test_supervisor_stays_where_no_rule_holds(source: State, inputs: dict[str, bool],
                                              elapsed_s: float) -> None:
    sup = Supervisor(start_s=10.0)
    sup.state = source

    d = sup.step(Inputs(t_s=10.0 + elapsed_s, **inputs))

    assert (d.state, d.changed, d.reason) == (source, False, "")
    assert d.finished is (source in (DONE, ABORT)) and d.handover is None
    assert sup.entered_s == 10.0


def test_supervisor_defaults_hand_over_hold_after_arrival() -> None:
    sup = Supervisor()
    sup.state = ARR

    d = sup.step(Inputs(t_s=1.0, **OK, still=True))

    assert (d.state, d.handover) == (DONE, "hold")


def test_supervisor_every_rule_from_every_source_state_has_a_transition_test() -> None:
    """Coverage of the table, not a count: each (source, target, reason) of RULES is one of
    TRANSITIONS and each of TRANSITIONS is a rule. A rule added without a test, removed, or
    with its target changed fails here (and its transition test fails too)."""
    covered = {(s, t, r) for s, _, _, t, r in TRANSITIONS}
    rules = {(s, rule.target, rule.reason) for rule in RULES for s in rule.sources}

    assert rules - covered == set(), "rules without a transition test"
    assert covered - rules == set(), "transition tests without a rule"


def test_supervisor_statustext_fits_mavlink() -> None:
    sup = homing()
    d = sup.step(replace(FLYING, t_s=1.0, bearings_fresh=False))
    assert d.statustext is not None and len(d.statustext) <= 50


def done_after_arrival() -> Supervisor:
    sup = homing()
    assert sup.step(replace(FLYING, t_s=1.0, arrived=True)).state is State.ARRIVED
    d = sup.step(replace(FLYING, t_s=1.1, arrived=True, still=True))
    assert d.state is State.DONE and d.finished and d.handover == "hold"
    return sup


def test_rearm_waits_for_the_take_back_then_homes_again() -> None:
    sup = done_after_arrival()
    d = sup.rearm(2.0)
    assert d.state is State.WAIT_MODE and d.changed and d.action is Action.SILENT
    # The hand-over was not taken (still GUIDED): no second homing at once.
    for t in (2.02, 2.04, 5.0):
        d = sup.step(replace(FLYING, t_s=t))
        assert d.state is State.WAIT_MODE and d.action is Action.SILENT
    # The autopilot leaves GUIDED (the hand-over's LOITER), then the pilot selects it again.
    assert sup.step(replace(FLYING, t_s=6.0, mode_ok=False)).state is State.WAIT_MODE
    d = sup.step(replace(FLYING, t_s=7.0))
    assert d.state is State.HOMING and d.action is Action.ACCEL and d.changed


def test_rearm_after_a_reboot_homes_once_the_pilot_reengages() -> None:
    sup = done_after_arrival()
    sup.rearm(2.0)
    assert sup.step(replace(FLYING, t_s=3.0, link_ok=False)).state is State.WAIT_LINK
    d = sup.step(replace(FLYING, t_s=8.0, mode_ok=False))  # back in STABILIZE
    assert d.state is State.WAIT_MODE and d.action is Action.SILENT
    assert sup.step(replace(FLYING, t_s=9.0)).state is State.HOMING


def test_rearm_only_from_done() -> None:
    sup = homing()
    with pytest.raises(ValueError, match="only a finished flight"):
        sup.rearm(1.0)


def test_rearm_after_a_confirmed_hand_over_homes_on_the_next_guided() -> None:
    sup = done_after_arrival()
    sup.rearm(2.0, left_mode=True)  # the autopilot was seen in LOITER
    assert sup.step(replace(FLYING, t_s=2.5)).state is State.HOMING
