"""The mock autopilot's estimation and actuation errors, and the telemetry real clients read.

Values measured on the real autopilots (CONTRACT section 6): ArduCopter SITL hovering still
reported 0.022 m/s of velocity with the position drifting 1 mm in 30 s; it achieved 1.05 for
1.0 asked; PX4 SITL's accel-only setpoints did not hold height (vz drifting down).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.protocol import mavlink_events as ev
from tests.conftest import PERFECT_VEHICLE
from tests.unit.sim.autopilot.autopilot_harness import Harness

STOP = 1479


def _vehicle(**errors: object) -> dict[str, object]:
    return {**PERFECT_VEHICLE, **errors}


def _decoded(h: Harness, seconds: float, kind: str) -> list[mav.MAVLink_message]:
    """Run and return the raw pymavlink messages of one type (decoded independently)."""
    parser = mav.MAVLink(None)
    out = []
    for _ in range(round(seconds / 0.005)):
        h.ap.step(0.005)
        for frame in h.ap.drain()[0]:
            for msg in parser.parse_buffer(frame) or []:
                if msg.get_type() == kind:
                    out.append(msg)
    return out


def test_a_still_vehicle_reports_the_velocity_bias_and_does_not_move() -> None:
    h = Harness(vehicle=_vehicle(velocity_bias_m_s=[0.022, -0.01, 0.0]))
    h.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 40000)
    start = h.ap.state.position_m.copy()

    reports = _decoded(h, 30.0, "LOCAL_POSITION_NED")

    mean = np.mean([[m.vx, m.vy, m.vz] for m in reports[len(reports) // 2:]], axis=0)
    assert mean == pytest.approx([0.022, -0.01, 0.0], abs=2e-3)
    # Holding in GUIDED: the hold loop flies on the estimate, the position loop on the truth.
    assert float(np.linalg.norm(h.ap.state.position_m - start)) < 0.05


def test_the_velocity_loop_flies_on_the_estimate() -> None:
    h = Harness(vehicle=_vehicle(velocity_bias_m_s=[0.1, 0.0, 0.0]))
    for _ in range(40):
        h.send(h.gcs.set_position_target(1, 1, 1, 0b110111000111, velocity_m_s=[0.0, 0, 0]))
        h.run(0.1)

    # Asked for zero velocity, the autopilot zeroes its *estimate*: the truth is -bias.
    assert h.velocity[0] == pytest.approx(-0.1, abs=0.01)


def test_accel_scale_and_offset_shape_what_is_achieved() -> None:
    h = Harness(vehicle=_vehicle(accel_scale=1.05, drag=0.0))
    for _ in range(20):
        h.accel([1.0, 0.0, 0.0])
        h.run(0.1)
    assert h.velocity[0] == pytest.approx(2.1 - 1.05 * 0.15, abs=0.05)  # lag tau 0.15 s

    h = Harness(vehicle=_vehicle(accel_offset_m_s2=[0.0, 0.0, 0.2], drag=0.0))
    for _ in range(30):
        h.accel([0.0, 0.0, 0.0])
        h.run(0.1)
    assert h.velocity[2] == pytest.approx(0.2 * 3.0 - 0.2 * 0.15, abs=0.03)  # sinking


def test_a_bias_magnitude_gets_a_seeded_direction() -> None:
    a = Harness(vehicle=_vehicle(velocity_bias_m_s=0.03), seed=7).ap.velocity_estimate
    b = Harness(vehicle=_vehicle(velocity_bias_m_s=0.03), seed=7).ap.velocity_estimate
    c = Harness(vehicle=_vehicle(velocity_bias_m_s=0.03), seed=8).ap.velocity_estimate
    assert float(np.linalg.norm(a.bias_m_s)) == pytest.approx(0.03)
    assert np.array_equal(a.bias_m_s, b.bias_m_s)
    assert not np.allclose(a.bias_m_s, c.bias_m_s)


def test_the_shipped_default_world_carries_sitl_like_errors() -> None:
    h = Harness(vehicle={})  # the world's own defaults
    est = h.ap.velocity_estimate
    assert 0.02 <= float(np.linalg.norm(est.bias_m_s)) <= 0.05
    assert h.ap.vehicle_params.accel_scale == pytest.approx(1.05)


def test_extended_sys_state_tells_in_air_on_ground_takeoff_and_landing() -> None:
    h = Harness()
    states = {m.landed_state for m in _decoded(h, 1.0, "EXTENDED_SYS_STATE")}
    assert states == {mav.MAV_LANDED_STATE_IN_AIR}

    h.command(mav.MAV_CMD_DO_SET_MODE, 1, 9)  # LAND
    landing = {m.landed_state for m in _decoded(h, 2.0, "EXTENDED_SYS_STATE")}
    assert mav.MAV_LANDED_STATE_LANDING in landing

    g = Harness(start_airborne=False, autopilot={"ekf_ready_s": 0.0, "boot_mode_reset_s": None})
    assert {m.landed_state for m in _decoded(g, 1.0, "EXTENDED_SYS_STATE")} == \
        {mav.MAV_LANDED_STATE_ON_GROUND}
    g.command(mav.MAV_CMD_DO_SET_MODE, 1, 4)
    g.command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    g.command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5)
    climbing = [m.landed_state for m in _decoded(g, 1.0, "EXTENDED_SYS_STATE")]
    assert climbing and set(climbing) == {mav.MAV_LANDED_STATE_TAKEOFF}
    done = [m.landed_state for m in _decoded(g, 6.0, "EXTENDED_SYS_STATE")]
    assert done[-1] == mav.MAV_LANDED_STATE_IN_AIR


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_extended_sys_state_rate_follows_the_autopilot(flavour: str) -> None:
    h = Harness(mavlink={"flavour": flavour})
    n = len(_decoded(h, 4.0, "EXTENDED_SYS_STATE"))
    assert n == pytest.approx(20 if flavour == "px4" else 8, abs=1)  # PX4 5 Hz, ArduPilot 2 Hz


def test_global_position_int_places_the_vehicle_about_the_origin() -> None:
    h = Harness(autopilot={"origin": [-35.0, 149.0, 500.0]})
    msg = _decoded(h, 0.3, "GLOBAL_POSITION_INT")[-1]
    north, east, down = h.ap.state.position_m
    # One degree of latitude is 111,319.5 m on the WGS-84 equatorial radius (flat earth).
    assert msg.lat / 1e7 == pytest.approx(-35.0 + north / 111319.49, abs=2e-7)
    assert msg.lon / 1e7 == pytest.approx(149.0 + east / (111319.49 * math.cos(math.radians(35))),
                                          abs=2e-7)
    assert msg.alt / 1000.0 == pytest.approx(500.0 - down, abs=0.002)
    assert msg.relative_alt == 0  # airborne start: home is where it started


def test_px4_velocity_estimate_walks_with_the_world_sigma_and_time_constant() -> None:
    h = Harness(vehicle=_vehicle(velocity_bias_walk_m_s=0.1, velocity_bias_tau_s=2.0))
    est = h.ap.velocity_estimate
    samples = []
    for _ in range(4000):
        est.step(0.05)
        samples.append(est.bias_m_s.copy())
    walk = np.asarray(samples)[400:]
    assert walk.std(axis=0) == pytest.approx([0.1, 0.1, 0.1], rel=0.25)
    lag = round(2.0 / 0.05)  # one time constant: correlation 1/e
    corr = np.corrcoef(walk[:-lag, 0], walk[lag:, 0])[0, 1]
    assert corr == pytest.approx(math.exp(-1.0), abs=0.12)


def test_heartbeat_mode_of_px4_airborne_start_is_hold() -> None:
    h = Harness(mavlink={"flavour": "px4"})
    hb = next(e for e in h.run(1.1) if isinstance(e, ev.AutopilotHeartbeat))
    assert hb.mode == "AUTO_LOITER"
