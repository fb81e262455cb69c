"""Regressions from the fuzzing of the file decoders (tests/fuzz/test_files.py, 2026-12-24):
each input below made a decoder raise something other than the one-line ConfigError, or accept
a number no mission can mean."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from companion.config import build_mission
from companion.errors import ConfigError
from companion.filedecode import read_yaml
from sim.bench.command import build_bench
from tests.conftest import CONFIGS

MISSION = read_yaml(CONFIGS / "missions" / "default.yaml")


def _one_line_error(exc: pytest.ExceptionInfo[ConfigError], start: str) -> str:
    text = str(exc.value)
    assert text.startswith(start) and "\n" not in text, text
    return text


def test_yaml_nested_past_the_recursion_limit_is_a_config_error(tmp_path: Path) -> None:
    # PyYAML recursed until RecursionError, which escaped read_yaml.
    path = tmp_path / "deep.yaml"
    path.write_text("a: " + "[" * 600 + "]" * 600)
    with pytest.raises(ConfigError) as exc:
        read_yaml(path)
    assert "nested too deeply" in _one_line_error(exc, str(path))


@pytest.mark.parametrize("text", ["a: !!float ''", "a: !!float ;", "a: !!int ;"])
def test_an_explicit_tag_on_a_bad_value_is_a_config_error(tmp_path: Path, text: str) -> None:
    # PyYAML's float constructor raised IndexError ('') and ValueError (';').
    path = tmp_path / "tag.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as exc:
        read_yaml(path)
    assert "not valid YAML" in _one_line_error(exc, str(path))


def test_a_nul_byte_in_a_file_name_is_a_config_error() -> None:
    # pathlib raised ValueError ("embedded null byte").
    with pytest.raises(ConfigError) as exc:
        read_yaml(Path("mission\x00.yaml"))
    assert "cannot read" in _one_line_error(exc, "mission\\x00.yaml")


def test_a_bench_world_path_with_a_nul_byte_is_a_config_error() -> None:
    raw = {"worlds": ["../worlds/default\x00.yaml"], "controllers": ["robust"], "starts": 1}
    with pytest.raises(ConfigError) as exc:
        build_bench(raw, "b.yaml", CONFIGS / "bench")
    assert "worlds[0]" in _one_line_error(exc, "b.yaml")


def test_a_newline_in_a_key_or_a_file_name_keeps_the_error_on_one_line(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as exc:
        build_mission({**MISSION, "con\ntrol": {}}, "m.yaml")
    assert "con\\ntrol" in _one_line_error(exc, "m.yaml")
    with pytest.raises(ConfigError) as exc:
        build_mission({**MISSION, "field": {"terminal": "lin\near"}}, "m.yaml")
    _one_line_error(exc, "m.yaml")
    with pytest.raises(ConfigError) as exc:
        read_yaml(tmp_path / "no\nsuch.yaml")
    _one_line_error(exc, str(tmp_path))


@pytest.mark.parametrize(("section", "key", "value"), [
    ("timeouts", "bearings_s", math.inf),  # stale bearings would never be noticed
    ("control", "rate_hz", math.inf),  # a control period of 0: a busy loop
    ("control", "max_accel", "inf"),  # the string form, converted by msgspec
    ("safety", "max_range_m", math.inf),
])
def test_an_infinite_number_is_refused_with_its_key(section: str, key: str,
                                                     value: object) -> None:
    # msgspec's gt=0 let +inf through; the mission took it at its word.
    raw = {**MISSION, section: {**MISSION.get(section, {}), key: value}}
    with pytest.raises(ConfigError) as exc:
        build_mission(raw, "m.yaml")
    assert f"{section}.{key}: expected a finite number, got inf" in _one_line_error(exc, "m.yaml")


WORLD = read_yaml(CONFIGS / "worlds" / "default.yaml")


@pytest.mark.parametrize("mission", ["0", "no\x00such.yaml"])
def test_a_world_naming_a_missing_mission_says_which_world_key(mission: str) -> None:
    # The error named only the mission path (FileNotFoundError as ConfigError), and a NUL
    # byte raised ValueError from pathlib.
    from sim.lockstep.world import build_world  # noqa: PLC0415

    with pytest.raises(ConfigError) as exc:
        build_world({**WORLD, "mission": mission}, "w.yaml", CONFIGS / "worlds")
    assert "w.yaml: mission: " in _one_line_error(exc, "w.yaml")


def test_a_huge_inline_calibration_width_is_a_config_error(tmp_path: Path) -> None:
    # width 10**400 passed msgspec's int (gt=0) and overflowed float() in the geometry.
    from companion.detect.camera_file import load_camera  # noqa: PLC0415

    text = (CONFIGS / "cameras" / "sim_default.yaml").read_text().replace(
        "width: 640", "width: 1" + "0" * 400)
    path = tmp_path / "camera.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as exc:
        load_camera(path)
    assert "calibration.width" in _one_line_error(exc, str(path))
