"""``homing fly --repeat``: one companion process, many homing runs (Companion.run with fakes).

The vehicle sits at home (the bearings are the home bearings, the velocity zero), so every
homing declares arrival after the arrival window; the fake autopilot takes the hand-over
(LOITER) and a scripted pilot selects GUIDED again. Time is the fakes' clock.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from companion.app import Companion
from companion.core.types import BearingFrame, Detection
from companion.protocol.mavlink_events import Intent
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS
from tests.unit.test_app import Clock, FakeBus, FakeLink


@dataclass(frozen=True)
class Got:
    value: BearingFrame
    seq: int


class HomeBus(FakeBus):
    """Frames of the home bearings at 50 Hz of the clock; ``script(t)`` runs each frame."""

    def __init__(self, clock: Clock, frame: Callable[[float], BearingFrame],
                 script: Callable[[float], None]) -> None:
        super().__init__()
        self.clock, self.frame, self.script = clock, frame, script
        self.seq = 0

    def wait_bearings(self, after_seq: int, timeout_s: float) -> Got:  # type: ignore[override]
        self.clock.t += 0.02
        assert self.clock.t < 1300.0, "the companion never finished"
        self.seq += 1
        self.script(self.clock.t)
        return Got(self.frame(self.clock.t), self.seq)


class HandoverLink(FakeLink):
    """The autopilot takes the hand-over at once (LOITER) when ``takes`` is set."""

    def __init__(self, takes: bool = True) -> None:
        super().__init__()
        self.takes = takes

    def request(self, intent: Intent) -> None:
        super().request(intent)
        if self.takes:
            self.status.mode = "LOITER"


def _rig(link: HandoverLink, script: Callable[[Companion, float], None],
         repeat: bool = True) -> Companion:
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    clock = Clock()
    ids, home = world.mission.landmark_ids, world.mission.home_bearings

    def frame(t: float) -> BearingFrame:
        return BearingFrame(t, tuple(Detection(i, b) for i, b in zip(ids, home, strict=True)))

    def sleep(seconds: float) -> None:
        clock.t += seconds

    app: Companion | None = None

    def run_script(t: float) -> None:
        assert app is not None
        script(app, t)

    app = Companion(world.mission, link, HomeBus(clock, frame, run_script), mono=clock,
                    wall=clock, sleep=sleep, repeat=repeat)
    return app


def test_repeat_homes_again_after_each_take_back_in_one_process() -> None:
    link = HandoverLink()
    takebacks: list[float] = []

    def pilot(app: Companion, t: float) -> None:
        if link.status.mode == "LOITER" and (not takebacks or t - takebacks[-1] > 5.0):
            takebacks.append(t)
            link.status.mode = "GUIDED"  # the pilot takes the vehicle back
        if app.arrivals >= 3 and app.supervisor.state.value == "WAIT_MODE":
            app.stop_requested.set()  # the third hand-over done

    app = _rig(link, pilot)
    assert app.run() == 0
    assert app.arrivals == 3
    assert link.requests == ["hold", "hold", "hold"]  # one hand-over per homing run
    assert len(takebacks) >= 2


def test_without_repeat_the_first_hand_over_ends_the_process() -> None:
    link = HandoverLink()

    def pilot(app: Companion, t: float) -> None:
        link.status.mode = "GUIDED" if link.status.mode == "LOITER" else link.status.mode

    app = _rig(link, pilot, repeat=False)
    assert app.run() == 0
    assert app.arrivals == 1


def test_a_hand_over_the_autopilot_did_not_take_starts_no_second_homing() -> None:
    link = HandoverLink(takes=False)  # stays in GUIDED after the hold request
    after_rearm: list[str] = []

    def watch(app: Companion, t: float) -> None:
        state = app.supervisor.state.value
        if app.arrivals >= 1 and not app.stop_requested.is_set() and (after_rearm
                                                                       or state == "WAIT_MODE"):
            after_rearm.append(state)
        if app.arrivals >= 1 and t > 1030.0:
            app.stop_requested.set()

    app = _rig(link, watch)
    assert app.run() == 0
    assert app.arrivals == 1  # re-armed, but it waited for the mode to leave and come back
    assert after_rearm and set(after_rearm) == {"WAIT_MODE"}
