"""The stop after an arrival declared on the inertial velocity (``control.velocity_source:
bearings_inertial``): a velocity setpoint of the report's error, so that the autopilot's
velocity loop holds the vehicle still instead of flying it at minus that error until the
hand-over is confirmed (companion.core.arrival_stop).

The filter's velocity is pinned to a small vector (the vehicle creeping at home) while the
autopilot reports it plus a known error: the stop must carry that error, the ARRIVED state must
end as soon as the vehicle is still by that stop (not after the 2 s cap on the biased report),
and the last setpoint before the hand-over must be a velocity, never an acceleration.
"""

from __future__ import annotations

import dataclasses

import msgspec
import numpy as np

from companion.app import Companion
from companion.core.arrival_stop import MAX_STOP_VELOCITY_M_S, stop_speed, stop_velocity
from companion.core.measurement import bearings_from
from companion.core.supervisor import State
from companion.core.types import FloatArray, TrackedBearings, VelocityReport
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS
from tests.unit.test_app import Clock, FakeBus, _fly
from tests.unit.test_app_velocity_correction import VelocityLink

V_IN = np.array([0.03, -0.02, 0.01])  # the filter's velocity: still by any test (0.037 m/s)
ERROR = np.array([0.25, 0.30, -0.10])  # the report's error (0.40 m/s: not still by the report)


@dataclasses.dataclass
class BiasedLink(VelocityLink):
    error: FloatArray = dataclasses.field(default_factory=ERROR.copy)

    def velocity(self) -> VelocityReport | None:
        return VelocityReport(self.now_s, V_IN + self.error)


def _fly_home(inertial: bool) -> tuple[BiasedLink, list[State]]:
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    m = world.mission
    control = msgspec.structs.replace(
        m.file.control, integral_time_s=0.0,
        velocity_source="bearings_inertial" if inertial else m.file.control.velocity_source)
    mission = dataclasses.replace(m, file=msgspec.structs.replace(m.file, control=control))
    clock = Clock()
    link = BiasedLink() if inertial else BiasedLink(error=np.zeros(3))  # else: arrives
    app = Companion(mission, link, FakeBus(), mono=clock, wall=clock)
    if inertial:
        assert app.inertial is not None

        def pinned(tracked: TrackedBearings, velocity: FloatArray) -> FloatArray:
            return V_IN.copy()

        app.inertial.step = pinned  # type: ignore[method-assign]
        app.inertial.arrival_velocity = lambda reported: V_IN.copy()  # type: ignore[method-assign]
        # the filter runs throughout (the arrival test's every-tick clause reads it: a tick
        # where it does not run is never still, companion.core.arrival.inertial_tick_speed)
        filt = app.inertial.filter
        command = filt.command

        def running(accel_m_s2: FloatArray, sent: np.ndarray | bool) -> None:
            command(accel_m_s2, sent)
            filt.on = np.asarray(True)

        filt.command = running  # type: ignore[method-assign]
        filt.on = np.asarray(True)
    home = bearings_from(world.home_m, world.landmarks_m)  # the vehicle at home
    return link, _fly(app, clock, home, world.landmark_ids, 6.0)


def test_the_stop_carries_the_report_s_error_and_the_hand_over_follows_at_once() -> None:
    link, states = _fly_home(inertial=True)
    assert State.ARRIVED in states and states[-1] is State.DONE
    # ARRIVED ends on the tick after the declaration: the vehicle is still by the stop
    # (|V_IN| < 0.1 m/s) although the report reads 0.40 m/s (without the fix: the 2 s cap).
    assert states.count(State.ARRIVED) <= 2
    # The stops sent in ARRIVED (after the last acceleration): velocity setpoints of the
    # report's error, and no zero stop.
    after = link.sent[len(link.sent) - link.sent[::-1].index("accel"):]
    assert "velocity" in after and "stop" not in after
    for v in link.velocities:
        np.testing.assert_allclose(v, ERROR, atol=1e-12)
    assert link.sent[-1] == "velocity"  # never an acceleration left behind


def test_without_the_filter_the_stop_is_the_zero_velocity_one() -> None:
    link, states = _fly_home(inertial=False)  # the report true (still): it arrives
    assert State.ARRIVED in states and states[-1] is State.DONE
    assert not link.velocities and "stop" in link.sent and link.sent[-1] == "stop"


def test_the_stop_velocity_is_bounded_and_zero_on_a_non_finite_input() -> None:
    big = stop_velocity(np.array([3.0, 4.0, 0.0]), np.zeros(3))  # 5 m/s error
    np.testing.assert_allclose(big, np.array([0.6, 0.8, 0.0]) * MAX_STOP_VELOCITY_M_S)
    np.testing.assert_array_equal(stop_velocity(np.array([np.nan, 0, 0]), np.zeros(3)),
                                  np.zeros(3))
    assert abs(stop_speed(V_IN + ERROR, ERROR) - float(np.linalg.norm(V_IN))) < 1e-12
