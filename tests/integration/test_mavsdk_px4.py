"""MAVSDK as a PX4 client of ``homing sim`` in its PX4 flavour (issue 10 part 4).

MAVSDK (PyPI ``mavsdk`` >= 4: the native C++ library, libcmavsdk, through ctypes; no gRPC
server) is a MAVLink client that nobody here wrote: what it reads from the mock and the
commands it sends are PX4's protocol as its authors implemented it against real PX4. One
session, in the order a MAVSDK script runs:

1. ``udpin://127.0.0.1:PORT`` (the sim's world says ``udpout:127.0.0.1:PORT``);
   ``first_autopilot`` finds a PX4 multicopter; every socket of MAVSDK and of the sim is
   bound to 127.0.0.1 (read from /proc, not assumed).
2. The usual pre-flight wait: ``health_all_ok`` (SYS_STATUS sensor and pre-arm bits, a
   local position, HOME_POSITION), the home position, the version (AUTOPILOT_VERSION).
3. At start: armed, in the air (EXTENDED_SYS_STATE), Hold (the mock starts airborne in
   AUTO_LOITER, as PX4 SITL does), position and velocity (LOCAL_POSITION_NED at 50 Hz, the
   rate MAVSDK asks for with MAV_CMD_SET_MESSAGE_INTERVAL).
4. ``action.hold()`` in Hold; ``offboard.start()`` after ONE setpoint (MAVSDK's usual way:
   ``set_velocity_ned`` then ``start`` at once) enters OFFBOARD; ``action.hold()`` leaves it
   for Hold and MAVSDK's offboard watchdog notices; a 1.5 s setpoint stream, then
   ``offboard.start()``, enters OFFBOARD again.
5. ``set_acceleration_ned`` 0.6 m/s^2 north for 3 s: the north velocity rises by about
   1.8 m/s (0.6 x 3; the airframe's 0.15 s acceleration lag takes about 0.09 of it); a zero
   velocity setpoint stops the vehicle; ``offboard.stop()`` leaves OFFBOARD for Hold.

The world has the ideal estimate and actuation (tests/conftest.py PERFECT_VEHICLE) and no
drag, so that the figure is the setpoint path's, not the error model's. Every MAVSDK object
is destroyed and the sim process ended by the test. Expected values are the world file's
(start), PX4's (px4_custom_mode.h, the SITL's version) and kinematics (0.6 x 3), written here.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mavsdk import (
    Autopilot,
    ComponentType,
    Configuration,
    ConnectionResult,
    Mavsdk,
    MavsdkError,
    Vehicle,
    log_subscribe,
    log_unsubscribe,
)
from mavsdk.plugins.action import Action, ActionResult
from mavsdk.plugins.info import Info
from mavsdk.plugins.offboard import AccelerationNed, Offboard, OffboardResult, VelocityNedYaw
from mavsdk.plugins.telemetry import FlightMode, Telemetry, TelemetryResult

from tests.conftest import PERFECT_VEHICLE, free_port
from tests.integration.sim_process import sim_process, write_world

pytestmark = pytest.mark.timeout(180)

START = (12.0, 6.0, -18.0)  # configs/worlds/default.yaml
ACCEL_N_M_S2 = 0.6
ACCEL_S = 3.0


def _socket_inodes(pid: int) -> set[int]:
    inodes = set()
    fd_dir = Path(f"/proc/{pid}/fd")
    for fd in fd_dir.iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue  # closed meanwhile
        if target.startswith("socket:["):
            inodes.add(int(target[8:-1]))
    return inodes


def _is_loopback(hex_addr: str) -> bool:
    """/proc/net address (hex, IPv4 little-endian) is 127.0.0.0/8, ::1 or ::ffff:127.x."""
    host = hex_addr.partition(":")[0]
    if len(host) == 8:
        return host.endswith("7F")
    return host == "00000000000000000000000001000000" or (
        host.startswith("0000000000000000FFFF0000") and host.endswith("7F"))


def inet_sockets(pid: int, only: set[int] | None = None) -> list[tuple[str, str]]:
    """(protocol, local address in /proc hex) of every IP socket of process ``pid``."""
    inodes = _socket_inodes(pid) if only is None else only
    out = []
    for proto in ("udp", "udp6", "tcp", "tcp6"):
        table = Path(f"/proc/{pid}/net/{proto}")
        for line in table.read_text().splitlines()[1:]:
            fields = line.split()
            if int(fields[9]) in inodes:
                out.append((proto, fields[1]))
    return out


def attempt(call: Callable[[], Any]) -> Any:
    """The result of a MAVSDK action, or the result code it raised with: one refused command
    fails the test that reads it, not the whole session."""
    try:
        return call()
    except MavsdkError as exc:
        return getattr(exc, "result", exc)


def wait_until(predicate: Callable[[], bool], timeout_s: float, step_s: float = 0.05) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step_s)
    return predicate()


class VelocityLog:
    """position_velocity_ned samples with their arrival time (MAVSDK's callback thread)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.samples: list[tuple[float, float, float, float]] = []

    def __call__(self, data: Any, user_data: Any) -> None:
        v = data.velocity
        with self.lock:
            self.samples.append((time.monotonic(), v.north_m_s, v.east_m_s, v.down_m_s))

    def array(self) -> np.ndarray:
        with self.lock:
            return np.array(self.samples)

    def at(self, t: float) -> np.ndarray:
        """Velocity (n, e, d) of the last sample received at or before wall time ``t``."""
        a = self.array()
        i = int(np.searchsorted(a[:, 0], t, side="right")) - 1
        assert i >= 0, "no sample before t"
        return a[i, 1:]

    def fresh(self, after: float, timeout_s: float = 1.0) -> np.ndarray:
        """The first velocity received after wall time ``after`` (waits for it)."""
        assert wait_until(lambda: self.array()[-1, 0] > after, timeout_s)
        return self.at(time.monotonic())


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    tmp = tmp_path_factory.mktemp("mavsdk")
    port = free_port()
    world = write_world(tmp, "mavsdk_px4", mavlink={"url": f"udpout:127.0.0.1:{port}",
                                                    "flavour": "px4"},
                        vehicle={**PERFECT_VEHICLE, "drag": 0.0}, max_time_s=240)
    logs: list[str] = []
    log_subscribe(lambda level, message, file, line: logs.append(f"{level.name} {message}")
                  or True)
    obs: dict[str, Any] = {"logs": logs}
    try:
        with sim_process(world) as proc:
            obs.update(_fly(proc.pid, port, obs))
            proc.terminate()
            _, err = proc.communicate(timeout=10)
            obs["sim_exit"], obs["sim_stderr"] = proc.returncode, err.decode()
    finally:
        log_unsubscribe()
    yield obs


def _fly(sim_pid: int, port: int, obs: dict[str, Any]) -> dict[str, Any]:
    before = _socket_inodes(os.getpid())
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    sdk = Mavsdk(config)
    plugins: list[Any] = []
    system = None
    try:
        obs["connection"] = sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = sdk.first_autopilot(20.0)
        assert system is not None, "MAVSDK found no autopilot"
        obs["sockets_mavsdk"] = inet_sockets(os.getpid(), _socket_inodes(os.getpid()) - before)
        obs["sockets_sim"] = inet_sockets(sim_pid)
        obs["autopilot"], obs["vehicle"] = system.autopilot_type(), system.vehicle_type()
        telemetry, action, offboard, info = (Telemetry(system), Action(system), Offboard(system),
                                             Info(system))
        plugins = [telemetry, action, offboard, info]

        obs["health_ok"] = wait_until(telemetry.health_all_ok, 15.0)
        obs["health"] = vars(telemetry.health())
        obs["home"] = telemetry.home()
        obs["version"] = attempt(info.get_version)
        obs["rate"] = attempt(lambda: telemetry.set_rate_position_velocity_ned(50.0))
        log = VelocityLog()
        handle = telemetry.subscribe_position_velocity_ned(log)
        try:
            obs["in_air"] = wait_until(telemetry.in_air, 5.0)
            obs["armed"], obs["mode_at_start"] = telemetry.armed(), telemetry.flight_mode()
            t0 = time.monotonic()
            obs["pv_at_start"] = telemetry.position_velocity_ned()
            time.sleep(1.0)
            obs["samples_per_s"] = float(np.sum(log.array()[:, 0] > t0))

            obs["hold_at_start"] = attempt(action.hold)
            obs["mode_after_hold"] = telemetry.flight_mode()

            # MAVSDK's usual start: one setpoint, then the switch at once.
            offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
            obs["start_one_setpoint"] = attempt(offboard.start)
            obs["offboard_after_one"] = wait_until(
                lambda: telemetry.flight_mode() == FlightMode.OFFBOARD, 3.0)

            obs["hold_from_offboard"] = attempt(action.hold)
            obs["hold_seen"] = wait_until(lambda: telemetry.flight_mode() == FlightMode.HOLD, 3.0)
            # MAVSDK stops its stream when the heartbeat no longer says OFFBOARD (3 s grace).
            obs["watchdog_stopped_stream"] = wait_until(lambda: not offboard.is_active(), 8.0)

            offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
            time.sleep(1.5)
            obs["start_after_stream"] = attempt(offboard.start)
            obs["offboard_after_stream"] = wait_until(
                lambda: telemetry.flight_mode() == FlightMode.OFFBOARD, 3.0)

            v_before = log.fresh(time.monotonic())
            offboard.set_acceleration_ned(AccelerationNed(ACCEL_N_M_S2, 0.0, 0.0))
            t_a = time.monotonic()
            time.sleep(ACCEL_S)
            t_b = time.monotonic()
            offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
            obs["v_before"], obs["v_start"], obs["v_end"] = v_before, log.at(t_a), log.at(t_b)
            a = log.array()
            window = (a[:, 0] > t_a + 0.5) & (a[:, 0] <= t_b)
            obs["accel_fit"] = float(np.polyfit(a[window, 0], a[window, 1], 1)[0])

            obs["stopped"] = wait_until(lambda: bool(np.linalg.norm(log.at(time.monotonic()))
                                                     < 0.05), 8.0)
            obs["stop_time_s"] = time.monotonic() - t_b
            obs["peak_north"] = float(np.max(log.array()[:, 1]))
            obs["mode_while_stopped"] = telemetry.flight_mode()

            obs["stop"] = attempt(offboard.stop)
            obs["left_offboard"] = wait_until(
                lambda: telemetry.flight_mode() != FlightMode.OFFBOARD, 3.0)
            obs["mode_at_end"] = telemetry.flight_mode()
            obs["offboard_active_at_end"] = offboard.is_active()
        finally:
            telemetry.unsubscribe_position_velocity_ned(handle)
    finally:
        for plugin in reversed(plugins):
            plugin.destroy()
        if system is not None:
            system.destroy()
        sdk.destroy()
        config.destroy()
    obs["destroyed"] = [p._handle for p in plugins] + [system and system._handle, sdk._handle,
                                                       config._handle]
    return obs


def test_mavsdk_finds_a_px4_multicopter_on_loopback_only(session: dict[str, Any]) -> None:
    assert session["connection"] == ConnectionResult.SUCCESS
    assert session["autopilot"] == Autopilot.PX4
    assert session["vehicle"] == Vehicle.MULTICOPTER
    assert session["sockets_mavsdk"] and session["sockets_sim"]
    for proto, addr in session["sockets_mavsdk"] + session["sockets_sim"]:
        assert _is_loopback(addr), f"{proto} socket bound to {addr} (not loopback)"


def test_mavsdk_health_home_and_version_come_from_the_mock(session: dict[str, Any]) -> None:
    assert session["health_ok"], session["health"]
    home = session["home"]
    assert (home.local_north_m, home.local_east_m, home.local_down_m) == pytest.approx(START)
    assert home.latitude_deg == pytest.approx(-35.363261 + np.degrees(12.0 / 6378137.0))
    version = session["version"]
    assert hasattr(version, "flight_sw_major"), f"Info.get_version: {version!r}"
    assert (version.flight_sw_major, version.flight_sw_minor) == (1, 18)  # PX4 v1.18.0-dev


def test_mavsdk_reads_armed_in_air_hold_and_position_at_start(session: dict[str, Any]) -> None:
    assert session["armed"] is True
    assert session["in_air"] is True  # EXTENDED_SYS_STATE: MAV_LANDED_STATE_IN_AIR
    assert session["mode_at_start"] == FlightMode.HOLD
    pv = session["pv_at_start"]
    assert (pv.position.north_m, pv.position.east_m, pv.position.down_m) == pytest.approx(
        START, abs=0.05)
    speed = np.linalg.norm([pv.velocity.north_m_s, pv.velocity.east_m_s, pv.velocity.down_m_s])
    assert speed < 0.05
    # MAV_CMD_SET_MESSAGE_INTERVAL for LOCAL_POSITION_NED at 50 Hz, accepted and kept: the
    # samples of one wall second are well above the 4-5 Hz default stream and never above the
    # asked 50 Hz (with room for a sample on the window's edge). The lower bound is loose on
    # purpose: on a loaded machine the mock and MAVSDK both lag, and that is no fault of theirs.
    assert session["rate"] == TelemetryResult.SUCCESS and 15 <= session["samples_per_s"] <= 51


def test_mavsdk_hold_action_gives_hold(session: dict[str, Any]) -> None:
    assert session["hold_at_start"] == ActionResult.SUCCESS
    assert session["mode_after_hold"] == FlightMode.HOLD
    assert session["hold_from_offboard"] == ActionResult.SUCCESS and session["hold_seen"]
    assert session["watchdog_stopped_stream"]


def test_mavsdk_offboard_start_after_one_setpoint_and_after_a_stream(
        session: dict[str, Any]) -> None:
    assert session["start_one_setpoint"] == OffboardResult.SUCCESS
    assert session["offboard_after_one"]
    assert session["start_after_stream"] == OffboardResult.SUCCESS
    assert session["offboard_after_stream"]


def test_mavsdk_acceleration_north_raises_north_velocity_by_about_1_8_m_s(
        session: dict[str, Any]) -> None:
    gained = session["v_end"] - session["v_start"]
    figures = (f"before {session['v_before']}, gained {gained} m/s, fit "
               f"{session['accel_fit']:.3f} m/s^2")

    assert abs(np.linalg.norm(session["v_before"])) < 0.05, figures
    assert gained[0] == pytest.approx(ACCEL_N_M_S2 * ACCEL_S, abs=0.3), figures
    assert abs(gained[1]) < 0.05 and abs(gained[2]) < 0.05, figures
    assert session["accel_fit"] == pytest.approx(ACCEL_N_M_S2, abs=0.1), figures


def test_mavsdk_zero_velocity_setpoint_stops_the_vehicle(session: dict[str, Any]) -> None:
    assert session["stopped"]
    assert session["mode_while_stopped"] == FlightMode.OFFBOARD


def test_mavsdk_offboard_stop_leaves_offboard_for_hold(session: dict[str, Any]) -> None:
    assert session["stop"] == OffboardResult.SUCCESS
    assert session["left_offboard"] and session["mode_at_end"] == FlightMode.HOLD
    assert session["offboard_active_at_end"] is False


def test_mavsdk_session_ends_cleanly(session: dict[str, Any]) -> None:
    assert all(not handle for handle in session["destroyed"])
    assert session["sim_exit"] == 0 and "Traceback" not in session["sim_stderr"]
    assert not [line for line in session["logs"] if line.startswith("ERROR")]
