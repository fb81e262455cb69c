"""A short flight of the real companion loop (test_app's fakes) into real log sinks."""

from __future__ import annotations

from pathlib import Path

from companion.app import Companion
from companion.logs.sink import open_log
from tests.unit.test_app import FakeBus, FakeLink, _companion, _fly

SECONDS = 3.0
"""Simulated seconds of 50 Hz ticks, each with a camera frame."""


def fly_into(paths: list[Path], seconds: float = SECONDS) -> Companion:
    """Fly ``seconds`` of ticks with every log in ``paths``; the logs are closed after."""
    link = FakeLink()
    app, clock, bearings, ids = _companion(link)
    sink = open_log(paths)
    app.log = sink
    sink.header(app._log_header())
    sink.event("start", t=clock.t, mission="test")
    _fly(app, clock, bearings, ids, seconds)
    sink.event("stop", t=clock.t, state=app.supervisor.state.value)
    sink.close()
    assert isinstance(app.bus, FakeBus)
    return app
