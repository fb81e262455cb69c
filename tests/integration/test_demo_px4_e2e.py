"""End to end on the PX4 flavour: `homing sim` (PX4-like) and `homing fly` as real processes.

The mock behaves as PX4 SITL did (CONTRACT section 6): airborne in Hold, OFFBOARD accepted
after one setpoint, Return (AUTO_RTL) one second after the setpoints stop. The demo's pilot
(sim.pilot.DemoPilot) selects OFFBOARD once the companion streams, as a pilot would. The
flights: the default world to arrival with the hand-over to Hold and to Land, and the faults
of the ArduPilot suite once each (camera off, MAVLink cut, the pilot taking over in POSCTL).
Mode names and numbers are PX4's (px4_custom_mode.h), written here, not read from the code.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from tests.integration.test_demo_e2e import (
    WORLDS,
    close_start,
    far_start,
    flight,
    fly_all,
    sim_t,
    slow_mission,
    transitions,
)

pytestmark = pytest.mark.timeout(240)

PX4 = {"mavlink": {"flavour": "px4"}}
# Later than the ArduPilot suite's: the companion must first be seen in WAIT_MODE and engaged
# by the pilot, and a loaded machine takes several seconds to start `homing fly`.
FAULTS = [{"kind": "camera_off", "at_s": 12.0, "duration_s": 2.0},
          {"kind": "link_cut", "at_s": 18.0, "duration_s": 2.0},
          {"kind": "mode", "mode": "POSCTL", "at_s": 26.0, "duration_s": 3.0}]


def _mission(tmp: Path, then: str) -> str:
    text = (WORLDS.parent / "missions" / "default.yaml").read_text()
    path = tmp / f"mission_{then}.yaml"
    path.write_text(text.replace("then: hold", f"then: {then}"))
    return str(path)


@pytest.fixture(scope="module")
def px4_flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    base = tmp_path_factory.mktemp("px4")
    world = WORLDS / "default.yaml"
    return fly_all(base, {
        "hold": ("default.yaml", {**PX4, "start": close_start(world, 4),
                                  "mission": _mission(base, "hold")}, None),
        "land": ("default.yaml", {**PX4, "start": close_start(world, 5),
                                  "mission": _mission(base, "land"), "max_time_s": 90}, None),
        "faults": ("default.yaml", {**PX4, "start": far_start(world, 6), "faults": FAULTS,
                                    "mission": slow_mission(base, 0.5)}, None),
    })


def _modes_after(m: dict[str, Any], t: float) -> list[str]:
    return [mode for ts, mode, _ in m["watcher"].modes if ts >= t]


def test_px4_demo_engages_offboard_arrives_and_hands_over_to_hold(
        px4_flights: dict[str, Any]) -> None:
    m, ticks, events = flight(px4_flights, "hold")
    assert m["arrived"] and m["companion_failure"] is None and m["companion_exit"] == 0
    modes = [mode for _, mode, _ in m["watcher"].modes]
    assert modes[0] == "AUTO_LOITER"  # PX4 cannot start in OFFBOARD
    assert "OFFBOARD" in modes and modes[-1] == "AUTO_LOITER"  # Hold after arrival
    trans = transitions(events)
    assert ("HOMING", "ARRIVED", "arrived") in trans and trans[-1][1] == "DONE"
    requests = [e for e in events if e["event"] == "mode_request"]
    assert [(r["intent"], r["mode"]) for r in requests] == [("hold", "AUTO_LOITER")]
    assert m["declared_arrived"] and m["error_at_declaration_m"] <= 0.3
    # Before OFFBOARD the companion streamed stop setpoints (PX4 needs the stream to switch).
    waiting = [t for t in ticks if t["state"] == "WAIT_MODE"]
    assert waiting and all(t["action"] == "stop" for t in waiting)


def test_px4_demo_hands_over_to_land_and_lands(px4_flights: dict[str, Any]) -> None:
    m, _, events = flight(px4_flights, "land")
    assert m["arrived"] and m["companion_failure"] is None
    requests = [(e["intent"], e["mode"]) for e in events if e["event"] == "mode_request"]
    assert requests == [("land", "AUTO_LAND")]
    modes = m["watcher"].modes
    assert modes[-1][1] == "AUTO_LAND"
    # Land descends (at LAND_SPEED): the distance to home grows after the hand-over.
    t_land = modes[-1][0]
    log = m["watcher"].truth_log
    before = min(row[2] for row in log if row[0] <= t_land)
    assert log[-1][2] - before >= 1.0


def test_px4_demo_survives_camera_off_link_cut_and_a_pilot_take_over(
        px4_flights: dict[str, Any]) -> None:
    m, ticks, events = flight(px4_flights, "faults")
    assert m["arrived"] and m["companion_failure"] is None and m["fov_violations"] == 0
    trans = transitions(events)
    engaged = [ts for ts, mode, _ in m["watcher"].modes if mode == "OFFBOARD"]
    assert engaged and engaged[0] < 11.0, "the companion was not engaged before the faults"
    # Camera off at 12 s: HOLD with stop setpoints, then HOMING again.
    holds = [e for e in events if e["event"] == "state" and e["to"] == "HOLD"
             and 12.0 < sim_t(m, e["t"]) < 12.9]
    assert holds
    back = [e for e in events if e["event"] == "state" and e["from"] == "HOLD"
            and e["to"] == "HOMING" and 14.0 <= sim_t(m, e["t"]) < 15.0]
    assert back
    # Link cut at 18 s for 2 s: PX4 leaves OFFBOARD 1 s after the last setpoint, for Return.
    rtl = [ts for ts, mode, _ in m["watcher"].modes if mode == "AUTO_RTL"]
    assert rtl and 18.8 <= rtl[0] <= 19.6
    # PX4 comes back to OFFBOARD by itself once the setpoints resume (its offboard-loss
    # fallback clears; sim.pilot). The Return lasts about a second, inside the cut, so the
    # companion sees it only if one of PX4's 1 Hz heartbeats lands in it: then it waits
    # (WAIT_MODE, or through WAIT_LINK when the cut reaches timeouts.autopilot_s) and resumes
    # when OFFBOARD is back; else it never left HOMING / HOLD (a CI run saw this). Either way
    # it is flying the law again by 23 s and never selected OFFBOARD itself.
    assert not [e for e in events if e["event"] == "mode_request" and e["mode"] == "OFFBOARD"]
    states = [(sim_t(m, e["t"]), e) for e in events if e["event"] == "state"]
    at_23 = [e for ts, e in states if ts <= 23.0][-1]
    assert at_23["to"] in ("HOMING", "HOLD"), at_23
    waits = [e for ts, e in states if 18.0 < ts < 23.0 and e["to"] in ("WAIT_MODE", "WAIT_LINK")]
    if waits:
        assert waits[0]["reason"] in ("pilot left the mode", "autopilot lost"), \
            waits[0]
        resumed = [e for ts, e in states if 20.0 < ts < 23.0 and e["from"] == "WAIT_MODE"
                   and e["to"] in ("HOMING", "HOLD")]
        assert resumed
    # The pilot takes over in POSCTL at 26 s: no acceleration until OFFBOARD is back at 29 s
    # (stop setpoints only: PX4 ignores them outside OFFBOARD, and they keep OFFBOARD available).
    posctl = [e for e in events if e["event"] == "state" and e["to"] == "WAIT_MODE"
              and 26.0 <= sim_t(m, e["t"]) <= 27.3]
    assert posctl
    silent = [t for t in ticks if 27.3 <= sim_t(m, t["t"]) <= 28.9]
    assert silent and all(t["action"] in ("silent", "stop") for t in silent)
    assert any(mode == "POSCTL" for _, mode, _ in m["watcher"].modes)
    assert ("HOMING", "ARRIVED", "arrived") in trans
