"""``homing fly`` with ``control.velocity_source: bearings_inertial``: the tick's wiring.

The filter's maths are tested in tests/unit/core/test_inertial_velocity.py and closed loop in
tests/closed_loop/test_inertial_velocity_closed_loop.py; here its velocity is pinned to a known
vector, and the test checks that the law damps on it, that the filter is told every
acceleration the tick sends (and a stop as none), that it is reset while not homing, and that
the status says which velocity is in use.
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
from tests.unit.test_app import Clock, FakeBus, _fly
from tests.unit.test_app_velocity_correction import VelocityLink

V_IN = np.array([0.12, -0.07, 0.03])


def _app(link: VelocityLink) -> tuple[Companion, Clock, FloatArray, tuple[str, ...],
                                      list[FloatArray | None], list[int]]:
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    m = world.mission
    control = msgspec.structs.replace(m.file.control, velocity_source="bearings_inertial",
                                      integral_time_s=0.0)
    mission = dataclasses.replace(m, file=msgspec.structs.replace(m.file, control=control))
    clock = Clock()
    app = Companion(mission, link, FakeBus(), mono=clock, wall=clock)
    assert app.inertial is not None
    commands: list[FloatArray | None] = []
    resets: list[int] = []

    def pinned(tracked: TrackedBearings, velocity: FloatArray) -> FloatArray:
        return V_IN.copy()

    app.inertial.step = pinned  # type: ignore[method-assign]
    app.inertial.command = lambda a: commands.append(None if a is None else np.array(a))  # type: ignore[method-assign]
    app.inertial.reset = lambda: resets.append(1)  # type: ignore[method-assign]
    from companion.core.measurement import bearings_from  # noqa: PLC0415

    return (app, clock, bearings_from(world.start_m, world.landmarks_m), world.landmark_ids,
            commands, resets)


def test_the_law_damps_on_the_filter_s_velocity_and_the_filter_hears_each_command() -> None:
    link = VelocityLink()
    app, clock, bearings, ids, commands, _ = _app(link)
    states = _fly(app, clock, bearings, ids, 1.0)
    hs = app.last_step
    assert hs is not None and hs.field is not None and link.accels
    g = app.law.params.gains
    # a = K f - c v_in (the link reports a still vehicle: the report is not what is damped).
    expect = g.accel_gain * hs.field.f - g.damping_per_s * V_IN
    norm = float(np.linalg.norm(expect))
    if norm > g.max_accel_m_s2:
        expect = expect * g.max_accel_m_s2 / norm
    np.testing.assert_allclose(link.accels[-1], expect, atol=1e-9)
    # One command a tick: each acceleration sent, None where none was.
    assert len(commands) == len(states)
    sent = [c for c in commands if c is not None]
    assert len(sent) == len(link.accels)
    np.testing.assert_array_equal(sent[-1], link.accels[-1])
    # The status names the velocity in use: the (unpinned) filter never ran, so the report.
    assert app.bus.status  # type: ignore[attr-defined]
    assert app.bus.status[-1].extra["velocity_source"].startswith("reported")  # type: ignore[attr-defined]


def test_it_is_reset_while_not_homing() -> None:
    link = VelocityLink()
    link.status.mode = "LOITER"  # the pilot has it: WAIT_MODE
    app, clock, bearings, ids, commands, resets = _app(link)
    states = _fly(app, clock, bearings, ids, 0.5)
    assert State.HOMING not in states
    assert len(resets) == len(states)
    assert not link.accels and all(c is None for c in commands)


def _at_home(sigmas: float, speed_m_s: float, sigma_m_s: float) -> list[State]:
    """The companion held at home for 3 s with the filter running, settled, reading
    ``speed_m_s`` with ``sigma_m_s`` of 1-sigma; arrival.speed_sigmas = ``sigmas``; the states."""
    link = VelocityLink()
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    m = world.mission
    control = msgspec.structs.replace(m.file.control, velocity_source="bearings_inertial")
    arrival = msgspec.structs.replace(m.file.arrival, speed_sigmas=sigmas)
    mission = dataclasses.replace(m, file=msgspec.structs.replace(m.file, control=control,
                                                                  arrival=arrival))
    clock = Clock()
    app = Companion(mission, link, FakeBus(), mono=clock, wall=clock)
    assert app.inertial is not None
    filt = app.inertial.filter
    v = np.array([speed_m_s, 0.0, 0.0])
    app.inertial.step = lambda tracked, velocity: v.copy()  # type: ignore[method-assign]
    app.inertial.arrival_velocity = lambda reported: v.copy()  # type: ignore[method-assign]
    command = filt.command

    def running(accel_m_s2: FloatArray, sent: np.ndarray | bool) -> None:
        command(accel_m_s2, sent)
        filt.on = np.asarray(True)  # the filter runs throughout

    filt.command = running  # type: ignore[method-assign]
    filt.on = np.asarray(True)
    filt.velocity_sigma = lambda: np.asarray(sigma_m_s)  # type: ignore[method-assign]
    from companion.core.measurement import bearings_from  # noqa: PLC0415

    return _fly(app, clock, bearings_from(world.home_m, world.landmarks_m), world.landmark_ids,
                3.0)


def test_arrival_speed_sigmas_reads_the_filter_s_sigma_at_every_tick() -> None:
    """At home, the filter reading 0.15 m/s with 0.07 m/s of 1-sigma: declared without the
    margin (0.15 < 0.2) and with half a sigma (0.185), not with one (0.22): the tick passes
    the filter's own sigma to the every-tick speed (mission arrival.speed_sigmas)."""
    assert State.ARRIVED in _at_home(0.0, 0.15, 0.07)
    assert State.ARRIVED in _at_home(0.5, 0.15, 0.07)
    assert State.ARRIVED not in _at_home(1.0, 0.15, 0.07)
    assert State.HOMING in _at_home(1.0, 0.15, 0.07)
