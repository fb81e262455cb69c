"""The companion loop's shortcuts: no flight-log record is built without a flight log (a sink
given, even a NullSink subclass, gets one record per tick), and the status's loop jitter is
numpy's p99 of the periodic ticks' lateness."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from companion.app import Companion
from companion.logs.sink import NullSink
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS
from tests.unit.test_app import Clock, FakeBus, FakeLink, _fly


class Recording(NullSink):
    def __init__(self) -> None:
        self.ticks: list[dict[str, Any]] = []

    def tick(self, record: dict[str, Any]) -> None:
        self.ticks.append(record)


def _app(sink: NullSink | None) -> tuple[Companion, Clock, FakeBus, Any, Any]:
    from companion.core.measurement import bearings_from  # noqa: PLC0415

    world = load_world(CONFIGS / "worlds" / "default.yaml")
    clock, bus = Clock(), FakeBus()
    app = Companion(world.mission, FakeLink(), bus, mono=clock, wall=clock, flight_log=sink)
    return app, clock, bus, bearings_from(world.start_m, world.landmarks_m), world.landmark_ids


def test_a_flight_log_gets_one_record_per_tick() -> None:
    sink = Recording()
    app, clock, _, bearings, ids = _app(sink)
    _fly(app, clock, bearings, ids, 1.0)

    assert len(sink.ticks) == 50
    assert [r["frame"] for r in sink.ticks] == [True] * 50
    assert sink.ticks[-1]["state"] == "HOMING"


def test_without_a_flight_log_no_record_is_built(monkeypatch: pytest.MonkeyPatch) -> None:
    app, clock, _, bearings, ids = _app(None)

    def no(*args: object) -> None:
        raise AssertionError("a tick record was built without a flight log")

    monkeypatch.setattr(app, "_log_tick", no)
    states = _fly(app, clock, bearings, ids, 1.0)
    assert states[-1].value == "HOMING"


def test_the_status_jitter_is_numpys_p99_of_the_periodic_lateness() -> None:
    app, clock, bus, bearings, ids = _app(None)
    lateness = np.random.default_rng(4).exponential(0.3, 700)
    app._lateness_ms.extend(lateness.tolist())  # the last 500 are kept
    _fly(app, clock, bearings, ids, 0.1)

    assert bus.status[-1].extra["loop_jitter_ms"] == round(float(np.percentile(lateness[-500:], 99)), 3)
