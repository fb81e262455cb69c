"""The mock's mode targets, takeoff goal and truth, one rule at a time (survivors of a partial
mutmut 3.10 run of sim.autopilot.mock, 2026-12-16; docs/testing.md).

Expected behaviour from ArduCopter: LAND descends where it is (mode_land.cpp), RTL returns
above home at no less than RTL_ALT, default 15 m (mode_rtl.cpp: the climb target is
max(current altitude, RTL_ALT)), other modes brake and hold; a landed vehicle idles.
"""

from __future__ import annotations

import numpy as np

from tests.unit.sim.autopilot.autopilot_harness import Harness


def test_land_and_rtl_targets() -> None:
    h = Harness()
    h.run(0.5)
    ap = h.ap
    ap.state.position_m[2] = -5.0  # below RTL_ALT: RTL climbs to 15 m
    x, y, _ = ap.state.position_m
    ap.home_m = np.array([x + 30.0, y - 40.0, -2.0])

    ap.enter_mode("LAND")
    assert (ap.mode, ap.target.kind, ap.target.received_s) == ("LAND", "land", ap.t_s)
    ap.enter_mode("RTL")
    assert ap.target.kind == "position" and ap.target.position_m is not None
    # Above home, at least 15 m up (NED: z <= -15).
    assert ap.target.position_m.tolist() == [x + 30.0, y - 40.0, -15.0]
    assert ap.target.received_s == ap.t_s > 0.0
    ap.state.position_m[2] = -40.0
    ap.enter_mode("GUIDED")
    ap.enter_mode("AUTO_RTL")
    assert ap.target.position_m is not None and ap.target.position_m[2] == -40.0
    ap.enter_mode("AUTO_LAND")
    assert str(ap.target.kind) == "land"  # str: mypy narrowed kind above
    ap.enter_mode("LOITER")
    assert str(ap.target.kind) == "hold" and ap.target.position_m is None
    assert ap.target.received_s == ap.t_s > 0.0


def test_entering_the_current_mode_keeps_the_target() -> None:
    h = Harness()
    ap = h.ap
    ap.enter_mode("LAND")
    before = ap.target

    ap.enter_mode("LAND")

    assert ap.target is before


def test_a_landed_vehicle_idles_in_any_mode() -> None:
    h = Harness()
    h.run(0.5)
    ap = h.ap
    ap.landed = True
    for mode in ("LOITER", "RTL", "LAND"):
        ap.enter_mode(mode)
        assert (ap.mode, ap.target.kind, ap.target.received_s) == (mode, "idle", ap.t_s)


def test_takeoff_climbs_above_home_over_the_same_point() -> None:
    h = Harness()
    h.run(0.5)
    ap = h.ap
    ap.landed = True
    x, y, _ = ap.state.position_m
    home_z = float(ap.home_m[2])

    ap.takeoff(7.5)

    assert ap.landed is False and ap.target.kind == "position" and ap.target.position_m is not None
    assert ap.target.position_m.tolist() == [x, y, home_z - 7.5]
    assert ap.target.received_s == ap.t_s > 0.0


def test_truth_is_a_copy_stamped_in_unix_time() -> None:
    h = Harness()
    h.run(0.5)
    ap = h.ap

    truth = ap.truth()
    truth.position_m[:] = 0.0
    truth.velocity_m_s[:] = 9.0

    assert truth.t_s == ap.t_s and truth.stamp_s == 1.765e9 + ap.t_s
    assert not np.all(ap.state.position_m == 0.0) and not np.any(ap.state.velocity_m_s == 9.0)
    np.testing.assert_array_equal(truth.camera_axis_ned, ap.gimbal.axis_ned)


def test_setpoints_taken_and_dropped_are_counted_one_each() -> None:
    """GUIDED takes them; LOITER drops them (ArduCopter acts on setpoints only in GUIDED)."""
    h = Harness()
    for _ in range(3):
        h.accel([0.1, 0.0, 0.0])
        h.run(0.1)
    h.ap.enter_mode("LOITER")
    for _ in range(2):
        h.accel([0.1, 0.0, 0.0])
        h.run(0.1)

    assert (h.ap.counters.setpoints_taken, h.ap.counters.setpoints_dropped_mode) == (3, 2)
