"""bench/sitl/link.py's GCS link on loopback UDP, against a hand-made autopilot (no SITL): it
reads the mode from the autopilot's HEARTBEAT, selects a mode with the MAV_CMD_DO_SET_MODE
params of the firmware's tables, and with a peer it reads nobody else (docs/sitl.md section 5).
"""

from __future__ import annotations

import socket
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from bench.sitl.link import AutopilotLink
from companion.protocol import mavlink_events as ev
from companion.protocol.mavlink_codec import MavlinkCodec
from tests.conftest import free_port


def _commands(sock: socket.socket, seconds: float) -> list[ev.CommandLong]:
    codec = MavlinkCodec(1, 1)
    end = time.monotonic() + seconds
    sock.settimeout(0.1)
    while time.monotonic() < end:
        try:
            codec.receive_data(sock.recv(65536), frame_boundary=True)
        except TimeoutError:
            continue
    return [e for e in codec.events() if isinstance(e, ev.CommandLong)]


@pytest.mark.parametrize(("flavour", "autopilot", "custom_mode", "mode", "select", "params"), [
    # ArduCopter/mode.h: GUIDED 4, LOITER 5; param2 is the mode number.
    ("ardupilot", mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 5, "LOITER", "GUIDED", (1.0, 4.0, 0.0)),
    # px4_custom_mode.h: main mode in byte 2, sub mode in byte 3; AUTO 4, LOITER 3, OFFBOARD 6.
    ("px4", mav.MAV_AUTOPILOT_PX4, 6 << 16, "OFFBOARD", "AUTO_LOITER", (1.0, 4.0, 3.0)),
])
def test_link_reads_the_mode_and_selects_one_with_the_firmware_params(
        flavour: str, autopilot: int, custom_mode: int, mode: str, select: str,
        params: tuple[float, float, float]) -> None:
    port = free_port()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as ap, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as stranger:
        ap.bind(("127.0.0.1", 0))
        stranger.bind(("127.0.0.1", 0))
        link = AutopilotLink(f"udpin:127.0.0.1:{port}", flavour, None, 5.0, peer=ap.getsockname())
        try:
            beat = MavlinkCodec(1, 1).heartbeat(mav.MAV_TYPE_QUADROTOR, autopilot,
                                                mav.MAV_MODE_FLAG_SAFETY_ARMED, 3, mav.MAV_STATE_ACTIVE)
            stranger.sendto(beat, ("127.0.0.1", port))  # AUTO or UNKNOWN_3, from a stranger
            ap.sendto(MavlinkCodec(1, 1).heartbeat(mav.MAV_TYPE_QUADROTOR, autopilot,
                                                   mav.MAV_MODE_FLAG_SAFETY_ARMED, custom_mode,
                                                   mav.MAV_STATE_ACTIVE), ("127.0.0.1", port))
            st = link.wait_for("heartbeat", lambda s: s.mode is not None, 5.0)
            link.set_mode(select)  # no ACK comes: it gives up after 0.5 s
            sent = _commands(ap, 0.5)
        finally:
            link.close()

    assert st.mode == mode and st.armed
    assert [m for _, m, _ in link.modes] == [mode]
    (cmd,) = [c for c in sent if c.command == mav.MAV_CMD_DO_SET_MODE]
    assert (cmd.target_system, cmd.target_component) == (1, 1)
    assert cmd.params[:3] == params and cmd.params[3:] == (0.0, 0.0, 0.0, 0.0)
