"""Helpers for process tests of ``homing sim``: world files on free ports, the process, and a
plain-pymavlink ground station (mavutil, as MAVProxy would use it)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import yaml

from tests.conftest import CONFIGS, REPO, free_port

os.environ.setdefault("MAVLINK20", "1")  # before mavutil picks its dialect module

from pymavlink import mavutil


def write_world(directory: Path, name: str, **overrides: Any) -> Path:
    """The default world with ``overrides`` (top-level keys; dicts are merged one level).

    The Zenoh listen endpoint is moved to a free port, so that two sims never collide.
    """
    raw = yaml.safe_load((CONFIGS / "worlds" / "default.yaml").read_text())
    raw["mission"] = str(CONFIGS / "missions" / "default.yaml")
    raw["zenoh"] = {"listen": [f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"]}
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(raw.get(key), dict):
            raw[key] = {**raw[key], **value}
        else:
            raw[key] = value
    path = directory / f"{name}.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


@contextmanager
def sim_process(world: Path, *args: str, camera: bool = False
                ) -> Iterator[subprocess.Popen[bytes]]:
    """``python -m sim.autopilot.node WORLD ARGS``; always ended (SIGTERM, then kill) on exit.

    The Zenoh camera plugin is off unless ``camera``: these tests are about MAVLink.
    """
    extra = () if camera else ("--no-camera",)
    proc = subprocess.Popen([sys.executable, "-m", "sim.autopilot.node", str(world), *args, *extra],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


class GroundStation:
    """A mavutil ``udpin`` endpoint on 127.0.0.1 that the sim sends to (``udpout``)."""

    def __init__(self, port: int, key: bytes | None = None, system_id: int = 255) -> None:
        self.last_setpoint_s = 0.0  # time.monotonic() of the last setpoint sent
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}",
                                               source_system=system_id, source_component=190)
        if key is not None:
            self.conn.setup_signing(key, sign_outgoing=True)
        self.last: dict[str, Any] = {}

    def close(self) -> None:
        self.conn.close()

    def wait(self, kind: str, timeout_s: float = 5.0, **fields: Any) -> Any:
        """The next message of ``kind`` whose fields equal ``fields``; AssertionError on timeout."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is None:
                continue
            self.last[msg.get_type()] = msg
            if msg.get_type() == kind and all(getattr(msg, k) == v for k, v in fields.items()):
                return msg
        raise AssertionError(f"no {kind} {fields} within {timeout_s} s")

    def pump(self, seconds: float) -> None:
        """Read (and remember the latest of each type) for ``seconds``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            msg = self.conn.recv_match(blocking=True, timeout=0.02)
            if msg is not None:
                self.last[msg.get_type()] = msg

    def velocity(self) -> tuple[float, float, float]:
        """Fresh LOCAL_POSITION_NED velocity (waits for the next one)."""
        msg = self.wait("LOCAL_POSITION_NED", timeout_s=2.0)
        return (msg.vx, msg.vy, msg.vz)

    def speed(self) -> float:
        vx, vy, vz = self.velocity()
        return float((vx * vx + vy * vy + vz * vz) ** 0.5)

    def drain(self) -> None:
        """Read everything already queued on the socket (remembering the latest of each type).

        The sim streams telemetry to this socket whether or not a test reads it; after a few
        seconds unread (another test running meanwhile) the kernel's receive buffer is full
        and drops what arrives next, a COMMAND_ACK included."""
        while (msg := self.conn.recv_match(blocking=False)) is not None:
            self.last[msg.get_type()] = msg

    def command(self, command: int, *params: float, timeout_s: float = 3.0, attempts: int = 3) -> int:
        """COMMAND_LONG to the autopilot and the result of its COMMAND_ACK.

        Like a ground station (MAVProxy, QGroundControl) it sends again, with the
        ``confirmation`` field counting up, when no ACK comes."""
        p = [*params, *([0.0] * (7 - len(params)))]
        for confirmation in range(attempts):
            self.drain()
            self.conn.mav.command_long_send(1, 1, command, confirmation, *p)
            try:
                ack = self.wait("COMMAND_ACK", timeout_s=timeout_s, command=command)
            except AssertionError:
                if confirmation == attempts - 1:
                    raise
                continue
            return int(ack.result)
        raise AssertionError("unreachable")

    def set_mode(self, custom_mode: int, sub_mode: int = 0) -> int:
        return self.command(176, 1, custom_mode, sub_mode)

    def setpoint(self, type_mask: int, accel: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 velocity: tuple[float, float, float] = (0.0, 0.0, 0.0), frame: int = 1) -> None:
        self.conn.mav.set_position_target_local_ned_send(
            0, 1, 1, frame, type_mask, 0, 0, 0, *velocity, *accel, 0, 0)
        self.last_setpoint_s = time.monotonic()

    def stream(self, seconds: float, type_mask: int,
               accel: tuple[float, float, float] = (0.0, 0.0, 0.0),
               velocity: tuple[float, float, float] = (0.0, 0.0, 0.0), rate_hz: float = 20.0,
               frame: int = 1) -> None:
        """Send the same setpoint at ``rate_hz`` for ``seconds`` while reading."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.setpoint(type_mask, accel, velocity, frame)
            self.pump(1.0 / rate_hz)
