"""The companion commands the gimbal at ``gimbal.rate_hz`` with the law's aim, which it now
computes only on the ticks the gimbal is due (``HomingLaw.step(aim=False)`` + ``aim_axis``).

Reference: every landmark tracked from the start and none lost, so the mean rule's axis is
the mean of the tracker's bearings at that tick (companion.core.control.gimbal_axis).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from companion.app import Companion
from companion.core.control import axis_to_pitch_yaw, gimbal_axis
from companion.core.measurement import bearings_from
from companion.core.types import BearingFrame, Detection
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS
from tests.unit.test_app import Clock, FakeBus, FakeLink


@dataclass
class GimbalLink(FakeLink):
    commands: list[tuple[float, float]] = field(default_factory=list)

    def send_gimbal(self, pitch_rad: float, yaw_rad: float) -> None:
        super().send_gimbal(pitch_rad, yaw_rad)
        self.commands.append((pitch_rad, yaw_rad))


def test_gimbal_commands_at_its_rate_with_the_mean_of_the_tracked_bearings() -> None:
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    mission = world.mission
    assert mission.gimbal.enabled and mission.gimbal.aim == "mean"
    link = GimbalLink()
    clock = Clock()
    app = Companion(mission, link, FakeBus(), mono=clock, wall=clock)
    bearings = bearings_from(world.start_m, world.landmarks_m)
    checked = 0
    seconds = 3.0
    for _ in range(int(seconds * 50)):
        clock.t += 0.02
        app.ingest(BearingFrame(clock.t, tuple(
            Detection(i, b) for i, b in zip(world.landmark_ids, bearings, strict=True))))
        before = len(link.commands)
        app.step(new_frame=True)
        if len(link.commands) > before:
            tracked = app.tracker.estimate(clock.t)
            assert len(tracked.landmark_ids) == len(world.landmark_ids)
            axis = gimbal_axis(tracked.bearings_ned)
            assert axis is not None
            np.testing.assert_allclose(link.commands[-1], axis_to_pitch_yaw(axis), atol=1e-12)
            checked += 1
    rate = mission.gimbal.rate_hz
    # Commanded once the tracks are confirmed (a few frames), then every 1 / rate_hz.
    assert rate * (seconds - 0.5) <= checked <= rate * seconds + 1
