"""The companion loop (companion.app.Companion) with hand-written fakes of the link and the bus.

Time is the fakes' clock: every step is driven by the test, no socket and no sleep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from companion.app import Companion
from companion.core.measurement import bearings_from
from companion.core.supervisor import State
from companion.core.types import BearingFrame, Detection, FloatArray, VelocityReport
from companion.errors import LocalProtocolError
from companion.protocol.bearing_codec import StatusMessage
from companion.protocol.mavlink_events import Intent
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS


@dataclass
class Status:
    mode: str = "GUIDED"
    armed: bool = True


@dataclass
class FakeLink:
    """A link whose autopilot is alive, armed, in GUIDED and still; optionally failing sends."""

    fail_accel: bool = False
    fail_request: bool = False
    status: Status = field(default_factory=Status)
    setpoints_sent: int = 0
    frames_rejected: int = 0
    bytes_discarded: int = 0
    stale_bytes: int = 0
    sent: list[str] = field(default_factory=list)
    texts: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    now_s: float = 0.0

    def poll(self, now_s: float) -> object:
        self.now_s = now_s
        return []

    def autopilot_alive(self, now_s: float, timeout_s: float = 3.0) -> bool:
        return True

    def velocity(self) -> VelocityReport | None:
        return VelocityReport(self.now_s, np.zeros(3))

    def velocity_age_s(self, now_s: float) -> float:
        return 0.0

    def send_accel(self, accel_ned_m_s2: FloatArray) -> None:
        if self.fail_accel:
            raise LocalProtocolError("cannot encode SET_POSITION_TARGET_LOCAL_NED: test")
        self.sent.append("accel")

    def send_stop(self) -> None:
        self.sent.append("stop")

    def heading_rad(self, now_s: float) -> float | None:
        return None  # no ATTITUDE: the gimbal aims at the axis (its yaw held at the nadir)

    def send_gimbal(self, pitch_rad: float, yaw_rad: float) -> None:
        self.sent.append("gimbal")

    def send_statustext(self, text: str) -> None:
        self.texts.append(text)

    def request(self, intent: Intent) -> None:
        if self.fail_request:
            raise LocalProtocolError(f"unknown mode for {intent}: test")
        self.requests.append(intent)


class FakeBus:
    bearings_rejected = 0
    bearings_oversized = 0
    zenoh_refused = 0

    def __init__(self) -> None:
        self.status: list[StatusMessage] = []

    def wait_bearings(self, after_seq: int, timeout_s: float) -> None:
        return None

    def publish_status(self, status: StatusMessage) -> None:
        self.status.append(status)


class Clock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def _companion(link: FakeLink) -> tuple[Companion, Clock, FloatArray, tuple[str, ...]]:
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    clock = Clock()
    app = Companion(world.mission, link, FakeBus(), mono=clock, wall=clock)
    return app, clock, bearings_from(world.start_m, world.landmarks_m), world.landmark_ids


def _fly(app: Companion, clock: Clock, bearings: FloatArray, ids: tuple[str, ...],
         seconds: float) -> list[State]:
    states = []
    for _ in range(int(seconds * 50)):
        clock.t += 0.02
        app.ingest(BearingFrame(clock.t, tuple(Detection(i, b) for i, b in zip(ids, bearings,
                                                                              strict=True))))
        states.append(app.step(new_frame=True).state)
    return states


def test_companion_flies_home_with_accelerations_on_a_healthy_link() -> None:
    link = FakeLink()
    app, clock, bearings, ids = _companion(link)
    states = _fly(app, clock, bearings, ids, 2.0)
    assert State.HOMING in states
    assert "accel" in link.sent and app.send_errors == 0


def test_a_send_that_raises_does_not_end_the_flight_and_falls_back_to_a_stop() -> None:
    link = FakeLink(fail_accel=True)
    app, clock, bearings, ids = _companion(link)
    states = _fly(app, clock, bearings, ids, 8.0)
    assert states[-1] is State.HOMING  # still flying: the supervisor never saw the error
    assert "accel" not in link.sent
    assert link.sent.count("stop") >= 0.9 * states.count(State.HOMING)
    assert app.send_errors >= states.count(State.HOMING)
    # Told to the pilot, rate-limited (one STATUSTEXT per 5 s, not one per tick).
    failures = [t for t in link.texts if "failed" in t]
    assert failures and failures[0].startswith("homing: acceleration setpoint failed")
    assert len(failures) <= 2


def test_a_handover_request_that_raises_still_finishes_the_flight() -> None:
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    link = FakeLink(fail_request=True)
    app, clock, _, ids = _companion(link)
    home = bearings_from(world.home_m, world.landmarks_m)
    states = _fly(app, clock, home, ids, 6.0)
    assert State.ARRIVED in states and states[-1] is State.DONE
    assert any("hold request failed" in t for t in link.texts)


@pytest.mark.parametrize("then", ["hold", "land"])
def test_arrival_asks_the_link_for_the_missions_handover_intent(then: str) -> None:
    world = load_world(CONFIGS / "worlds" / "default.yaml",
                       {"mission": str(CONFIGS / "missions" / "default.yaml")})
    mission = world.mission
    mission = type(mission)(**{**{f: getattr(mission, f) for f in mission.__dataclass_fields__},
                               "file": _with_then(mission.file, then)})
    link = FakeLink()
    clock = Clock()
    app = Companion(mission, link, FakeBus(), mono=clock, wall=clock)
    states = _fly(app, clock, bearings_from(world.home_m, world.landmarks_m), world.landmark_ids,
                  6.0)
    assert states[-1] is State.DONE
    assert link.requests == [then]


def _with_then(file: object, then: str) -> object:
    import msgspec  # noqa: PLC0415

    return msgspec.structs.replace(file, arrival=msgspec.structs.replace(  # type: ignore[arg-type]
        file.arrival, then=then))  # type: ignore[attr-defined]


class ModeSwitchingLink(FakeLink):
    """The autopilot switches to LOITER only after ``after`` hold requests (lost ones first)."""

    def __init__(self, after: int | None) -> None:
        super().__init__()
        self.after = after

    def request(self, intent: Intent) -> None:
        super().request(intent)
        if self.after is not None and len(self.requests) >= self.after:
            self.status.mode = "LOITER"


def _sleeping_companion(link: FakeLink) -> tuple[Companion, Clock]:
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    clock = Clock()

    def sleep(seconds: float) -> None:
        clock.t += seconds

    return Companion(world.mission, link, FakeBus(), mono=clock, wall=clock, sleep=sleep), clock


def test_the_handover_is_asked_again_until_the_autopilot_shows_the_mode() -> None:
    link = ModeSwitchingLink(after=3)
    app, clock = _sleeping_companion(link)
    link.requests.append("hold")  # the first request, sent by the step that finished
    t0 = clock.t
    assert app.confirm_handover("hold")
    assert link.requests == ["hold", "hold", "hold"]  # resent once a second until seen
    assert 1.9 <= clock.t - t0 <= 2.1
    assert link.sent == []  # nothing else goes out while waiting


def test_an_unconfirmed_handover_gives_up_after_3_s_and_tells_the_pilot() -> None:
    link = ModeSwitchingLink(after=None)
    app, clock = _sleeping_companion(link)
    t0 = clock.t
    assert not app.confirm_handover("hold")
    assert 3.0 <= clock.t - t0 <= 3.1
    assert len(link.requests) == 2  # at 1 s and 2 s
    assert any("not confirmed" in t for t in link.texts)
    # the autopilot keeps its mode and the last setpoint: the companion leaves a stop behind
    assert link.sent and set(link.sent) == {"stop"}


@dataclass
class MovingLink(FakeLink):
    """A FakeLink whose autopilot reports a constant velocity and records the accelerations."""

    velocity_ned_m_s: FloatArray = field(default_factory=lambda: np.zeros(3))
    accels: list[FloatArray] = field(default_factory=list)

    def velocity(self) -> VelocityReport | None:
        return VelocityReport(self.now_s, self.velocity_ned_m_s)

    def send_accel(self, accel_ned_m_s2: FloatArray) -> None:
        super().send_accel(accel_ned_m_s2)
        self.accels.append(np.array(accel_ned_m_s2))


START = [-0.286, 8.356, -6.501]
START_V = [0.039, -0.911, 1.191]
STEPS = 750


def _fly_moving(enabled: bool) -> tuple[Companion, MovingLink, FakeBus, float, tuple[str, ...]]:
    """The companion on a truth double integrator (50 Hz, the accelerations it sends, a stop
    as the autopilot's velocity loop), from a start of tests/closed_loop/test_fov_guard.py
    (four_10m, 3 deg inside the camera cone, 1.5 m/s toward the FOV obstacle set), with the
    field's guard deleted; returns the worst landmark's angle beyond the cone around the
    mean bearing over 15 s (degrees) beside the app, its link and bus."""
    import dataclasses  # noqa: PLC0415

    import msgspec  # noqa: PLC0415

    from companion.config import SafetyConfig  # noqa: PLC0415

    world = load_world(CONFIGS / "worlds" / "four_10m.yaml")
    # The field's FOV guard deleted (the robust-noguard ablation: the pull branch always),
    # so that only the filter stands between the law and the cone's edge.
    f = world.mission.file
    mission = dataclasses.replace(world.mission, file=msgspec.structs.replace(
        f, safety=SafetyConfig(enabled=enabled),
        field=msgspec.structs.replace(f.field, guard_margin=math.inf)), safety_on=enabled)
    x = np.array(START)
    w = np.array(START_V)
    link = MovingLink(velocity_ned_m_s=w)
    clock = Clock()
    bus = FakeBus()
    app = Companion(mission, link, bus, mono=clock, wall=clock)
    ids = world.landmark_ids
    half = 0.5 * world.camera.fov_deg
    worst = -np.inf
    for _ in range(STEPS):
        clock.t += 0.02
        u = bearings_from(x, world.landmarks_m)
        axis = u.sum(axis=0) / np.linalg.norm(u.sum(axis=0))
        worst = max(worst, float(np.degrees(np.arccos(np.clip(u @ axis, -1, 1))).max()) - half)
        link.velocity_ned_m_s = w
        app.ingest(BearingFrame(clock.t, tuple(Detection(i, b) for i, b in zip(ids, u,
                                                                                strict=True))))
        n = len(link.accels)
        app.step(new_frame=True)
        # A stop is the autopilot's zero-velocity loop (gain 2/s, at most 3 m/s^2).
        a = link.accels[-1] if len(link.accels) > n else -2.0 * w / max(1.0, float(
            np.linalg.norm(2.0 * w)) / 3.0)
        x = x + 0.02 * w + 0.5 * 0.02**2 * a
        w = w + 0.02 * a
    return app, link, bus, worst, ids


def test_safety_filter_acts_between_law_and_setpoint_and_the_status_shows_it() -> None:
    _, _, bare_bus, bare_worst, _ = _fly_moving(False)
    app, _, bus, worst, ids = _fly_moving(True)
    assert all("safety" not in s.extra for s in bare_bus.status)
    shown = [s.extra["safety"] for s in bus.status if "safety" in s.extra]
    assert shown and all(s["worst"] in ids for s in shown if s["worst"])
    assert app.safety_ticks > 0 and any(s["active"] for s in shown)
    # Without the filter the law lets a landmark leave the cone; with it every one stays.
    assert bare_worst > 0.0
    assert worst <= 0.0


def test_the_companion_flies_the_filter_as_its_mission_says() -> None:
    """`homing fly` with the shipped default mission (safety.enabled: auto, room at home) runs
    the safety filter between the law and the setpoint; with the paper's mission (false) it
    does not."""
    from companion.config import load_mission  # noqa: PLC0415

    clock = Clock()
    for name, on in (("default.yaml", True), ("px4.yaml", True), ("paper.yaml", False)):
        mission = load_mission(CONFIGS / "missions" / name)
        app = Companion(mission, FakeLink(), FakeBus(), mono=clock, wall=clock)
        assert (app.safety is not None) is on, name
