"""``homing fly`` says at its start when a link another computer can reach is open: a Zenoh
endpoint without TLS or a password, or unsigned MAVLink over the network (on stderr and in the
flight log). The loop runs on fakes (no socket opens), stopped after a few steps."""

from __future__ import annotations

import dataclasses
import logging
from typing import Any

import msgspec
import pytest

from companion.app import Companion
from companion.config import Mission
from companion.logs.sink import NullSink
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS
from tests.unit.test_app import Clock, FakeBus, FakeLink


class Events(NullSink):
    def __init__(self) -> None:
        self.events: list[tuple[str, dict[str, Any]]] = []

    def event(self, event: str, **details: Any) -> None:
        self.events.append((event, details))


class StoppingLink(FakeLink):
    """Asks the loop to stop at its third poll."""

    def __init__(self) -> None:
        super().__init__()
        self.app: Companion | None = None
        self.polls = 0

    def poll(self, now_s: float) -> object:
        self.polls += 1
        if self.polls >= 3 and self.app is not None:
            self.app.stop_requested.set()
        return super().poll(now_s)


def run(mission: Mission) -> list[str]:
    """The texts of the flight log's security_warning events of a short run."""
    clock = Clock()
    link = StoppingLink()
    sink = Events()
    app = Companion(mission, link, FakeBus(), mono=clock, wall=clock, flight_log=sink,
                    sleep=lambda s: None)
    link.app = app
    app.run()
    return [d["text"] for e, d in sink.events if e == "security_warning"]


def with_sections(**sections: Any) -> Mission:
    mission = load_world(CONFIGS / "worlds" / "default.yaml").mission
    file = mission.file
    for name, values in sections.items():
        file = msgspec.structs.replace(file, **{name: msgspec.structs.replace(
            getattr(file, name), **values)})
    return dataclasses.replace(mission, file=file)


def test_an_open_zenoh_endpoint_on_the_network_is_told_at_the_start(
        caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="homing.fly"):
        texts = run(with_sections(zenoh={"connect": [], "listen": ["tcp/0.0.0.0:7447"]}))
    assert len(texts) == 1 and texts[0].startswith("Zenoh is open on tcp/0.0.0.0:7447")
    assert any(r.getMessage() == texts[0] for r in caplog.records)


def test_unsigned_mavlink_to_another_computer_is_told_at_the_start() -> None:
    texts = run(with_sections(mavlink={"url": "udpout:192.168.1.10:14550"}))
    assert len(texts) == 1 and texts[0].startswith("MAVLink is unsigned on udpout:192.168.1.10")


def test_the_loopback_mission_starts_without_a_warning_and_says_its_locks(
        caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.INFO, logger="homing.fly"):
        assert run(load_world(CONFIGS / "worlds" / "default.yaml").mission) == []
    assert ("security (docs/security.md): Zenoh open (no TLS, no password, no access control), "
            "loopback only; MAVLink unsigned") in [r.getMessage() for r in caplog.records]
