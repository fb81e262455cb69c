"""Test rig for the mock autopilot: an autopilot and a ground-station codec back to back."""

from __future__ import annotations

from typing import Any

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.protocol import mavlink_events as ev
from companion.protocol.mavlink_codec import MavlinkCodec
from sim.autopilot.mock import MockAutopilot
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS, PERFECT_VEHICLE

DT = 0.005
ACCEL_ONLY_YAW_RATE = 1087



class Harness:
    """An autopilot and a ground-station codec wired back to back, on simulated time."""

    def __init__(self, **overrides: Any) -> None:
        # The rules, not the error model: an ideal estimate and actuation unless a test asks
        # (the error model has its own tests).
        base: dict[str, Any] = {"start_velocity": [0, 0, 0], "vehicle": PERFECT_VEHICLE}
        base.update(overrides)
        self.world = load_world(CONFIGS / "worlds" / "default.yaml", overrides=base)
        self.ap = MockAutopilot(self.world, links=1, start_unix_s=1.765e9)
        self.gcs = MavlinkCodec(255, 190)
        self.events: list[ev.Event] = []

    def send(self, frame: bytes) -> None:
        self.ap.receive(0, frame)

    def run(self, seconds: float) -> list[ev.Event]:
        got: list[ev.Event] = []
        for _ in range(round(seconds / DT)):
            self.ap.step(DT)
            for frame in self.ap.drain()[0]:
                self.gcs.receive_data(frame)
            got.extend(self.gcs.events())
        self.events.extend(got)
        return got

    def acks(self, events: list[ev.Event]) -> dict[int, int]:
        return {e.command: e.result for e in events if isinstance(e, ev.CommandAck)}

    def command(self, command: int, *params: float) -> int:
        self.send(self.gcs.command_long(1, 1, command, params))
        acks = self.acks(self.run(DT))
        return acks[command]

    def accel(self, accel: list[float], mask: int = ACCEL_ONLY_YAW_RATE, frame: int = 1) -> None:
        self.send(self.gcs.set_position_target(1, 1, frame, mask, accel_m_s2=accel))

    @property
    def velocity(self) -> np.ndarray:
        return self.ap.state.velocity_m_s

    @property
    def speed(self) -> float:
        return float(np.linalg.norm(self.ap.state.velocity_m_s))


def engage_offboard(h: Harness) -> None:
    """PX4: one setpoint, then the switch to OFFBOARD (what MAVSDK's offboard.start() does)."""
    h.send(h.gcs.stop_setpoint(1, 1))
    h.run(0.05)
    assert h.command(mav.MAV_CMD_DO_SET_MODE, 1, 6) == mav.MAV_RESULT_ACCEPTED


def moving_north(h: Harness, seconds: float = 1.5) -> None:
    if h.ap.flavour == "px4" and h.ap.mode != "OFFBOARD":
        engage_offboard(h)
    for _ in range(round(seconds / 0.1)):
        h.accel([1.0, 0.0, 0.0])
        h.run(0.1)
    assert h.velocity[0] > 1.0
