"""The flight log's arrival record says what the arrival test read each tick: the velocity it
was given, its norm, the every-tick clause's speed (null with ``fallback`` true where the
inertial filter fell back on the report: JSON has no infinity) and the filter's velocity
1-sigma (companion.app_records.arrival_inputs).

The inertial filter's velocity and 1-sigma are pinned (as in test_app_arrival_stop.py) and the
autopilot reports a different velocity, so the record must carry the one the test read; a tick
the test was not fed (the supervisor not yet HOMING) has every value null.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
import pytest

from companion.app import Companion
from companion.core.measurement import bearings_from
from companion.core.types import FloatArray, TrackedBearings, VelocityReport
from companion.logs.sink import open_log
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS
from tests.unit.test_app import Clock, FakeBus, _fly
from tests.unit.test_app_velocity_correction import VelocityLink

V_IN = np.array([0.12, 0.0, 0.0])  # the filter's velocity
SIGMA = 0.05  # its 1-sigma: with arrival.speed_sigmas 1 the every-tick speed is 0.17 m/s
REPORT = np.array([0.05, -0.03, 0.01])  # what the autopilot reports

UNFED = {"velocity": None, "speed": None, "tick_speed": None, "fallback": False,
         "velocity_sigma": None}


@dataclasses.dataclass
class ReportingLink(VelocityLink):
    def velocity(self) -> VelocityReport | None:
        return VelocityReport(self.now_s, REPORT.copy())


def _fly_logged(tmp: Path, *, inertial: bool, running: bool = True) -> list[dict[str, Any]]:
    """Fly 1 s from the default world's start with a JSONL flight log; its tick records.
    ``inertial``: with ``control.velocity_source: bearings_inertial`` and
    ``arrival.speed_sigmas`` 1, the filter pinned at :data:`V_IN`, :data:`SIGMA`, running
    (``running``) or stopped throughout (the test then reads the report)."""
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    m = world.mission
    if inertial:
        control = msgspec.structs.replace(m.file.control, velocity_source="bearings_inertial",
                                          integral_time_s=0.0)
        arrival = msgspec.structs.replace(m.file.arrival, speed_sigmas=1.0)
        m = dataclasses.replace(m, file=msgspec.structs.replace(m.file, control=control,
                                                                arrival=arrival))
    clock = Clock()
    path = tmp / "flight.jsonl"
    sink = open_log([path])
    app = Companion(m, ReportingLink(), FakeBus(), mono=clock, wall=clock, flight_log=sink)
    if inertial:
        assert app.inertial is not None
        filt = app.inertial.filter
        on = np.asarray(running)

        def pinned(tracked: TrackedBearings, velocity: FloatArray) -> FloatArray:
            return V_IN.copy() if running else velocity

        app.inertial.step = pinned  # type: ignore[method-assign]
        if running:
            app.inertial.arrival_velocity = lambda reported: V_IN.copy()  # type: ignore[method-assign]
            filt.velocity_sigma = lambda: np.asarray(SIGMA)  # type: ignore[method-assign]
        command = filt.command

        def held(accel_m_s2: FloatArray, sent: np.ndarray | bool) -> None:
            command(accel_m_s2, sent)
            filt.on = on

        filt.command = held  # type: ignore[method-assign]
        filt.on = on
    _fly(app, clock, bearings_from(world.start_m, world.landmarks_m), world.landmark_ids, 1.0)
    sink.close()
    lines = [json.loads(x) for x in path.read_text().splitlines()]
    return [x for x in lines if x["kind"] == "tick"]


def _split(ticks: list[dict[str, Any]]) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The arrival records of the ticks the test was fed (the supervisor HOMING before the
    tick's decision: the previous record's state) and of the others."""
    fed, unfed = [], []
    before = "WAIT_LINK"
    for r in ticks:
        (fed if before == "HOMING" else unfed).append(r["arrival"])
        before = r["state"]
    assert len(fed) >= 40 and unfed  # it homes from the second tick on
    return fed, unfed


def test_the_record_carries_the_filter_s_velocity_sigma_and_tick_speed(tmp_path: Path) -> None:
    fed, unfed = _split(_fly_logged(tmp_path, inertial=True))
    for a in fed:
        assert a["velocity"] == pytest.approx(V_IN.tolist(), abs=1e-12)  # not the report
        assert a["speed"] == pytest.approx(0.12, abs=1e-9)
        assert a["tick_speed"] == pytest.approx(0.12 + 1.0 * SIGMA, abs=1e-9)  # 0.17
        assert a["fallback"] is False
        assert a["velocity_sigma"] == pytest.approx(SIGMA, abs=1e-12)
    for a in unfed:
        assert {k: a[k] for k in UNFED} == UNFED
    # The existing fields are still there.
    assert {"condition", "max_abs_delta", "window_s"} <= set(fed[-1])


def test_where_the_filter_fell_back_the_tick_speed_is_null_with_fallback(tmp_path: Path) -> None:
    fed, unfed = _split(_fly_logged(tmp_path, inertial=True, running=False))
    for a in fed:
        assert a["velocity"] == pytest.approx(REPORT.tolist(), abs=1e-12)  # the report
        assert a["tick_speed"] is None and a["fallback"] is True  # infinite: no window passes
        assert a["velocity_sigma"] is None
    for a in unfed:
        assert {k: a[k] for k in UNFED} == UNFED


def test_without_the_filter_the_record_has_the_report_and_no_tick_speed(tmp_path: Path) -> None:
    fed, unfed = _split(_fly_logged(tmp_path, inertial=False))
    for a in fed:
        assert a["velocity"] == pytest.approx(REPORT.tolist(), abs=1e-12)
        assert a["speed"] == pytest.approx(math.sqrt(float(REPORT @ REPORT)), abs=1e-6)
        assert a["tick_speed"] is None and a["fallback"] is False
        assert a["velocity_sigma"] is None
    for a in unfed:
        assert {k: a[k] for k in UNFED} == UNFED
