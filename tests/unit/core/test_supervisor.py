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


def test_supervisor_rule_table_has_the_rules_these_tests_cover() -> None:
    # A new rule without a test shows up here: keep the table and the tests in step.
    assert len(RULES) == 16


def test_supervisor_statustext_fits_mavlink() -> None:
    sup = homing()
    d = sup.step(replace(FLYING, t_s=1.0, bearings_fresh=False))
    assert d.statustext is not None and len(d.statustext) <= 50
