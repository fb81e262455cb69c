"""bench/sitl/declare_wait.py: the arrival test replayed on a hand-made run folder, a vehicle
still at home seeing the home bearings, with one tick outside HOMING (a HOLD) at 0.5 s. The
test holds for 1 s (the mission's arrival.hold_s), so the replay declares 1 s after the first
HOMING tick that follows the HOLD, and 1 s after the start when the window is kept over it."""

from __future__ import annotations

import gzip
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from bench.sitl.declare_wait import replay

LANDMARKS = {"NE": [6.0, 6.0, 0.0], "SE": [-6.0, 6.0, 0.0], "SW": [-6.0, -6.0, 0.0],
             "NW": [6.0, -6.0, 0.0]}
HOME = np.array([0.0, 0.0, -12.0])
DT = 0.02  # 50 Hz ticks


def home_bearings() -> dict[str, list[float]]:
    out = {}
    for lid, p in LANDMARKS.items():
        u = np.asarray(p) - HOME
        out[lid] = (u / np.linalg.norm(u)).tolist()
    return out


def write_run(folder: Path, hold_at: float | None, **mission: Any) -> None:
    bearings = home_bearings()
    (folder / "mission.yaml").write_text(yaml.safe_dump(
        {"landmarks": list(LANDMARKS), "home": {"bearings": bearings}, "fov_deg": 90, **mission}),
        encoding="utf-8")
    (folder / "summary.json").write_text(json.dumps({"scenario": {"home": HOME.tolist()}}), encoding="utf-8")
    with gzip.open(folder / "samples.json.gz", "wt", encoding="utf-8") as fh:
        json.dump({"truth": [[-1.0, *HOME, 0.0, 0.0, 0.0], [10.0, *HOME, 0.0, 0.0, 0.0]]}, fh)
    lines = [json.dumps({"kind": "event", "event": "header", "t": 0.0})]
    for k in range(100):
        t = k * DT
        state = "HOLD" if hold_at is not None and abs(t - hold_at) < DT / 2 else "HOMING"
        lines.append(json.dumps({"kind": "tick", "t": t, "state": state, "velocity": [0.0, 0.0, 0.0],
                                 "tracked": {"ids": list(bearings), "bearings": list(bearings.values())}}))
    (folder / "flight.jsonl").write_text("\n".join(lines) + "\n", encoding="utf-8")


def test_a_hold_restarts_the_window_and_the_kept_window_shows_what_it_cost(tmp_path: Path) -> None:
    write_run(tmp_path, hold_at=0.5)
    r = replay(tmp_path)
    # The window restarts at the first HOMING tick after the HOLD (0.52 s) and spans 1 s later.
    assert r["replay_declared_s"] == pytest.approx(0.52 + 1.0, abs=DT / 2)
    assert r["declared_without_hold_resets_s"] == pytest.approx(1.0, abs=DT / 2)
    assert r["exits_from_homing_before_declaring"] == 1
    assert r["clause_share"]["short"] > 0 and r["clause_share"]["ok"] >= 1
    # Still at home the whole time: one pass through the radius, at zero true speed.
    assert len(r["passes"]) == 1 and r["passes"][0]["min_true_speed"] == 0.0


def test_without_a_hold_both_replays_declare_after_the_hold_time(tmp_path: Path) -> None:
    write_run(tmp_path, hold_at=None)
    r = replay(tmp_path)
    assert r["replay_declared_s"] == pytest.approx(1.0, abs=DT / 2)
    assert r["declared_without_hold_resets_s"] == pytest.approx(1.0, abs=DT / 2)
    assert r["exits_from_homing_before_declaring"] == 0


def test_the_replay_says_which_velocity_the_flights_test_read(tmp_path: Path) -> None:
    write_run(tmp_path, hold_at=None)
    assert replay(tmp_path)["arrival_velocity"] == "reported"
    write_run(tmp_path, hold_at=None, control={"velocity_source": "bearings_inertial"})
    r = replay(tmp_path)
    assert r["arrival_velocity"] == "inertial"  # not in the tick log: the speed clause differs
    assert r["declared_without_speed_clause_s"] == pytest.approx(1.0, abs=DT / 2)
