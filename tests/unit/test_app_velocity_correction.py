"""``homing fly`` with ``control.velocity_correction: bearings``: what the tick sends.

The correction's maths are tested in tests/unit/core/test_velocity_correction.py and closed
loop in tests/closed_loop/test_velocity_correction_closed_loop.py; here its estimate is pinned
to a known vector, and the test checks the tick's wiring: velocity setpoints carry the
reference plus the estimate, acceleration setpoints damp on the reported velocity minus it,
and the estimate is forgotten when the companion stops homing.
"""

from __future__ import annotations

import dataclasses

import msgspec
import numpy as np

from companion.app import Companion
from companion.core.supervisor import State
from companion.core.types import FloatArray, TrackedBearings
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS
from tests.unit.test_app import Clock, FakeBus, FakeLink, _fly

N_HAT = np.array([0.12, -0.07, 0.03])


@dataclasses.dataclass
class VelocityLink(FakeLink):
    velocities: list[FloatArray] = dataclasses.field(default_factory=list)
    accels: list[FloatArray] = dataclasses.field(default_factory=list)

    def send_velocity(self, velocity_ned_m_s: FloatArray, accel_ned_m_s2: FloatArray) -> None:
        self.velocities.append(np.array(velocity_ned_m_s))
        self.sent.append("velocity")

    def send_accel(self, accel_ned_m_s2: FloatArray) -> None:
        self.accels.append(np.array(accel_ned_m_s2))
        self.sent.append("accel")


def _app(setpoint: str, link: FakeLink) -> tuple[Companion, Clock, FloatArray, tuple[str, ...]]:
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    m = world.mission
    control = msgspec.structs.replace(m.file.control, velocity_correction="bearings",
                                      integral_time_s=0.0)
    mavlink = msgspec.structs.replace(m.file.mavlink, setpoint=setpoint)
    mission = dataclasses.replace(m, file=msgspec.structs.replace(m.file, control=control,
                                                                   mavlink=mavlink))
    clock = Clock()
    app = Companion(mission, link, FakeBus(), mono=clock, wall=clock)
    assert app.correction is not None
    resets: list[int] = []

    def pinned(tracked: TrackedBearings, velocity: FloatArray) -> FloatArray:
        return N_HAT.copy()

    app.correction.step = pinned  # type: ignore[method-assign]
    app.correction.reset = lambda: resets.append(1)  # type: ignore[method-assign]
    app.resets = resets  # type: ignore[attr-defined]
    from companion.core.measurement import bearings_from  # noqa: PLC0415

    return app, clock, bearings_from(world.start_m, world.landmarks_m), world.landmark_ids


def test_velocity_setpoints_carry_the_reference_plus_the_estimate() -> None:
    link = VelocityLink()
    app, clock, bearings, ids = _app("velocity", link)
    _fly(app, clock, bearings, ids, 1.0)
    assert link.velocities
    assert app.vref.velocity_m_s is not None
    # The last setpoint: the law's own reference (integrated from 0: the link reports a
    # still vehicle) plus the estimate.
    np.testing.assert_allclose(link.velocities[-1], app.vref.velocity_m_s + N_HAT, atol=1e-12)


def test_acceleration_setpoints_damp_on_the_corrected_velocity() -> None:
    link = VelocityLink()
    app, clock, bearings, ids = _app("accel", link)
    _fly(app, clock, bearings, ids, 1.0)
    hs = app.last_step
    assert hs is not None and hs.field is not None and link.accels
    g = app.law.params.gains
    # a = K f - c (v - n_hat) with the reported v = 0 (below the clamps).
    expect = g.accel_gain * hs.field.f + g.damping_per_s * N_HAT
    if np.linalg.norm(expect) <= g.max_accel_m_s2:
        np.testing.assert_allclose(link.accels[-1], expect, atol=1e-9)
    else:
        np.testing.assert_allclose(link.accels[-1],
                                   expect * g.max_accel_m_s2 / np.linalg.norm(expect), atol=1e-9)


def test_the_estimate_is_forgotten_while_not_homing() -> None:
    link = VelocityLink()
    link.status.mode = "LOITER"  # the pilot has it: WAIT_MODE
    app, clock, bearings, ids = _app("velocity", link)
    states = _fly(app, clock, bearings, ids, 0.5)
    assert State.HOMING not in states
    assert len(app.resets) == len(states)  # type: ignore[attr-defined]
    assert not link.velocities
