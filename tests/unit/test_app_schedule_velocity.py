"""``homing fly`` with the gain schedule and ``control.velocity_source: bearings_inertial``: the
schedule learns the ranges from the velocity the inertial filter gives it
(companion.core.inertial_velocity.InertialVelocity.schedule_velocity: the filter's where it runs
settled), the filter itself still starts from the report. The maths are tested in
tests/unit/core/test_schedule_velocity.py; here that velocity is pinned to a known vector and
the test checks the tick's wiring."""

from __future__ import annotations

import dataclasses

import msgspec
import numpy as np

from companion.app import Companion
from companion.core.types import FloatArray, TrackedBearings
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS
from tests.unit.test_app import Clock, FakeBus, _fly
from tests.unit.test_app_velocity_correction import VelocityLink

V_SCHEDULE = np.array([0.21, -0.04, 0.06])


def test_the_schedule_learns_on_the_filter_s_velocity() -> None:
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    m = world.mission
    control = msgspec.structs.replace(m.file.control, velocity_source="bearings_inertial",
                                      gain_schedule="range")
    mission = dataclasses.replace(m, file=msgspec.structs.replace(m.file, control=control))
    link = VelocityLink()
    clock = Clock()
    app = Companion(mission, link, FakeBus(), mono=clock, wall=clock)
    assert app.inertial is not None and app.schedule is not None
    asked: list[FloatArray] = []
    seen: list[FloatArray] = []
    inertial_seen: list[FloatArray] = []

    def pinned(reported: FloatArray) -> FloatArray:
        asked.append(np.array(reported))
        return V_SCHEDULE.copy()

    schedule_step = app.schedule.step_tracked

    def noted(tracked: TrackedBearings, velocity: FloatArray) -> float:
        seen.append(np.array(velocity))
        return schedule_step(tracked, velocity)

    inertial_step = app.inertial.step

    def inertial_noted(tracked: TrackedBearings, velocity: FloatArray) -> FloatArray:
        inertial_seen.append(np.array(velocity))
        return inertial_step(tracked, velocity)

    app.inertial.schedule_velocity = pinned  # type: ignore[method-assign]
    app.schedule.step_tracked = noted  # type: ignore[method-assign]
    app.inertial.step = inertial_noted  # type: ignore[method-assign]
    from companion.core.measurement import bearings_from  # noqa: PLC0415

    states = _fly(app, clock, bearings_from(world.start_m, world.landmarks_m),
                  world.landmark_ids, 0.5)
    assert len(seen) == len(states) == len(asked) == len(inertial_seen)
    for v in seen:
        np.testing.assert_array_equal(v, V_SCHEDULE)
    # The filter is asked with the report, and steps on it.
    reported = link.velocity().velocity_ned_m_s
    for v in asked + inertial_seen:
        np.testing.assert_array_equal(v, reported)
    assert not np.array_equal(reported, V_SCHEDULE)
