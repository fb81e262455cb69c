"""The companion loop across a stall (SIGSTOP/SIGCONT) and a step of the wall clock (NTP).

Fake clocks: ``mono`` (the loop's timeouts) and ``wall`` (the bearing stamps) advance together
except where a test steps the wall clock alone. A stall advances both without running the
loop; the camera went on meanwhile, so its backlog (frames stamped during the stall) arrives
after it at once. The rule: no acceleration setpoint may come from a bearing older than
``timeouts.bearings_s`` (0.5 s), and after a clock step the companion flies on bearings of the
new time base, not on tracks extrapolated from the old one.
"""

from __future__ import annotations

import msgspec
import numpy as np

from companion.app import Companion
from companion.config import Mission
from companion.core.measurement import bearings_from
from companion.core.supervisor import State
from companion.core.types import BearingFrame, Detection, FloatArray
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS
from tests.unit.test_app import FakeBus, FakeLink

TICK_S = 0.02
STALE_S = 0.5  # the default mission's timeouts.bearings_s


class Clocks:
    """A monotonic and a wall clock; ``wall - mono`` changes only when a test steps it."""

    def __init__(self) -> None:
        self.t = 1000.0
        self.offset = 1.765e9

    def mono(self) -> float:
        return self.t

    def wall(self) -> float:
        return self.t + self.offset


class RecordingLink(FakeLink):
    """Records, for each acceleration sent, the wall time it left at."""

    def __init__(self, clocks: Clocks) -> None:
        super().__init__()
        self.clocks = clocks
        self.accel_at: list[float] = []
        self.stall_in_next_poll_s = 0.0

    def poll(self, now_s: float) -> object:
        # A stall inside the step (after its clocks were read, before the send).
        self.clocks.t += self.stall_in_next_poll_s
        self.stall_in_next_poll_s = 0.0
        return super().poll(now_s)

    def send_accel(self, accel_ned_m_s2: FloatArray) -> None:
        super().send_accel(accel_ned_m_s2)
        self.accel_at.append(self.clocks.wall())


WORLD = load_world(CONFIGS / "worlds" / "default.yaml")


def _setup(hold_s: float | None = None) -> tuple[Companion, Clocks, RecordingLink,
                                                  FloatArray, FloatArray, tuple[str, ...]]:
    world = WORLD
    mission: Mission = world.mission
    if hold_s is not None:
        # A tracker that keeps a landmark for 2 s without a measurement (a mission may say
        # so): only the stamp check then stands between a stale backlog and the setpoints.
        tracker = msgspec.structs.replace(mission.file.tracker, hold_s=hold_s)
        mission = Mission(**{**{f: getattr(mission, f) for f in mission.__dataclass_fields__},
                             "file": msgspec.structs.replace(mission.file, tracker=tracker)})
    clocks = Clocks()
    link = RecordingLink(clocks)
    app = Companion(mission, link, FakeBus(), mono=clocks.mono, wall=clocks.wall)
    start = bearings_from(world.start_m, world.landmarks_m)
    moved = bearings_from(world.start_m + np.array([-3.0, 2.0, 1.0]), world.landmarks_m)
    return app, clocks, link, start, moved, world.landmark_ids


def _frame(stamp: float, ids: tuple[str, ...], bearings: FloatArray) -> BearingFrame:
    return BearingFrame(stamp, tuple(Detection(i, b) for i, b in zip(ids, bearings, strict=True)))


def _fly(app: Companion, clocks: Clocks, ids: tuple[str, ...], bearings: FloatArray,
         seconds: float, stamp_lag_s: float = 0.02) -> list[State]:
    states = []
    for _ in range(round(seconds / TICK_S)):
        clocks.t += TICK_S
        app.ingest(_frame(clocks.wall() - stamp_lag_s, ids, bearings))
        states.append(app.step(new_frame=True).state)
    return states


def test_after_a_3_s_stall_the_backlog_of_stale_frames_does_not_fly() -> None:
    app, clocks, link, start, moved, ids = _setup(hold_s=2.0)
    assert State.HOMING in _fly(app, clocks, ids, start, 1.0)
    stall_start = clocks.wall()
    clocks.t += 3.0  # SIGSTOP ... SIGCONT
    link.accel_at.clear()
    newest: list[float] = []
    # The backlog: 90 frames of the stall, at 30 Hz, arriving now, several per tick.
    backlog = [stall_start + 0.0333 * k for k in range(1, 91)]
    states = []
    while backlog:
        clocks.t += TICK_S
        for stamp in backlog[:6]:
            app.ingest(_frame(stamp, ids, moved))
            newest.append(stamp)
        del backlog[:6]
        sent = len(link.accel_at)
        states.append(app.step(new_frame=True).state)
        if len(link.accel_at) > sent:
            # An acceleration left: the newest frame it could be based on is fresh.
            assert link.accel_at[-1] - max(newest) <= STALE_S
    assert State.HOLD in states  # it noticed the stale bearings ...
    assert app.stamps.stale > 0
    states = _fly(app, clocks, ids, moved, 2.0)  # ... and re-acquires on fresh ones
    assert states[-1] is State.HOMING


def test_a_stall_between_the_decision_and_the_send_brakes_instead() -> None:
    app, clocks, link, start, _, ids = _setup()
    assert _fly(app, clocks, ids, start, 1.0)[-1] is State.HOMING
    sent = len(link.accel_at)
    clocks.t += TICK_S
    app.ingest(_frame(clocks.wall() - 0.02, ids, start))
    link.stall_in_next_poll_s = 3.0  # stopped inside the step, after it read its clocks
    before = len(link.sent)
    app.step(new_frame=True)
    assert len(link.accel_at) == sent and "stop" in link.sent[before:]
    assert _fly(app, clocks, ids, start, 1.0)[-1] is State.HOMING


def test_a_stall_with_nothing_after_it_holds() -> None:
    app, clocks, link, start, _, ids = _setup()
    assert _fly(app, clocks, ids, start, 1.0)[-1] is State.HOMING
    clocks.t += 3.0
    sent, before = len(link.accel_at), len(link.sent)
    clocks.t += TICK_S
    assert app.step().state is State.HOLD
    assert len(link.accel_at) == sent and "stop" in link.sent[before:]


def _angle_deg(a: FloatArray, b: FloatArray) -> float:
    return float(np.degrees(np.arccos(np.clip(np.sum(a * b, axis=1), -1.0, 1.0))).max())


def test_a_wall_clock_step_back_of_60_s_re_acquires_on_the_new_stamps() -> None:
    app, clocks, _, start, moved, ids = _setup()
    assert _fly(app, clocks, ids, start, 1.0)[-1] is State.HOMING
    in_flight = clocks.wall() - 0.01  # stamped before the step, delivered after it
    clocks.offset -= 60.0  # NTP steps the clock back; the camera's clock too
    clocks.t += TICK_S
    app.ingest(_frame(in_flight, ids, start))  # now 60 s in the future
    app.step(new_frame=True)
    states = _fly(app, clocks, ids, moved, 1.0)
    assert states[-1] is State.HOMING
    # Flying on the frames after the step: the tracks are the new bearings, not the old
    # tracks extrapolated 60 s backwards (nor frozen: frames older than the newest were
    # ignored whole until the wall clock caught up with the old stamps).
    est = app.tracker.estimate(clocks.wall())
    assert est.landmark_ids == ids
    assert _angle_deg(est.bearings_ned, moved) < 0.5 < _angle_deg(start, moved)
    assert app.stamps.steps == 1 and app.stamps.future >= 1


def test_a_wall_clock_step_forward_of_60_s_drops_the_old_frames_and_re_acquires() -> None:
    app, clocks, link, start, moved, ids = _setup()
    assert _fly(app, clocks, ids, start, 1.0)[-1] is State.HOMING
    in_flight = clocks.wall() - 0.01
    clocks.offset += 60.0
    sent = len(link.accel_at)
    clocks.t += TICK_S
    app.ingest(_frame(in_flight, ids, start))  # now 60 s old
    app.step(new_frame=True)
    assert len(link.accel_at) == sent  # not on the old tracks
    states = _fly(app, clocks, ids, moved, 1.0)
    assert states[-1] is State.HOMING
    est = app.tracker.estimate(clocks.wall())
    assert _angle_deg(est.bearings_ned, moved) < 0.5
    assert app.stamps.steps == 1 and app.stamps.stale >= 1


def test_a_future_stamped_frame_does_not_blind_the_tracker() -> None:
    # A frame stamped an hour ahead (a broken camera clock, a hostile peer) once made the
    # tracker ignore every frame for an hour while extrapolating backwards.
    app, clocks, _, start, moved, ids = _setup()
    assert _fly(app, clocks, ids, start, 1.0)[-1] is State.HOMING
    clocks.t += TICK_S
    assert not app.ingest(_frame(clocks.wall() + 3600.0, ids, start))
    _fly(app, clocks, ids, moved, 1.0)
    est = app.tracker.estimate(clocks.wall())
    assert _angle_deg(est.bearings_ned, moved) < 0.5
    assert app.stamps.future == 1 and app.stamps.steps == 0
