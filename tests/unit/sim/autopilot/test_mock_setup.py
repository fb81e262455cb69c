"""How the mock autopilot starts from its world (survivors of a mutmut 3.10 run of
sim.autopilot.mock, 2026-12-16; docs/testing.md): the boot reset as a world option, the noise
seed, the start velocity, a vehicle armed on the ground, an airborne start's lack of a boot
reset, the takeoff state only for a takeoff, MAVLink 2 signing.

Expected behaviour from the world file (CONTRACT section 4: ``start_velocity``, ``start_airborne``
"airborne at start, armed, in GUIDED"; the ``seed`` of the vehicle noise, so a run repeats),
ArduCopter (GUIDED with no setpoint holds its stopping point; armed on the ground it stays
landed, ``land_complete``, until a takeoff; ``landed_state()`` TAKEOFF only while the flight
mode ``is_taking_off()``) and the MAVLink 2 signing spec (signed frames carry incompat flag
0x01 and a 13-byte signature; a receiver with the key refuses unsigned ones), checked with
pymavlink's own signing.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.protocol.mavlink_codec import MavlinkCodec, SigningConfig
from sim.autopilot.mock import MockAutopilot
from tests.conftest import PERFECT_VEHICLE
from tests.unit.sim.autopilot.autopilot_harness import DT, Harness

KEY = bytes(range(32))
MASK_POSITION = (0b111 << 3) | (0b111 << 6) | (1 << 10)


def test_a_world_without_the_boot_reset_keeps_the_mode() -> None:
    h = Harness(start_airborne=False, autopilot={"ekf_ready_s": 60.0, "boot_mode_reset_s": None})
    assert h.command(mav.MAV_CMD_DO_SET_MODE, 1, 4) == mav.MAV_RESULT_ACCEPTED

    h.run(3.5)

    assert h.ap.mode == "GUIDED"


def _velocity_reports(ap: MockAutopilot, steps: int = 20) -> np.ndarray:
    return np.array([ap.velocity_estimate.report(ap.state.velocity_m_s) for _ in range(steps)])


def test_the_noise_repeats_from_the_world_seed_or_the_rng_given() -> None:
    noisy: dict[str, Any] = {"vehicle": {**PERFECT_VEHICLE, "velocity_noise": 0.05}}
    a, b = Harness(**noisy), Harness(**noisy)
    c = Harness(seed=7, **noisy)
    rng1 = [MockAutopilot(a.world, rng=np.random.default_rng(s)) for s in (11, 11, 12)]

    same = _velocity_reports(a.ap), _velocity_reports(b.ap)
    other_seed = _velocity_reports(c.ap)
    given = [_velocity_reports(ap) for ap in rng1]

    np.testing.assert_array_equal(*same)
    assert not np.allclose(same[0], other_seed)
    np.testing.assert_array_equal(given[0], given[1])
    assert not np.allclose(given[0], given[2]) and not np.allclose(given[0], same[0])


def test_an_airborne_start_flies_its_start_velocity_then_holds() -> None:
    h = Harness(start_velocity=[2.0, 0.0, 0.0])
    start_velocity = h.velocity.copy()

    h.run(4.0)

    np.testing.assert_array_equal(start_velocity, [2.0, 0.0, 0.0])
    assert h.ap.target.kind == "hold" and h.speed < 0.05
    assert h.ap.state.position_m[0] > 12.0 + 0.5  # it braked, it did not teleport


def test_a_ground_start_is_at_rest_whatever_the_start_velocity() -> None:
    h = Harness(start_airborne=False, start_velocity=[2.0, 0.0, 0.0])

    np.testing.assert_array_equal(h.velocity, np.zeros(3))


def test_armed_on_the_ground_before_any_step_it_stays_landed() -> None:
    h = Harness(start_airborne=False, autopilot={"ekf_ready_s": 0.0, "boot_mode_reset_s": None})
    h.send(h.gcs.command_long(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, (1,)))  # at t = 0
    assert h.ap.armed

    h.run(1.0)

    assert h.ap.landed and h.ap.landed_state == mav.MAV_LANDED_STATE_ON_GROUND
    assert h.ap.state.position_m[2] == 0.0 and h.speed == 0.0


def test_an_airborne_start_has_no_boot_reset_after_it_lands() -> None:
    h = Harness()
    h.ap.state.position_m[2] = -0.3
    h.send(h.gcs.command_long(1, 1, mav.MAV_CMD_DO_SET_MODE, (1, 9)))  # LAND, first contact

    h.run(3.5)

    assert h.ap.landed and not h.ap.armed
    assert h.ap.mode == "LAND"


def test_a_position_setpoint_at_start_is_flown_in_air_not_as_a_takeoff() -> None:
    h = Harness()
    goal = h.ap.state.position_m + np.array([0.0, 0.0, -3.0])
    h.send(h.gcs.set_position_target(1, 1, 1, MASK_POSITION, position_m=goal))  # at t = 0

    h.run(0.5)

    assert h.ap.target.kind == "position"
    assert h.ap.landed_state == mav.MAV_LANDED_STATE_IN_AIR


def _signed_mock() -> tuple[MockAutopilot, MavlinkCodec]:
    world = Harness().world
    ap = MockAutopilot(world, start_unix_s=1.765e9, signing_key=KEY)
    return ap, MavlinkCodec(255, 190, SigningConfig(KEY, 1.765e9))


def test_with_a_key_every_frame_is_signed_and_pymavlink_verifies_it() -> None:
    ap, _ = _signed_mock()
    ap.step(DT)
    frames = ap.drain()[0]
    good, wrong = mav.MAVLink(None), mav.MAVLink(None)
    good.signing.secret_key = KEY
    wrong.signing.secret_key = bytes(32)

    assert frames and all(f[0] == 0xFD and f[2] & 0x01 and len(f) == 10 + f[1] + 2 + 13
                          for f in frames)
    assert [m.get_type() for f in frames for m in good.parse_buffer(f) or []] != []
    for f in frames:
        with pytest.raises(mav.MAVError):
            wrong.parse_buffer(f)
    # The signature's timestamp: 10 us ticks since 2015-01-01 (1,420,070,400 s UNIX).
    ticks = int.from_bytes(frames[0][-12:-6], "little")
    assert ticks == pytest.approx((1.765e9 - 1420070400) * 1e5, abs=1e5)


def test_with_a_key_only_signed_commands_are_taken() -> None:
    ap, signed = _signed_mock()
    unsigned = MavlinkCodec(255, 190)

    ap.receive(0, unsigned.command_long(1, 1, mav.MAV_CMD_DO_SET_MODE, (1, 5)))
    after_unsigned = ap.mode
    ap.receive(0, signed.command_long(1, 1, mav.MAV_CMD_DO_SET_MODE, (1, 5)))

    assert after_unsigned == "GUIDED"
    assert ap.mode == "LOITER"
