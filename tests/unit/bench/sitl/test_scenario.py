"""bench/sitl/scenario.py: the mission built from the options and --set (home bearings from the
truth, the run's endpoints, the overrides), and a misspelt key stops the run before anything
starts (exit status 2 of the command line). The flight itself is a benchmark, not a test."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest

from bench.sitl.cli import main, parse_args
from bench.sitl.scenario import DEFAULT_LANDMARKS, build_mission_raw, build_scenario
from companion.config import build_mission
from companion.core.measurement import bearings_from
from companion.errors import ConfigError


def _args(tmp_path: Path, *extra: str) -> argparse.Namespace:
    return parse_args(["--autopilot", "ardupilot", "--out", str(tmp_path), *extra])


def test_mission_takes_home_bearings_from_the_truth_and_set_overrides(tmp_path: Path) -> None:
    args = _args(tmp_path, "--set", "control.damping=0.7", "--set", "arrival.then=land")
    world = build_scenario(args)
    mission = build_mission_raw(args, world, 7999)
    assert mission["control"]["damping"] == 0.7
    assert mission["arrival"]["then"] == "land"
    assert mission["mavlink"] == {**mission["mavlink"], "url": "tcp:127.0.0.1:5762",
                                  "autopilot": "ardupilot"}
    assert mission["zenoh"]["connect"] == ["tcp/127.0.0.1:7999"]
    home = np.array([0.0, 0.0, -12.0])
    lms = np.array([DEFAULT_LANDMARKS[k] for k in mission["landmarks"]])
    want = bearings_from(home, lms)
    got = np.array([mission["home"]["bearings"][k] for k in mission["landmarks"]])
    assert np.allclose(got, want)


def test_a_misspelt_mission_key_stops_before_anything_starts(tmp_path: Path) -> None:
    args = _args(tmp_path, "--set", "control.dampng=1")
    with pytest.raises(ConfigError, match="dampng"):
        build_mission_raw(args, build_scenario(args), 7999)
    assert main(["--autopilot", "px4", "--out", str(tmp_path), "--set", "control.dampng=1"]) == 2


def test_the_mission_leaves_out_what_the_base_file_leaves_out(tmp_path: Path) -> None:
    # Only the autopilot, the endpoints and the world's truth are written over the mission
    # file: a key it does not set is not written either, so the companion's own default for
    # it (per autopilot, where there is one) is what flies. "Defaults only" means that. For
    # PX4 without --mission the base is configs/missions/px4.yaml, which tunes nothing: a run
    # on configs/missions/default.yaml would fly its written ArduCopter gains (9 / 2.2).
    args = parse_args(["--autopilot", "px4", "--out", str(tmp_path)])
    mission = build_mission_raw(args, build_scenario(args), 7999)
    assert mission["mavlink"]["autopilot"] == "px4"
    assert mission["mavlink"]["url"] == "udpin:127.0.0.1:14540"
    assert "setpoint" not in mission["mavlink"]
    assert "type_mask" not in mission["mavlink"]
    assert "control" not in mission and "field" not in mission and "tracker" not in mission
    in_force = build_mission(dict(mission), "mission")
    # PX4's measured defaults (docs/configuration.md, "per autopilot"), not the code's 3 / 1.2
    # nor default.yaml's 9 / 2.2.
    assert (in_force.control.accel_gain, in_force.control.damping) == (20.0, 4.0)


def test_ardupilot_without_a_mission_flies_the_default_mission_as_written(tmp_path: Path) -> None:
    args = parse_args(["--autopilot", "ardupilot", "--out", str(tmp_path)])
    mission = build_mission_raw(args, build_scenario(args), 7999)
    assert mission["control"]["accel_gain"] == 9.0  # what the file says is kept (not the code's 3)
    assert "engine" not in mission["tracker"]
