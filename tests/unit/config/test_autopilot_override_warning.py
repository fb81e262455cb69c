"""A mission that names PX4 but writes out another autopilot's values (issue 21).

configs/missions/default.yaml writes its gains out, so a user who copies it and sets
``mavlink.autopilot: px4`` flies the general gains, not PX4's: ``homing check`` and ``homing
fly`` say so in one line, naming each such key, the file's value and PX4's default.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import pytest
import yaml

import companion.app
from companion.autopilot_defaults import mission_override_warning
from companion.cli import main
from companion.config import build_mission
from tests.conftest import CONFIGS


def _default_yaml_as_px4(tmp_path: Path) -> Path:
    """configs/missions/default.yaml with only its autopilot changed to px4."""
    text = (CONFIGS / "missions" / "default.yaml").read_text()
    assert "autopilot: ardupilot" in text
    path = tmp_path / "copied.yaml"
    path.write_text(text.replace("autopilot: ardupilot", "autopilot: px4"))
    return path


def _warnings(out: str) -> list[str]:
    return [line for line in out.splitlines() if "warning:" in line and "px4 default" in line]


def test_check_warns_once_naming_each_key_its_value_and_px4s_default(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _default_yaml_as_px4(tmp_path)
    assert main(["check", str(path)]) == 0
    found = _warnings(capsys.readouterr().out)
    assert len(found) == 1, found  # one line
    line = found[0]
    # default.yaml's values (read from the file, not from the code) against PX4's measured
    # defaults (companion/autopilot_defaults.py's docstring).
    raw = yaml.safe_load(path.read_text())
    assert raw["control"]["accel_gain"] == 9.0 and raw["control"]["damping"] == 2.2
    assert "control.accel_gain: 9.0 (the px4 default is 20.0)" in line
    assert "control.damping: 2.2 (the px4 default is 4.0)" in line
    assert "field.tangential_gain: 3.0 (the px4 default is 6.0)" in line
    assert "mavlink.url: 'udpin:127.0.0.1:14550' (the px4 default is 'udpin:127.0.0.1:14540')" \
        in line
    # arrival.max_angle_deg: default.yaml sets 0.5, which is PX4's default too: no warning
    assert "arrival.max_angle_deg" not in line
    assert str(path) in line


def test_px4_yaml_and_ardupilot_files_get_no_warning(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for path in (CONFIGS / "missions" / "px4.yaml", CONFIGS / "missions" / "default.yaml"):
        assert main(["check", str(path)]) == 0
        assert _warnings(capsys.readouterr().out) == [], path


def test_a_key_set_to_px4s_own_default_is_not_warned() -> None:
    good: dict[str, Any] = yaml.safe_load((CONFIGS / "missions" / "px4.yaml").read_text())
    same = {**good, "control": {"accel_gain": 20.0, "damping": 4.0},
            "mavlink": {"autopilot": "px4", "setpoint": "accel"}}
    assert mission_override_warning(build_mission(same, "same.yaml")) is None
    other = {**good, "control": {"accel_gain": 20.0, "damping": 2.0},
             "mavlink": {"autopilot": "px4", "setpoint": "velocity"}}
    line = mission_override_warning(build_mission(other, "other.yaml"))
    assert line is not None
    assert "control.damping: 2.0 (the px4 default is 4.0)" in line
    assert "mavlink.setpoint: 'velocity' (the px4 default is 'accel')" in line
    assert "accel_gain" not in line


def test_fly_warns_at_start(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                            caplog: pytest.LogCaptureFixture) -> None:
    path = _default_yaml_as_px4(tmp_path)
    flown: list[Any] = []
    monkeypatch.setattr(companion.app, "fly", lambda mission, *a, **k: flown.append(mission) or 0)
    with caplog.at_level(logging.WARNING):
        assert main(["fly", str(path)]) == 0
    assert len(flown) == 1  # it still flies the file's values
    found = [r.getMessage() for r in caplog.records if "px4 default" in r.getMessage()]
    assert len(found) == 1 and "control.accel_gain: 9.0 (the px4 default is 20.0)" in found[0]
