"""Mock autopilot: messages on request (MAV_CMD_REQUEST_MESSAGE and its older forms), HOME_POSITION,
AUTOPILOT_VERSION and the SYS_STATUS health bits that MAVSDK's health and info read.

Frames are decoded with plain pymavlink, not the project's codec. The expected numbers are
written here from the sources: PX4 ``mavlink_receiver.cpp`` (``handle_request_message_command``:
the message, then ACCEPTED, or DENIED), ArduPilot ``GCS_Common.cpp``
(``handle_command_request_message``: FAILED for an unknown id), the SITL versions (PX4
v1.18.0-dev, ArduCopter V4.7.0-dev), and the world file's origin and start.
"""

from __future__ import annotations

import math
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from tests.unit.sim.autopilot.autopilot_harness import DT, Harness

START = (12.0, 6.0, -18.0)  # configs/worlds/default.yaml
ORIGIN = (-35.363261, 149.165230, 584.0)  # the world's default autopilot.origin
EARTH_RADIUS_M = 6378137.0
GPS = mav.MAV_SYS_STATUS_SENSOR_GPS
PREARM = mav.MAV_SYS_STATUS_PREARM_CHECK


class RawStation:
    """A ground station that decodes what the autopilot sends with pymavlink's own parser."""

    def __init__(self, **overrides: Any) -> None:
        self.h = Harness(**overrides)
        self.parser = mav.MAVLink(None)
        self.parser.robust_parsing = True

    def run(self, seconds: float) -> list[Any]:
        out: list[Any] = []
        for _ in range(round(seconds / DT)):
            self.h.ap.step(DT)
            for frame in self.h.ap.drain()[0]:
                out.extend(self.parser.parse_buffer(frame) or [])
        return out

    def command(self, command: int, *params: float) -> list[Any]:
        """COMMAND_LONG, then what came back in the next step (the answer and its ACK)."""
        self.h.send(self.h.gcs.command_long(1, 1, command, params))
        return self.run(DT)


def _ack(msgs: list[Any], command: int) -> int:
    acks = [m.result for m in msgs if m.get_type() == "COMMAND_ACK" and m.command == command]
    assert len(acks) == 1
    return int(acks[0])


def _of(msgs: list[Any], kind: str) -> list[Any]:
    return [m for m in msgs if m.get_type() == kind]


@pytest.mark.parametrize(("flavour", "version"), [("px4", (1, 18, 0)), ("ardupilot", (4, 7, 0))])
def test_autopilot_request_message_autopilot_version(flavour: str, version: tuple[int, ...]) -> None:
    gcs = RawStation(mavlink={"flavour": flavour})

    msgs = gcs.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)

    assert _ack(msgs, mav.MAV_CMD_REQUEST_MESSAGE) == mav.MAV_RESULT_ACCEPTED
    (av,) = _of(msgs, "AUTOPILOT_VERSION")
    sw = av.flight_sw_version
    assert (sw >> 24, (sw >> 16) & 0xFF, (sw >> 8) & 0xFF, sw & 0xFF) == (*version, 0)  # dev
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    # Nothing the mock does not serve: no parameters, missions, FTP or COMMAND_INT.
    for missing in (mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT, mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
                    mav.MAV_PROTOCOL_CAPABILITY_FTP, mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT):
        assert not av.capabilities & missing
    assert av.uid != 0
    # PX4 sends the message from the request handler, before the ACK.
    kinds = [m.get_type() for m in msgs]
    assert kinds.index("AUTOPILOT_VERSION") < kinds.index("COMMAND_ACK")


def test_autopilot_legacy_capabilities_request_gives_autopilot_version() -> None:
    gcs = RawStation(mavlink={"flavour": "px4"})

    msgs = gcs.command(mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)

    assert _ack(msgs, mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES) == mav.MAV_RESULT_ACCEPTED
    assert len(_of(msgs, "AUTOPILOT_VERSION")) == 1


@pytest.mark.parametrize("command", [mav.MAV_CMD_REQUEST_MESSAGE, mav.MAV_CMD_GET_HOME_POSITION])
def test_autopilot_home_position_on_request_is_the_airborne_start(command: int) -> None:
    gcs = RawStation(mavlink={"flavour": "px4"})
    gcs.run(0.5)

    params = (mav.MAVLINK_MSG_ID_HOME_POSITION,) if command == mav.MAV_CMD_REQUEST_MESSAGE else ()
    msgs = gcs.command(command, *params)

    assert _ack(msgs, command) == mav.MAV_RESULT_ACCEPTED
    (home,) = _of(msgs, "HOME_POSITION")
    assert (home.x, home.y, home.z) == pytest.approx(START)
    lat = ORIGIN[0] + math.degrees(START[0] / EARTH_RADIUS_M)
    lon = ORIGIN[1] + math.degrees(START[1] / (EARTH_RADIUS_M * math.cos(math.radians(ORIGIN[0]))))
    assert home.latitude == pytest.approx(lat * 1e7, abs=1)
    assert home.longitude == pytest.approx(lon * 1e7, abs=1)
    assert home.altitude == pytest.approx((ORIGIN[2] - START[2]) * 1000.0, abs=1)
    assert list(home.q) == pytest.approx([1.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize(("flavour", "result"), [("px4", mav.MAV_RESULT_DENIED),
                                                 ("ardupilot", mav.MAV_RESULT_FAILED)])
def test_autopilot_request_for_a_message_it_cannot_send_is_refused(flavour: str, result: int) -> None:
    gcs = RawStation(mavlink={"flavour": flavour})

    battery = gcs.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_BATTERY_STATUS)
    nonsense = gcs.command(mav.MAV_CMD_REQUEST_MESSAGE, math.nan)

    assert _ack(battery, mav.MAV_CMD_REQUEST_MESSAGE) == result
    assert not _of(battery, "BATTERY_STATUS")
    assert _ack(nonsense, mav.MAV_CMD_REQUEST_MESSAGE) == result


@pytest.mark.parametrize(("flavour", "early_result"), [("px4", mav.MAV_RESULT_DENIED),
                                                       ("ardupilot", mav.MAV_RESULT_ACCEPTED)])
def test_autopilot_ground_start_has_no_home_until_the_ekf_is_ready(flavour: str,
                                                                   early_result: int) -> None:
    gcs = RawStation(mavlink={"flavour": flavour}, start_airborne=False,
                     autopilot={"ekf_ready_s": 2.0})

    early = gcs.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION)
    gcs.run(2.5)
    later = gcs.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION)

    # ArduPilot acks the request and sends nothing until home is set; PX4 denies it.
    assert _ack(early, mav.MAV_CMD_REQUEST_MESSAGE) == early_result
    assert not _of(early, "HOME_POSITION")
    assert _ack(later, mav.MAV_CMD_REQUEST_MESSAGE) == mav.MAV_RESULT_ACCEPTED
    (home,) = _of(later, "HOME_POSITION")
    assert (home.x, home.y, home.z) == pytest.approx((START[0], START[1], 0.0))


def test_autopilot_px4_streams_home_position_at_half_a_hertz_ardupilot_does_not() -> None:
    px4 = RawStation(mavlink={"flavour": "px4"})
    ardupilot = RawStation(mavlink={"flavour": "ardupilot"})

    px4_homes = _of(px4.run(10.0), "HOME_POSITION")
    ardupilot_homes = _of(ardupilot.run(10.0), "HOME_POSITION")

    assert 4 <= len(px4_homes) <= 6
    assert ardupilot_homes == []


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_autopilot_sys_status_reports_gps_and_prearm_health_like_the_real_ones(flavour: str) -> None:
    gcs = RawStation(mavlink={"flavour": flavour}, start_airborne=False,
                     autopilot={"ekf_ready_s": 3.0})

    before = _of(gcs.run(2.5), "SYS_STATUS")[-1]
    after = _of(gcs.run(2.0), "SYS_STATUS")[-1]

    for status in (before, after):
        for sensor in (GPS, mav.MAV_SYS_STATUS_SENSOR_3D_GYRO, mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
                       mav.MAV_SYS_STATUS_SENSOR_3D_MAG):
            assert status.onboard_control_sensors_present & sensor
            assert status.onboard_control_sensors_health & sensor
    # Pre-arm checks fail until the EKF is ready, then pass (the mock refuses to arm before).
    assert not before.onboard_control_sensors_health & PREARM
    assert after.onboard_control_sensors_health & PREARM
    # ArduPilot (GCS.cpp) reports the pre-arm check present and enabled; PX4 only its health.
    assert bool(after.onboard_control_sensors_present & PREARM) == (flavour == "ardupilot")


def test_autopilot_sys_status_prearm_fails_in_a_mode_that_cannot_arm() -> None:
    gcs = RawStation(mavlink={"flavour": "ardupilot"}, start_airborne=False,
                     autopilot={"ekf_ready_s": 0.0, "boot_mode_reset_s": None})
    gcs.command(mav.MAV_CMD_DO_SET_MODE, 1, 9)  # LAND: "Arm: Mode not armable"

    status = _of(gcs.run(1.5), "SYS_STATUS")[-1]

    assert gcs.h.ap.mode == "LAND"
    assert not status.onboard_control_sensors_health & PREARM
