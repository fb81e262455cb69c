"""Conformance of ``homing sim`` at the MAVLink level, driven as a ground station would drive
ArduCopter SITL: plain pymavlink mavutil over real UDP on free loopback ports.

One sim process per flavour (module-scoped fixtures); every test first puts the vehicle back
in GUIDED at rest, so the order of the tests does not matter.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.conftest import PERFECT_VEHICLE, free_port
from tests.integration.sim_process import GroundStation, sim_process, write_world

pytestmark = pytest.mark.slow

ACCEL_YAW_RATE = 1087
STOP = 1479
ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
GUIDED, LOITER = 4, 5
PX4_POSCTL, PX4_OFFBOARD, PX4_AUTO = 3, 6, 4
PX4_AUTO_LOITER_CUSTOM = (4 << 16) | (3 << 24)
PX4_AUTO_RTL_CUSTOM = (4 << 16) | (5 << 24)
ARMED_FLAG = 128


@dataclass
class Sim:
    gcs: GroundStation
    second: GroundStation | None = None


def start_gcs(port: int, key: bytes | None = None) -> GroundStation:
    gcs = GroundStation(port, key=key)
    gcs.wait("HEARTBEAT", timeout_s=15.0)
    assert gcs.command(511, 32, 50000) == ACCEPTED  # LOCAL_POSITION_NED at 20 Hz
    return gcs


@pytest.fixture(scope="module")
def ardupilot(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Sim]:
    port, gcs_port = free_port(), free_port()
    world = write_world(tmp_path_factory.mktemp("ardupilot"), "world",
                        mavlink={"url": f"udpout:127.0.0.1:{port}", "flavour": "ardupilot"},
                        vehicle=PERFECT_VEHICLE)
    with sim_process(world, "--gcs", f"udpout:127.0.0.1:{gcs_port}"):
        gcs = start_gcs(port)
        second = GroundStation(gcs_port)
        try:
            yield Sim(gcs, second)
        finally:
            gcs.close()
            second.close()


@pytest.fixture(scope="module")
def px4(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Sim]:
    port = free_port()
    world = write_world(tmp_path_factory.mktemp("px4"), "world",
                        mavlink={"url": f"udpout:127.0.0.1:{port}", "flavour": "px4"},
                        vehicle=PERFECT_VEHICLE)
    with sim_process(world):
        gcs = start_gcs(port)
        try:
            yield Sim(gcs)
        finally:
            gcs.close()


def at_rest_in_guided(gcs: GroundStation) -> None:
    assert gcs.set_mode(GUIDED) == ACCEPTED
    gcs.setpoint(STOP)
    end = time.monotonic() + 6.0
    while gcs.speed() > 0.03:
        assert time.monotonic() < end, "vehicle did not come to rest"


def test_sim_heartbeat_identity_on_every_endpoint(ardupilot: Sim) -> None:
    assert ardupilot.second is not None
    at_rest_in_guided(ardupilot.gcs)

    hb = ardupilot.gcs.wait("HEARTBEAT", timeout_s=2.0)
    hb2 = ardupilot.second.wait("HEARTBEAT", timeout_s=2.0)

    for msg in (hb, hb2):
        assert (msg.type, msg.autopilot) == (2, 3)  # MAV_TYPE_QUADROTOR, ARDUPILOTMEGA
        assert (msg.get_srcSystem(), msg.get_srcComponent()) == (1, 1)
        assert msg.custom_mode == GUIDED and msg.base_mode & 1  # CUSTOM_MODE_ENABLED
        assert msg.base_mode & ARMED_FLAG
    assert ardupilot.gcs.conn.mavlink20()


def test_sim_command_ack_results(ardupilot: Sim) -> None:
    gcs = ardupilot.gcs
    at_rest_in_guided(gcs)

    results = {
        "arm": gcs.command(400, 1),
        "takeoff_in_air": gcs.command(22, 0, 0, 0, 0, 0, 0, 5),
        "guided": gcs.command(176, 1, GUIDED),
        "unknown_mode": gcs.command(176, 1, 99),
        "interval": gcs.command(511, 30, 100000),
        "interval_unknown_msg": gcs.command(511, 9999, 100000),
        "gimbal": gcs.command(1000, -20, 30, math.nan, math.nan, 16),
        "servo": gcs.command(183, 5, 1500),
        "disarm_in_air": gcs.command(400, 0),
    }

    assert results == {
        "arm": ACCEPTED, "takeoff_in_air": FAILED, "guided": ACCEPTED,
        "unknown_mode": FAILED, "interval": ACCEPTED, "interval_unknown_msg": FAILED,
        "gimbal": ACCEPTED, "servo": UNSUPPORTED, "disarm_in_air": FAILED,
    }


def test_sim_setpoint_in_loiter_changes_nothing(ardupilot: Sim) -> None:
    gcs = ardupilot.gcs
    at_rest_in_guided(gcs)
    assert gcs.set_mode(LOITER) == ACCEPTED

    gcs.stream(1.5, ACCEL_YAW_RATE, accel=(2.0, 0.0, 0.0))

    assert gcs.speed() < 0.03
    assert gcs.wait("HEARTBEAT").custom_mode == LOITER


def test_sim_one_ignore_bit_ignores_the_whole_triplet(ardupilot: Sim) -> None:
    gcs = ardupilot.gcs
    at_rest_in_guided(gcs)
    mask = 0b111111 | (1 << 6) | (1 << 10)  # pos, vel ignored; only afx's bit of accel set

    gcs.stream(1.5, mask, accel=(2.0, 2.0, 0.0))

    assert gcs.speed() < 0.03


@pytest.mark.parametrize(("mask", "frame"), [(ACCEL_YAW_RATE | 512, 1), (ACCEL_YAW_RATE, 6)],
                         ids=["force-bit", "global-frame"])
def test_sim_force_bit_or_unsupported_frame_stops(ardupilot: Sim, mask: int, frame: int) -> None:
    gcs = ardupilot.gcs
    at_rest_in_guided(gcs)
    gcs.stream(1.5, ACCEL_YAW_RATE, accel=(1.0, 0.0, 0.0))
    assert gcs.velocity()[0] > 1.0

    gcs.setpoint(mask, accel=(1.0, 0.0, 0.0), frame=frame)
    gcs.pump(2.5)

    assert gcs.speed() < 0.1


def test_sim_accel_north_for_2_s_raises_vx_by_about_2(ardupilot: Sim) -> None:
    gcs = ardupilot.gcs
    at_rest_in_guided(gcs)
    vx0 = gcs.velocity()[0]

    gcs.stream(2.0, ACCEL_YAW_RATE, accel=(1.0, 0.0, 0.0))
    vx1, vy1, vz1 = gcs.velocity()

    assert 1.5 < vx1 - vx0 < 2.15  # first-order lag tau 0.15 s and drag take a little
    assert abs(vy1) < 0.05 and abs(vz1) < 0.05


def test_sim_keeps_last_accel_for_guid_timeout_then_brakes(ardupilot: Sim) -> None:
    gcs = ardupilot.gcs
    at_rest_in_guided(gcs)
    gcs.stream(1.0, ACCEL_YAW_RATE, accel=(1.0, 0.0, 0.0))
    last = time.monotonic()
    vx_last = gcs.velocity()[0]

    gcs.pump(2.5 - (time.monotonic() - last))
    vx_2_5 = gcs.velocity()[0]
    gcs.pump(6.0 - (time.monotonic() - last))
    speed_6 = gcs.speed()

    assert vx_2_5 - vx_last > 2.0  # still accelerating at 1 m/s^2, 2.5 s after the last one
    assert speed_6 < 0.2           # GUID_TIMEOUT (3 s) passed: braked to a hover


def test_sim_zero_velocity_setpoint_stops(ardupilot: Sim) -> None:
    gcs = ardupilot.gcs
    at_rest_in_guided(gcs)
    gcs.stream(1.5, ACCEL_YAW_RATE, accel=(0.0, 1.0, 0.0))
    assert gcs.velocity()[1] > 1.0

    gcs.setpoint(STOP)
    gcs.pump(3.0)

    assert gcs.speed() < 0.05


def test_sim_px4_starts_in_hold_refuses_offboard_without_a_setpoint_accepts_after_one(
        px4: Sim) -> None:
    # PX4 SITL, main of 2026-03 (CONTRACT section 6): airborne in Hold; OFFBOARD accepted
    # after ONE setpoint (MAVSDK's offboard.start() sends one, then the switch).
    gcs = px4.gcs
    hb = gcs.wait("HEARTBEAT")
    assert hb.autopilot == 12  # MAV_AUTOPILOT_PX4
    assert hb.custom_mode == PX4_AUTO_LOITER_CUSTOM

    refused = gcs.set_mode(PX4_OFFBOARD)
    gcs.setpoint(STOP)
    accepted = gcs.set_mode(PX4_OFFBOARD)
    gcs.last.pop("HEARTBEAT", None)
    gcs.stream(1.5, STOP)  # keep streaming (1 s of silence would end OFFBOARD) past a heartbeat

    assert refused == TEMPORARILY_REJECTED
    assert accepted == ACCEPTED
    assert gcs.last["HEARTBEAT"].custom_mode == PX4_OFFBOARD << 16


def test_sim_px4_leaves_offboard_for_return_1_s_after_the_last_setpoint(px4: Sim) -> None:
    # Measured without RC: COM_OF_LOSS_T 1 s, then COM_OBL_RC_ACT falls back to Return.
    gcs = px4.gcs
    gcs.set_mode(PX4_POSCTL)
    gcs.setpoint(STOP)
    assert gcs.set_mode(PX4_OFFBOARD) == ACCEPTED
    gcs.stream(1.0, ACCEL_YAW_RATE, accel=(1.0, 0.0, 0.0))
    # The clock starts at the last send, not after the velocity read below (which waits for a
    # LOCAL_POSITION_NED: under load that wait made the failsafe look early, 0.8998 s).
    last_setpoint = gcs.last_setpoint_s
    assert gcs.velocity()[0] > 0.6

    heard: list[tuple[float, str, object]] = []
    while time.monotonic() < last_setpoint + 2.5:
        msg = gcs.conn.recv_match(blocking=True, timeout=0.02)
        if msg is not None and msg.get_type() in ("HEARTBEAT", "STATUSTEXT"):
            value = msg.custom_mode if msg.get_type() == "HEARTBEAT" else msg.text
            heard.append((time.monotonic() - last_setpoint, msg.get_type(), value))

    failsafe = [t for t, kind, text in heard if kind == "STATUSTEXT" and "offboard" in str(text)]
    assert failsafe and 0.9 <= failsafe[0] <= 1.4  # COM_OF_LOSS_T 1 s (+ the loop's lag)
    before = [mode for t, kind, mode in heard if kind == "HEARTBEAT" and t < failsafe[0]]
    after = [mode for t, kind, mode in heard if kind == "HEARTBEAT" and t > failsafe[0]]
    assert all(mode == PX4_OFFBOARD << 16 for mode in before)
    assert after and after[-1] == PX4_AUTO_RTL_CUSTOM


def test_sim_signing_both_ways_and_unsigned_setpoint_refused(tmp_path: Path) -> None:
    key = bytes(range(1, 33))
    key_file = tmp_path / "key.bin"
    key_file.write_bytes(key)
    port = free_port()
    world = write_world(tmp_path, "signed",
                        mavlink={"url": f"udpout:127.0.0.1:{port}", "flavour": "ardupilot"},
                        vehicle=PERFECT_VEHICLE)
    gcs = GroundStation(port, key=key)
    try:
        with sim_process(world, "--signing-key", str(key_file)):
            hb = gcs.wait("HEARTBEAT", timeout_s=15.0)
            assert hb.get_signed()
            assert gcs.command(511, 32, 50000) == ACCEPTED

            gcs.conn.mav.signing.sign_outgoing = False
            gcs.stream(1.0, ACCEL_YAW_RATE, accel=(2.0, 0.0, 0.0))
            unsigned_speed = gcs.speed()
            gcs.conn.mav.signing.sign_outgoing = True
            gcs.stream(1.0, ACCEL_YAW_RATE, accel=(2.0, 0.0, 0.0))
            signed_vx = gcs.velocity()[0]
    finally:
        gcs.close()

    assert unsigned_speed < 0.02
    assert signed_vx > 1.0


def test_sim_ground_start_is_flown_up_as_arducopter_sitl_is(tmp_path: Path) -> None:
    # The procedure that ArduCopter SITL needs (../shared/sitl/README.md): GUIDED sent right
    # after connecting is lost to the mode reset ~2.5 s later, so set GUIDED again until the
    # heartbeat shows it; arming is refused (PreArm) until the EKF is ready; then take off.
    port = free_port()
    world = write_world(tmp_path, "ground", start_airborne=False,
                        mavlink={"url": f"udpout:127.0.0.1:{port}", "flavour": "ardupilot"},
                        vehicle=PERFECT_VEHICLE,
                        autopilot={"ekf_ready_s": 5.0, "boot_mode_reset_s": 2.5})
    gcs = GroundStation(port)
    try:
        with sim_process(world):
            hb = gcs.wait("HEARTBEAT", timeout_s=15.0)
            early_guided = gcs.set_mode(GUIDED)
            refused = gcs.command(400, 1)
            text = gcs.last.get("STATUSTEXT") or gcs.wait("STATUSTEXT", timeout_s=2.0)
            reset = gcs.wait("HEARTBEAT", timeout_s=4.0, custom_mode=0)  # back to STABILIZE
            reset_ms = gcs.wait("ATTITUDE").time_boot_ms
            modes = []
            armed = FAILED
            end = time.monotonic() + 10.0
            while armed != ACCEPTED and time.monotonic() < end:
                if gcs.wait("HEARTBEAT").custom_mode != GUIDED:
                    modes.append(gcs.set_mode(GUIDED))
                armed = gcs.command(400, 1)
                if armed != ACCEPTED:
                    gcs.pump(0.5)
            armed_ms = gcs.wait("ATTITUDE").time_boot_ms
            takeoff = gcs.command(22, 0, 0, 0, 0, 0, 0, 3)
            assert gcs.command(511, 32, 100000) == ACCEPTED
            gcs.pump(3.5)
            altitude = -gcs.wait("LOCAL_POSITION_NED").z
    finally:
        gcs.close()

    assert not hb.base_mode & ARMED_FLAG and hb.custom_mode == 0  # disarmed, STABILIZE
    assert early_guided == ACCEPTED and reset.custom_mode == 0 and reset_ms < 5000
    assert refused == FAILED and text.text.startswith("PreArm")
    assert ACCEPTED in modes  # GUIDED had to be asked for again after the reset
    assert armed == ACCEPTED and armed_ms >= 5000  # not before the EKF is ready
    assert takeoff == ACCEPTED
    assert altitude == pytest.approx(3.0, abs=0.3)


def test_sim_telemetry_streams_and_tilt_from_acceleration(ardupilot: Sim) -> None:
    gcs = ardupilot.gcs
    at_rest_in_guided(gcs)
    assert gcs.command(511, 30, 100000) == ACCEPTED  # ATTITUDE at 10 Hz
    counts: dict[str, int] = {}
    attitude_ms: list[int] = []
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        msg = gcs.conn.recv_match(blocking=True, timeout=0.05)
        if msg is not None:
            counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
            if msg.get_type() == "ATTITUDE":
                attitude_ms.append(msg.time_boot_ms)
    gaps = sorted(b - a for a, b in itertools.pairwise(attitude_ms))

    gcs.stream(1.0, ACCEL_YAW_RATE, accel=(1.0, 0.0, 0.0))
    pitch = gcs.wait("ATTITUDE").pitch
    gcs.setpoint(STOP)

    assert len(gaps) >= 5 and 95 <= gaps[len(gaps) // 2] <= 105  # 10 Hz on the sim's clock
    assert counts.get("SYS_STATUS", 0) >= 1
    assert counts.get("GIMBAL_DEVICE_ATTITUDE_STATUS", 0) >= 1
    assert pitch == pytest.approx(-math.atan2(1.0, 9.80665), abs=0.02)  # nose down to go north


def test_sim_gimbal_command_moves_the_reported_gimbal_attitude(ardupilot: Sim) -> None:
    gcs = ardupilot.gcs
    assert gcs.command(511, 285, 100000) == ACCEPTED
    assert gcs.command(1000, -60.0, 120.0, math.nan, math.nan, 16) == ACCEPTED

    gcs.pump(2.5)  # slew at 90 deg/s
    q = gcs.wait("GIMBAL_DEVICE_ATTITUDE_STATUS").q

    w, x, y, z = q
    pitch = math.degrees(math.asin(2.0 * (w * y - z * x)))
    yaw = math.degrees(math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
    assert pitch == pytest.approx(-60.0, abs=0.5)
    assert yaw == pytest.approx(120.0, abs=0.5)
