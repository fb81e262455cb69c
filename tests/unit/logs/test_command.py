"""``homing log``: the summary from either format (states, durations, arrival, the declaration
error from a truth log, faults), the conversion, the plot and its one-line error."""

from __future__ import annotations

import itertools
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from companion.cli import main
from companion.logs.truth import TruthLog
from tests.conftest import REPO

T0 = 1.8e9
# (from s, state): WAIT_LINK 1 s, HOMING 7 s, ARRIVED 1 s, DONE to the end (10 s).
SCHEDULE = [(0.0, "WAIT_LINK"), (1.0, "HOMING"), (8.0, "ARRIVED"), (9.0, "DONE")]
HOME = np.array([0.0, 0.0, -10.0])


def _state(t: float) -> str:
    return [s for start, s in SCHEDULE if t >= start - 1e-9][-1]


def _distance(t: float) -> float:
    """The true distance to home: 5 m down to 0.25 m at 8 s, linearly, then drifting away at
    0.2 m/s (so that the error at the declaration differs from the final one)."""
    return 5.0 - (5.0 - 0.25) * t / 8.0 if t <= 8.0 else 0.25 + 0.2 * (t - 8.0)


def _write(tmp: Path) -> tuple[Path, Path]:
    log = tmp / "flight.jsonl"
    lines = [{"kind": "event", "event": "header", "t": T0, "landmark_ids": ["A", "B"], "fov_deg": 90.0,
              "home_bearings": [[0.0, 0.0, 1.0], [0.6, 0.0, 0.8]]},
             {"kind": "event", "event": "start", "t": T0}]
    for k in range(500):
        t = k * 0.02
        for (_s0, a), (s1, b) in itertools.pairwise(SCHEDULE):
            if abs(t - s1) < 1e-9:
                lines.append({"kind": "event", "event": "state", "t": T0 + t, "from": a, "to": b,
                              "reason": "test"})
        if k in (100, 200):
            lines.append({"kind": "event", "event": "overrun", "t": T0 + t, "loop_ms": 30.0})
        lines.append({"kind": "tick", "t": T0 + t, "state": _state(t), "action": "accel",
                      "velocity": [0.5, 0.0, 0.0], "accel_cmd": [1.0, 0.0, 0.0],
                      "angle_to_home_deg": 10.0 - t, "fov_margin_deg": 30.0 - t,
                      "delta_min": 0.01})
    log.write_text("".join(json.dumps(x) + "\n" for x in lines))
    truth_path = tmp / "truth.mcap"
    truth = TruthLog(truth_path, ["A", "B"], np.array([[0.0, 0.0, 0.0], [6.0, 0.0, 0.0]]),
                     HOME, 90.0)
    for k in range(1000):
        t = k * 0.01
        truth.sample(T0 + t, HOME + np.array([_distance(t), 0.0, 0.0]), [0.5, 0.0, 0.0],
                     [0.0, 0.0, 1.0])
    truth.close()
    return log, truth_path


def _summary(args: list[str], tmp: Path, capsys: pytest.CaptureFixture[str]) -> dict:
    out = tmp / "summary.json"
    assert main(["log", *args, "--json", str(out)]) == 0
    assert "states:" in capsys.readouterr().out
    return json.loads(out.read_text())


def _check(s: dict) -> None:
    assert [(x["state"], x["from_s"]) for x in s["states"]] == [
        ("WAIT_LINK", 0.0), ("HOMING", 1.0), ("ARRIVED", 8.0), ("DONE", 9.0)]
    # The last state lasts to the last message: the last tick (JSONL), the last 5 Hz sample (MCAP).
    assert [x["duration_s"] for x in s["states"]] == pytest.approx([1.0, 7.0, 1.0, 0.89], abs=0.11)
    assert s["arrived"] and s["arrival_after_s"] == pytest.approx(8.0, abs=1e-6)
    assert s["declaration_error_m"] == pytest.approx(0.25, abs=0.06)  # truth at 10 Hz, 0.6 m/s
    assert s["final_distance_m"] == pytest.approx(0.25 + 0.2 * 1.9, abs=0.021)  # last 10 Hz sample
    assert s["faults"] == {"overrun": 2}
    assert s["min_fov_margin_deg"] == pytest.approx(30.0 - 9.98, abs=0.21)  # MCAP: 5 Hz


def test_summary_of_a_jsonl_log_with_its_truth(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log, truth = _write(tmp_path)
    _check(_summary([str(log), str(truth)], tmp_path, capsys))


def test_to_mcap_converts_and_the_mcap_summarises_the_same(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log, truth = _write(tmp_path)
    assert main(["log", "--to-mcap", str(log)]) == 0
    converted = log.with_suffix(".mcap")
    assert converted.is_file()
    capsys.readouterr()
    _check(_summary([str(converted), str(truth)], tmp_path, capsys))


def test_without_the_truth_the_error_is_unknown(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log, _ = _write(tmp_path)
    s = _summary([str(log)], tmp_path, capsys)
    assert s["arrived"] and s["declaration_error_m"] is None


def test_plot_writes_a_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    log, truth = _write(tmp_path)
    png = tmp_path / "flight.png"
    assert main(["log", str(log), str(truth), "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_without_matplotlib_is_one_line_naming_the_extra(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    log, _ = _write(tmp_path)
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    assert main(["log", str(log), "--plot", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "homing[sim]" in err[0]


@pytest.mark.parametrize("argv", [["log", "flight.txt"], ["log", "missing.mcap"],
                                  ["fly", "configs/missions/default.yaml", "--log", "f.csv"]])
def test_bad_files_and_suffixes_are_bad_input(argv: list[str], capsys: pytest.CaptureFixture[str],
                                               tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(REPO)
    if argv[0] == "log":
        argv = [argv[0], str(tmp_path / argv[1])]
        if argv[1].endswith(".txt"):
            Path(argv[1]).write_text("x")
    assert main(argv) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
