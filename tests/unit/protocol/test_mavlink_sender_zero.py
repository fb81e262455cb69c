"""Regression from the fuzzing of the companion's link (tests/fuzz/test_mavlink.py, the
10,000-example profile, 2026-12-24): a HEARTBEAT from system id 0."""

from __future__ import annotations

import pytest

from companion.config import MavlinkConfig
from companion.errors import RemoteProtocolError
from companion.io.mavlink_link import MavlinkLink
from companion.protocol.mavlink_codec import MavlinkCodec
from tests.fuzz.test_mavlink import _Transport
from tests.unit.protocol.test_mavlink_framing import heartbeat_payload, v1_frame, v2_frame

# An ArduPilot heartbeat (autopilot 3) from system 0, component 1 (the autopilot's).
FRAMES = [v1_frame(heartbeat_payload(), sys_id=0), v2_frame(heartbeat_payload(), sys_id=0)]


@pytest.mark.parametrize("frame", FRAMES)
def test_a_frame_from_system_0_is_refused(frame: bytes) -> None:
    codec = MavlinkCodec(1, 191)
    codec.receive_data(frame)
    assert list(codec.events()) == [] and codec.stats.invalid_values == 1
    strict = MavlinkCodec(1, 191, strict=True)
    strict.receive_data(frame)
    with pytest.raises(RemoteProtocolError, match="system id 0"):
        strict.next_event()


@pytest.mark.parametrize("frame", FRAMES)
def test_the_link_does_not_take_system_0_for_its_autopilot(frame: bytes) -> None:
    # The link set its codec's system id to 0: LocalProtocolError out of poll, after the
    # status had already taken system 0 (every setpoint then went to the broadcast address).
    good = v1_frame(heartbeat_payload(), sys_id=1)
    link = MavlinkLink(MavlinkConfig(), transport=_Transport([frame, good]))  # type: ignore[arg-type]
    link.poll(1.0)
    assert link.status is not None and link.status.system_id == 1 and link.target_system == 1
