"""What `homing fly` tells the people watching (issue 20): landmark ids the mission does not
know and mission ids missing while others are seen, once per id and state; what it waits for;
the in-flight status line."""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import pytest

from companion.app import Companion
from companion.core.measurement import bearings_from
from companion.core.types import BearingFrame, Detection
from companion.flightlog import FlightLog
from companion.flywatch import LandmarkWatch, Narrator, Situation
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS
from tests.unit.test_app import Clock, FakeBus, FakeLink, Status


def _kinds(events: list) -> list[tuple[str, str]]:  # type: ignore[type-arg]
    return [(e.kind, e.landmark_id) for e in events]


def test_an_id_the_mission_does_not_know_is_reported_once() -> None:
    watch = LandmarkWatch(("A", "B", "D"), missing_after_s=3.0)
    events = []
    for n in range(100):
        watch.observe(("A", "B", "C"), n * 0.1)
        events += watch.check(n * 0.1)
    assert ("unknown", "C") in _kinds(events)
    assert _kinds(events).count(("unknown", "C")) == 1
    assert watch.status()["unknown"] == ["C"]


def test_a_mission_id_unseen_while_others_are_is_missing_after_the_timeout_then_back() -> None:
    watch = LandmarkWatch(("A", "B", "D"), missing_after_s=3.0)
    seen: list[tuple[float, tuple[str, str]]] = []
    for n in range(101):  # 10 s of A and B only
        t = n * 0.1
        watch.observe(("A", "B"), t)
        seen += [(t, k) for k in _kinds(watch.check(t))]
    assert [k for _, k in seen] == [("missing", "D")]
    assert 3.0 < seen[0][0] <= 3.2  # not before the timeout, and at once after it
    assert watch.status()["missing"] == ["D"]
    watch.observe(("A", "B", "D"), 10.1)
    assert _kinds(watch.check(10.1)) == [("back", "D")]
    assert watch.status()["missing"] == []
    for n in range(10):
        watch.observe(("A", "B", "D"), 10.2 + n * 0.1)
        assert watch.check(10.2 + n * 0.1) == []


def test_nothing_is_missing_when_no_landmark_is_seen_at_all() -> None:
    # A camera that is off, or all landmarks out of view: that is the bearing timeout's
    # business (HOLD), not one warning per landmark.
    watch = LandmarkWatch(("A", "B", "C"), missing_after_s=1.0)
    assert watch.check(100.0) == []
    watch.observe(("A", "B", "C"), 100.0)
    assert watch.check(110.0) == []


def _situation(**kw: object) -> Situation:
    base = dict(now_s=0.0, state="WAIT_LINK", mavlink_url="udpin:127.0.0.1:14550",
                heartbeat=False, mode=None, armed=False, control_mode="GUIDED",
                bearings_key="homing/bearings", zenoh_endpoints="zenoh peer connecting to "
                "tcp/127.0.0.1:7447", bearings_age_s=math.inf, visible=(), landmarks=3,
                angle_to_home_deg=None, speed_m_s=0.0, accel_m_s2=0.0, setpoints=0)
    base.update(kw)
    return Situation(**base)  # type: ignore[arg-type]


def test_the_waiting_line_says_what_for_every_few_seconds() -> None:
    narrator = Narrator(0.0)
    lines = [(t / 10, narrator.line(_situation(now_s=t / 10))) for t in range(121)]
    said = [(t, line) for t, line in lines if line is not None]
    assert [t for t, _ in said] == [5.0, 10.0]
    line = said[0][1]
    assert line is not None
    assert "heartbeat on udpin:127.0.0.1:14550" in line
    assert "bearings on homing/bearings from zenoh peer connecting to tcp/127.0.0.1:7447" in line
    mode = narrator.line(_situation(now_s=15.0, state="WAIT_MODE", heartbeat=True,
                                    mode="LOITER", bearings_age_s=0.1))
    assert mode is not None and "select GUIDED" in mode and "LOITER" in mode
    assert "heartbeat" not in mode and "bearings" not in mode


def test_the_flight_status_line_comes_every_2_s() -> None:
    narrator = Narrator(0.0)
    said = [t / 50 for t in range(301)
            if narrator.line(_situation(now_s=t / 50, state="HOMING", heartbeat=True,
                                        mode="GUIDED", armed=True, bearings_age_s=0.0,
                                        visible=("A", "B"), angle_to_home_deg=12.0)) is not None]
    assert said == [0.0, 2.0, 4.0, 6.0]


def test_asking_only_when_due_gives_the_same_lines() -> None:
    # The app builds a Situation only when due() says so (not on every 50 Hz tick).
    every, when_due = Narrator(0.0), Narrator(0.0)
    said_every, said_due = [], []
    for n in range(1500):
        t = n / 50
        state = "WAIT_LINK" if t < 12 else "WAIT_MODE" if t < 17 else "HOMING"
        s = _situation(now_s=t, state=state, heartbeat=t >= 12)
        if every.line(s) is not None:
            said_every.append(t)
        if when_due.due(t, state) and when_due.line(s) is not None:
            said_due.append(t)
    assert said_due == said_every
    assert said_every[:3] == [5.0, 10.0, 15.0] and said_every[3] == 17.0


def test_the_flight_line_says_when_it_holds_for_bearings() -> None:
    line = Narrator(0.0).line(_situation(state="HOLD", heartbeat=True, mode="GUIDED", armed=True,
                                         bearings_age_s=4.2))
    assert line is not None and line.startswith("HOLD: 0/3 landmarks")
    assert line.endswith("waiting for bearings on homing/bearings from zenoh peer connecting to "
                         "tcp/127.0.0.1:7447 (last 4 s ago)")


def test_the_companion_warns_tells_the_pilot_logs_and_reports_unknown_and_missing_ids(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    world = load_world(CONFIGS / "worlds" / "default.yaml")  # landmarks A, B, C
    link = FakeLink(status=Status())
    bus = FakeBus()
    clock = Clock()
    log = FlightLog(tmp_path / "f.jsonl")
    app = Companion(world.mission, link, bus, mono=clock, wall=clock, flight_log=log)
    u = bearings_from(world.start_m, world.landmarks_m)
    with caplog.at_level(logging.WARNING, logger="homing.fly"):
        for _ in range(300):  # 6 s: the camera reports A, B and an X the mission lacks
            clock.t += 0.02
            app.ingest(BearingFrame(clock.t, (Detection("A", u[0]), Detection("B", u[1]),
                                              Detection("X", u[2]))))
            app.step(new_frame=True)
    log.close()
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert sum("'X'" in w and "does not list" in w for w in warnings) == 1
    assert sum("'C'" in w and "not seen" in w for w in warnings) == 1
    assert link.texts.count("homing: landmark X unknown id") == 1
    assert link.texts.count("homing: landmark C missing") == 1
    assert bus.status[-1].extra["landmarks"] == {"unknown": ["X"], "missing": ["C"]}
    events = [json.loads(x) for x in (tmp_path / "f.jsonl").read_text().splitlines()]
    marks = [(e["state"], e["id"]) for e in events
             if e["kind"] == "event" and e["event"] == "landmark"]
    assert marks == [("unknown", "X"), ("missing", "C")]


class _PlainWatch:
    """The landmark watch's rule as written in its docstring, checked in full at every call
    (the oracle for the early return of :meth:`LandmarkWatch.check`)."""

    def __init__(self, ids: tuple[str, ...], limit: float) -> None:
        self.ids, self.limit = ids, limit
        self.last: dict[str, float] = {}
        self.first: float | None = None
        self.missing: set[str] = set()
        self.pending: list[tuple[str, str]] = []

    def observe(self, seen: tuple[str, ...], now: float) -> None:
        for lid in seen:
            if lid in self.ids:
                self.last[lid] = now
                self.first = now if self.first is None else self.first
                if lid in self.missing:
                    self.missing.discard(lid)
                    self.pending.append(("back", lid))

    def check(self, now: float) -> list[tuple[str, str]]:
        out, self.pending = self.pending, []
        if self.first is None:
            return out
        others = [lid for lid, t in self.last.items() if now - t <= self.limit]
        for lid in self.ids:
            if lid not in self.missing:
                silent = now - max(self.last.get(lid, -math.inf), self.first)
                if silent > self.limit and any(o != lid for o in others):
                    self.missing.add(lid)
                    out.append(("missing", lid))
        return out


@pytest.mark.parametrize("seed", range(6))
def test_the_watch_reports_what_a_full_check_every_tick_reports(seed: int) -> None:
    """Random sightings (ids dropping out for a while, all of them at times, the clock going
    back once): the same events at the same ticks as the rule checked in full every tick."""
    import random  # noqa: PLC0415

    rng = random.Random(seed)
    ids = ("A", "B", "C", "D")
    watch, plain = LandmarkWatch(ids, missing_after_s=0.5), _PlainWatch(ids, 0.5)
    hidden: dict[str, float] = {}
    t, got, want = 0.0, [], []
    for n in range(3000):
        t += 0.02 if n != 1500 else -0.3  # one step back of a caller's clock
        for lid in ids:
            if lid not in hidden and rng.random() < 0.004:
                hidden[lid] = t + rng.uniform(0.1, 1.5)
        hidden = {lid: until for lid, until in hidden.items() if until > t}
        if n % 3 != 2 and rng.random() > 0.02:  # frames at about 2 ticks of 3, some lost
            seen = tuple(lid for lid in ids if lid not in hidden)
            watch.observe(seen, t)
            plain.observe(seen, t)
        got += [(n, *e) for e in _kinds(watch.check(t))]
        want += [(n, *e) for e in plain.check(t)]
    assert got == want
    assert any(kind == "missing" for _, kind, _ in want)  # the test saw the rule fire
