"""MAVLink 2 signing against an intruder on the companion's link (issue 22 section 3), both
flavours: with a signing key the mock takes the companion's signed setpoints and ignores an
unsigned SET_POSITION_TARGET from another system id (counted as refused), so the intruder
cannot steer the vehicle; without a key the same intruder does steer it (the control case:
the test would pass for nothing if the intruder's frames were malformed).

Expected behaviour from the MAVLink 2 signing spec (a receiver with the key refuses unsigned
frames) and ArduCopter / PX4 acting on every accepted setpoint in GUIDED / OFFBOARD.
"""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.protocol.mavlink_codec import MavlinkCodec, SigningConfig
from sim.autopilot.mock import MockAutopilot
from tests.unit.sim.autopilot.autopilot_harness import ACCEL_ONLY_YAW_RATE, DT, Harness

KEY = bytes(range(1, 33))
START_UNIX_S = 1.765e9
INTRUDER_SYSTEM_ID = 77


def _fly(flavour: str, signed: bool) -> tuple[MockAutopilot, np.ndarray]:
    """3 s of the companion (system 1, signed when ``signed``) commanding 1 m/s^2 north while
    an intruder (system 77, unsigned) commands 3 m/s^2 east on the same link, five frames to
    the companion's one. Returns the autopilot and the final NED velocity, m/s."""
    world = Harness(mavlink={"flavour": flavour}).world
    ap = MockAutopilot(world, links=1, start_unix_s=START_UNIX_S,
                       signing_key=KEY if signed else None)
    companion = MavlinkCodec(1, 191, SigningConfig(KEY, START_UNIX_S) if signed else None)
    intruder = MavlinkCodec(INTRUDER_SYSTEM_ID, 191)

    def run(seconds: float) -> None:
        for _ in range(round(seconds / DT)):
            ap.step(DT)
            ap.drain()

    if flavour == "px4":  # a setpoint makes OFFBOARD available, then the mode switch
        ap.receive(0, companion.stop_setpoint(1, 1))
        run(0.05)
        ap.receive(0, companion.command_long(1, 1, mav.MAV_CMD_DO_SET_MODE, (1, 6)))
        run(0.05)
        assert ap.mode == "OFFBOARD"
    for _ in range(30):
        ap.receive(0, companion.set_position_target(1, 1, 1, ACCEL_ONLY_YAW_RATE,
                                                    accel_m_s2=[1.0, 0.0, 0.0]))
        for _ in range(5):
            ap.receive(0, intruder.set_position_target(1, 1, 1, ACCEL_ONLY_YAW_RATE,
                                                       accel_m_s2=[0.0, 3.0, 0.0]))
            run(0.02)
    return ap, np.array(ap.state.velocity_m_s)


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_signed_link_ignores_an_unsigned_intruder(flavour: str) -> None:
    ap, v = _fly(flavour, signed=True)

    # The companion's 30 setpoints, none of the intruder's 150.
    assert ap.counters.setpoints_taken == 30
    assert ap.links[0].codec.stats.unsigned_refused == 150
    # 1 m/s^2 north for 3 s less drag: clearly north; east untouched by the intruder's
    # 3 m/s^2 (which would give metres per second in the same time).
    assert v[0] > 1.0
    assert abs(v[1]) < 0.2


@pytest.mark.parametrize("flavour", ["ardupilot", "px4"])
def test_without_signing_the_same_intruder_steers(flavour: str) -> None:
    ap, v = _fly(flavour, signed=False)

    assert ap.counters.setpoints_taken == 180
    assert ap.links[0].codec.stats.unsigned_refused == 0
    assert v[1] > 1.0  # the intruder's east command won five setpoints in six
