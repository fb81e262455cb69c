"""The companion commands the gimbal at ``gimbal.rate_hz`` with the law's aim, which it now
computes only on the ticks the gimbal is due (``HomingLaw.step(aim=False)`` + ``aim_axis``).

Reference: every landmark tracked from the start and none lost, so the axis is the mission's
rule on the tracker's bearings at that tick: their mean (companion.core.control.gimbal_axis)
or the centre of their smallest enclosing cone (companion.core.aim.enclosing_axis), both
rules checked.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import msgspec
import numpy as np
import pytest

from companion.app import Companion
from companion.core.aim import enclosing_axis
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


@pytest.mark.parametrize("aim", ["mean", "enclosing"])
def test_gimbal_commands_at_its_rate_with_the_missions_aim(aim: str) -> None:
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    base = world.mission
    file = msgspec.structs.replace(base.file, gimbal=msgspec.structs.replace(
        base.file.gimbal, aim=aim))
    mission = type(base)(**{**{f: getattr(base, f) for f in base.__dataclass_fields__},
                            "file": file})
    assert mission.gimbal.enabled and mission.gimbal.aim == aim
    rule = gimbal_axis if aim == "mean" else enclosing_axis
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
            axis = rule(tracked.bearings_ned)
            assert axis is not None
            np.testing.assert_allclose(link.commands[-1], axis_to_pitch_yaw(axis), atol=1e-12)
            checked += 1
    rate = mission.gimbal.rate_hz
    # Commanded once the tracks are confirmed (a few frames), then every 1 / rate_hz.
    assert rate * (seconds - 0.5) <= checked <= rate * seconds + 1


@dataclass
class HeadingLink(GimbalLink):
    heading: float | None = None

    def heading_rad(self, now_s: float) -> float | None:
        return self.heading


def test_with_the_heading_the_pan_stays_inside_its_range() -> None:
    """With the vehicle's heading known, the command is the pan-tilt one (core.pan_aim): the aim
    179 deg off the nose gives ArduPilot's servo mount a pan of 179 deg, 1 deg from the wrap;
    the command keeps it 5 deg inside (+-175) and the axis within the tolerance of the aim."""
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    mission = world.mission
    link = HeadingLink()
    clock = Clock()
    app = Companion(mission, link, FakeBus(), mono=clock, wall=clock)
    bearings = bearings_from(world.start_m, world.landmarks_m)
    pans: list[float] = []
    for _ in range(150):
        clock.t += 0.02
        app.ingest(BearingFrame(clock.t, tuple(
            Detection(i, b) for i, b in zip(world.landmark_ids, bearings, strict=True))))
        before = len(link.commands)
        app.step(new_frame=True)
        if len(link.commands) == before:
            continue
        axis = app.law.aim_axis()
        assert axis is not None
        pitch_w, yaw_w = axis_to_pitch_yaw(axis)
        if link.heading is None:  # the first command: no heading yet, the axis itself
            np.testing.assert_allclose(link.commands[-1], (pitch_w, yaw_w), atol=1e-12)
            link.heading = yaw_w - np.radians(179.0)
            continue
        pitch, yaw = link.commands[-1]
        pans.append(float(np.degrees((yaw - link.heading + np.pi) % (2 * np.pi) - np.pi)))
        got = np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), -np.sin(pitch)])
        assert np.degrees(np.arccos(min(1.0, float(got @ axis)))) <= \
            mission.gimbal.pan_tolerance_deg + 1e-9
    assert len(pans) > 10
    assert max(pans) == pytest.approx(175.0, abs=1e-6)
