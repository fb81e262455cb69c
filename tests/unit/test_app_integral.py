"""The law's integral is forgotten whenever the companion is not homing (issue 21).

Near home the integral of the field winds (it removes the offset a biased velocity estimate
leaves). While the pilot has the vehicle (WAIT_MODE) or the companion holds (HOLD, e.g. on a
stale velocity) the law still runs every tick, so an integral that were kept would go on
winding on bearings the vehicle is not flying by, and the first HOMING tick would carry it: a
lurch when the pilot hands back near home. The first HOMING tick after either must carry none.
The vehicle here stands still 0.4 m from home (the fakes' bearings do not change).
"""

from __future__ import annotations

import math

import numpy as np

from companion.app import Companion
from companion.core.measurement import bearings_from
from companion.core.supervisor import State
from companion.core.types import BearingFrame, Detection
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS
from tests.unit.test_app import Clock, FakeBus, FakeLink


class StaleLink(FakeLink):
    """FakeLink whose velocity report can be made stale."""

    stale = False

    def velocity_age_s(self, now_s: float) -> float:
        return 10.0 if self.stale else 0.0


def _near_home(link: FakeLink) -> tuple[Companion, Clock, list[Detection]]:
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    clock = Clock()
    app = Companion(world.mission, link, FakeBus(), mono=clock, wall=clock)
    at = world.home_m + np.array([0.4, 0.0, 0.0])
    dets = [Detection(i, b) for i, b in zip(world.landmark_ids, bearings_from(at,
                                                                             world.landmarks_m),
                                            strict=True)]
    return app, clock, dets


def _tick(app: Companion, clock: Clock, dets: list[Detection]) -> State:
    clock.t += 0.02
    app.ingest(BearingFrame(clock.t, tuple(dets)))
    return app.step(new_frame=True).state


def _integral_norm(app: Companion) -> float:
    hs = app.last_step
    assert hs is not None and hs.integral_accel_m_s2 is not None
    return math.sqrt(float(hs.integral_accel_m_s2 @ hs.integral_accel_m_s2))


def _wind_up(app: Companion, clock: Clock, dets: list[Detection]) -> None:
    """Home for 5 s 0.4 m off home: the integral winds (measured: 0.090 m/s^2; without the
    reset the first HOMING tick after 5 s away carried 0.181 m/s^2, after a 2 s HOLD 0.126)."""
    states = [_tick(app, clock, dets) for _ in range(250)]
    assert states[-1] is State.HOMING and State.ARRIVED not in states
    assert _integral_norm(app) > 0.02


def test_a_pilot_take_over_near_home_hands_back_with_no_integral() -> None:
    link = FakeLink()
    app, clock, dets = _near_home(link)
    _wind_up(app, clock, dets)
    link.status.mode = "LOITER"  # the pilot takes over for 5 s
    away = [_tick(app, clock, dets) for _ in range(250)]
    assert set(away) == {State.WAIT_MODE}
    link.status.mode = "GUIDED"  # and hands back
    assert _tick(app, clock, dets) is State.HOMING
    # The first HOMING tick's command: no integral (kept, it would carry 5 s more of winding).
    assert _integral_norm(app) == 0.0


def test_a_hold_for_a_stale_velocity_resumes_with_no_integral() -> None:
    link = StaleLink()
    app, clock, dets = _near_home(link)
    _wind_up(app, clock, dets)
    link.stale = True
    held = [_tick(app, clock, dets) for _ in range(100)]
    assert set(held) == {State.HOLD}
    link.stale = False
    assert _tick(app, clock, dets) is State.HOMING
    assert _integral_norm(app) == 0.0
