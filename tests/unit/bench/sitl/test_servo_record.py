"""The attitude's bearing errors and the sigma_deg that covers them (bench.sitl.servo_record,
bench.sitl.attitude_sigma). Expected values from plain geometry, worked out here."""

from __future__ import annotations

import gzip
import json
import math
from pathlib import Path

import numpy as np
import pytest

from bench.sitl.attitude_sigma import homing_window, load_rows, main
from bench.sitl.servo_record import ServoFrames, bearing_errors_deg, sigma_for

D = math.radians


def _rz(deg: float) -> np.ndarray:
    c, s = math.cos(D(deg)), math.sin(D(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_a_turn_about_the_vertical_moves_bearings_by_their_distance_from_it() -> None:
    # R_ned_cam of a camera looking straight down; the report turned 2 deg about NED z.
    r_true = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    r_rep = _rz(2.0) @ r_true
    down = [0.0, 0.0, 1.0]
    side = [math.sin(D(45)), 0.0, math.cos(D(45))]
    got = bearing_errors_deg(r_true, r_rep, np.array([down, side]))
    # a vector 45 deg from the axis of a 2 deg turn: chord 2 sin45 sin1, angle 2 asin(sin45 sin1)
    want = math.degrees(2 * math.asin(math.sin(D(45)) * math.sin(D(1.0))))
    assert got == pytest.approx([0.0, want], abs=1e-6)


def test_a_turn_about_a_horizontal_axis_moves_a_bearing_across_it_by_the_whole_angle() -> None:
    r_true = np.eye(3)
    c, s = math.cos(D(1.5)), math.sin(D(1.5))
    r_rep = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])  # 1.5 deg about north
    assert bearing_errors_deg(r_true, r_rep, np.array([[0.0, 0.0, 1.0]])) == pytest.approx([1.5])
    assert bearing_errors_deg(r_true, r_rep, np.zeros((0, 3))).size == 0


def test_sigma_covers_eighty_percent_within_two_sigma() -> None:
    errs = np.arange(10.0)  # 0..9: the 0.8 quantile (linear) is 7.2
    assert sigma_for(errs) == pytest.approx(3.6)
    assert np.mean(errs <= 2 * sigma_for(errs)) >= 0.8
    assert math.isnan(sigma_for(np.zeros(0)))


def test_frames_record_and_summarise(tmp_path: Path) -> None:
    fr = ServoFrames()
    r_true = np.eye(3)
    c, s = math.cos(D(1.0)), math.sin(D(1.0))
    r_rep = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    fr.add(5.0, r_true, r_rep, 1.0, np.array([1.0, 0, 0, 0]), np.array([1.0, 0, 0, 0]),
           (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]))
    summ = fr.summary()
    # the bearing along the turn's axis (north) does not move; the one across it by 1 deg
    assert summ["bearing_from_attitude_deg"]["n"] == 2
    assert summ["bearing_from_attitude_deg"]["max"] == pytest.approx(1.0, abs=1e-3)
    status = [{"t": 4.0, "state": "WAIT_MODE"}, {"t": 4.5, "state": "HOMING"},
              {"t": 6.0, "state": "HOMING", "declared": True}]
    assert homing_window(status) == (4.5, 6.0)
    rows = [*fr.snapshot(), {**fr.snapshot()[0], "t": 7.0}]  # after the declaration: left out
    run = tmp_path / "run-1"
    run.mkdir()
    with gzip.open(run / "samples.json.gz", "wt", encoding="utf-8") as fh:
        json.dump({"status": status, "servo_frames": rows}, fh)
    assert [r["t"] for r in load_rows(run, "homing")] == [5.0]
    assert [r["t"] for r in load_rows(run, "after")] == [7.0]
    assert [r["t"] for r in load_rows(run)] == [5.0, 7.0]
    assert main([str(run), "--sigma", "1"]) == 0


def test_flown_bearings_against_the_published_and_a_given_sigma(tmp_path: Path) -> None:
    from bench.sitl.attitude_sigma import flown  # noqa: PLC0415

    run = tmp_path / "run-1"
    run.mkdir()
    (run / "summary.json").write_text(json.dumps({"scenario": {"landmarks": {"A": [0, 0, 0]}}}))
    truth = [[t, 0.0, 0.0, -10.0, 0.0, 0.0, 0.0] for t in (0.0, 10.0)]  # still, 10 m above A
    with gzip.open(run / "samples.json.gz", "wt", encoding="utf-8") as fh:
        json.dump({"truth": truth}, fh)
    tilted = [math.sin(D(1.0)), 0.0, math.cos(D(1.0))]  # 1 deg off the true bearing (down)
    ticks = [{"kind": "tick", "t": 5.0, "state": "HOMING", "frame": True,
              "measured": {"A": tilted}, "measured_sigma": {"A": 0.01}},  # 0.573 deg
             {"kind": "tick", "t": 5.01, "state": "HOMING", "frame": False,  # the same frame
              "measured": {"A": tilted}, "measured_sigma": {"A": 0.01}}]
    (run / "flight.jsonl").write_text("".join(json.dumps(t) + "\n" for t in ticks))
    got = flown(run, [0.4])
    assert got["still"]["n"] == 1 and got["still"]["p50"] == pytest.approx(1.0, abs=1e-3)
    assert got["still"]["within_2_published"] == 1.0  # 1 <= 2 x 0.573
    assert got["still"]["within_2x0.4"] == 0.0        # 1 > 0.8
