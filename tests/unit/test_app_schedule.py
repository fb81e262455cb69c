"""When ``Companion.run`` steps: on a frame at once, else on a grid of the control period.

The loop runs against fakes on one fake monotonic clock: the bus's wait advances the clock to
the next scripted frame or by the whole timeout, the link's poll (the first thing a step
does) records the step's start and advances the clock by the step's duration (a slow step).
The expected start times are computed here from the period, never taken from the code.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import msgspec
import pytest

from companion.app import Companion
from companion.core.tick_grid import TickGrid
from companion.core.types import BearingFrame, Detection
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS
from tests.unit.test_app import Clock, FakeBus, FakeLink

T0 = 1000.0


@dataclass(frozen=True)
class Got:
    value: BearingFrame
    seq: int


class ScriptBus(FakeBus):
    """Frames at the scripted times of the clock; the wait returns the first one due, else
    times out (the clock moves by the whole timeout)."""

    def __init__(self, clock: Clock, frame_times: list[float], frame: BearingFrame) -> None:
        super().__init__()
        self.clock, self.pending, self.frame = clock, sorted(frame_times), frame
        self.seq = 0

    def wait_bearings(self, after_seq: int, timeout_s: float) -> Got | None:  # type: ignore[override]
        assert timeout_s >= 0.0
        if self.pending and self.pending[0] <= self.clock.t + timeout_s:
            self.clock.t = max(self.clock.t, self.pending.pop(0))
            self.seq += 1
            return Got(self.frame, self.seq)
        self.clock.t += timeout_s
        return None


class SlowLink(FakeLink):
    """Records each step's start (the poll's ``now``); a step takes ``duration(n)`` s."""

    def __init__(self, clock: Clock, duration: dict[int, float], default_s: float,
                 steps: int, app_ref: list[Companion]) -> None:
        super().__init__()
        self.clock, self.duration, self.default_s = clock, duration, default_s
        self.steps, self.app_ref = steps, app_ref
        self.starts: list[float] = []

    def poll(self, now_s: float) -> object:
        self.starts.append(now_s)
        self.clock.t += self.duration.get(len(self.starts) - 1, self.default_s)
        if len(self.starts) >= self.steps:
            self.app_ref[0].stop_requested.set()
        return super().poll(now_s)


def run(period_s: float, steps: int, step_s: float, slow: dict[int, float] | None = None,
        frames: list[float] | None = None) -> list[float]:
    """Step start times relative to the loop's start, in control periods."""
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    mission = world.mission
    mission = dataclasses.replace(mission, file=msgspec.structs.replace(
        mission.file, control=msgspec.structs.replace(mission.file.control,
                                                      rate_hz=1.0 / period_s)))
    assert mission.control.rate_hz == 1.0 / period_s
    clock = Clock()
    clock.t = T0
    ids, home = mission.landmark_ids, mission.home_bearings
    frame = BearingFrame(T0, tuple(Detection(i, b) for i, b in zip(ids, home, strict=True)))
    ref: list[Companion] = []
    link = SlowLink(clock, slow or {}, step_s, steps, ref)
    bus = ScriptBus(clock, [T0 + f * period_s for f in frames or []], frame)
    def sleep(seconds: float) -> None:
        clock.t += seconds

    app = Companion(mission, link, bus, mono=clock, wall=clock, sleep=sleep)
    ref.append(app)
    app.run()
    return [(t - T0) / period_s for t in link.starts[:steps]]


def test_a_slow_step_does_not_push_the_later_ones_back() -> None:
    # Each step takes 30 % of the period and no frame comes: the steps start on the grid
    # 0, T, 2T, ... (restarting the period after each step would give 0, 1.3T, 2.6T, ...).
    starts = run(0.02, 8, step_s=0.3 * 0.02)
    assert starts == pytest.approx([float(n) for n in range(8)], abs=1e-9)


def test_a_long_step_is_caught_up_on_the_grid_without_a_burst() -> None:
    # Step 2 takes 3.5 periods (2T -> 5.5T): the deadline 3T's step runs at once at 5.5T (4T
    # and 5T passed whole: skipped, not run back to back), then the original grid again.
    starts = run(0.02, 7, step_s=0.001, slow={2: 3.5 * 0.02})
    assert starts == pytest.approx([0.0, 1.0, 2.0, 5.5, 6.0, 7.0, 8.0], abs=1e-9)


def test_a_frame_steps_at_once_and_the_period_counts_from_that_step() -> None:
    # Frames at 2.4T and 5.1T: each is stepped on arrival, and the next predicted step
    # comes one period after the frame step's start (whatever the step took, here 0.3T).
    starts = run(0.02, 9, step_s=0.3 * 0.02, frames=[2.4, 5.1])
    assert starts == pytest.approx([0.0, 1.0, 2.0, 2.4, 3.4, 4.4, 5.1, 6.1, 7.1], abs=1e-9)


def test_a_frame_found_after_the_deadline_takes_the_deadline_s_place() -> None:
    # Step 0 takes 1.2T; a frame came at 0.5T. It is stepped at 1.2T, late for the deadline
    # T, so the grid goes on from T: the next steps at 2T and 3T (not 2.2T, 3.2T).
    starts = run(0.02, 4, step_s=0.001, slow={0: 1.2 * 0.02}, frames=[0.5])
    assert starts == pytest.approx([0.0, 1.2, 2.0, 3.0], abs=1e-9)


def test_grid_counts_the_periods_it_skips() -> None:
    grid = TickGrid(0.1, 10.0)
    grid.stepped(10.0, 10.01)  # on time: next at 10.1
    assert grid.deadline_s == pytest.approx(10.1)
    grid.stepped(10.1, 10.43)  # ends 3.3 periods on: 10.2 and 10.3 skipped, 10.4 at once
    assert grid.deadline_s == pytest.approx(10.4)
    assert grid.skipped == 2
    assert grid.timeout_s(10.43) == 0.0
    grid.stepped(10.95, 10.96)  # woke 5.5 periods late (a stall): stands for 10.9
    assert grid.deadline_s == pytest.approx(11.0)
    assert grid.skipped == 7
    grid.stepped(10.97, 10.98)  # a frame before the deadline: a new grid from it
    assert grid.deadline_s == pytest.approx(11.07)
    with pytest.raises(ValueError, match="period_s"):
        TickGrid(0.0, 0.0)
