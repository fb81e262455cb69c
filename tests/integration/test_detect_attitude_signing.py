"""``homing detect``'s attitude link against a signing autopilot (a real ``homing sim``
process with ``--signing-key``, its second endpoint ``--gcs``): with the camera file's
``attitude.signing_key_file`` the detector's SET_MESSAGE_INTERVAL requests are taken (the
autopilot acknowledges them); without it the autopilot ignores them, as a signing ArduPilot
ignores unsigned commands (the mock's signing rule, docs/security.md section 6)."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.certs import write_signing_key
from companion.detect.attitude import AttitudeConfig, AttitudeEstimator
from companion.detect.mavlink_attitude import MavlinkAttitudeLink
from companion.io.mavlink_link import load_signing_key
from tests.conftest import free_port
from tests.integration.sim_process import sim_process, write_world

pytestmark = pytest.mark.timeout(120)

START_S = 60.0  # the sim's start-up, a hang guard on a loaded machine


def acks_within(port: int, key: bytes | None, seconds: float) -> dict[int, int]:
    link = MavlinkAttitudeLink(f"udpin:127.0.0.1:{port}",
                               AttitudeEstimator(AttitudeConfig()), threading.Lock(),
                               request_hz=20.0, signing_key=key)
    try:
        end = time.monotonic() + seconds
        while time.monotonic() < end and mav.MAV_CMD_SET_MESSAGE_INTERVAL not in link.acks:
            time.sleep(0.05)
        return dict(link.acks)
    finally:
        link.close()


def test_the_detectors_requests_are_taken_only_when_signed(tmp_path: Path) -> None:
    key_file = tmp_path / "mavlink.key"
    write_signing_key(key_file)
    key = load_signing_key(key_file, "attitude.signing_key_file")
    port, gcs_port = free_port(), free_port()
    world = write_world(tmp_path, "w", mavlink={"url": f"udpout:127.0.0.1:{port}"})
    with sim_process(world, "--signing-key", str(key_file), "--gcs",
                     f"udpout:127.0.0.1:{gcs_port}"):
        signed = acks_within(gcs_port, key, START_S)
        unsigned = acks_within(gcs_port, None, 6.0)  # three rounds of requests, 2 s apart
    assert signed.get(mav.MAV_CMD_SET_MESSAGE_INTERVAL) == mav.MAV_RESULT_ACCEPTED
    assert mav.MAV_CMD_SET_MESSAGE_INTERVAL not in unsigned
