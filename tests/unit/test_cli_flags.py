"""Per-vehicle flags and loud failures of the `homing` command (issue 20): --set and the
named endpoint flags validated as the file's values with the flag named, a file of the wrong
kind named as such, `homing check` on every kind of shipped file, non-positive counts
rejected, and a missing extra named in one line."""

from __future__ import annotations

import socket
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

import companion.cli as cli
from companion.cli import main
from companion.config import build_mission
from companion.errors import ConfigError
from companion.filedecode import read_yaml
from companion.overrides import Override, apply, parse_set, validated
from tests.conftest import CONFIGS, free_port

MISSION = CONFIGS / "missions" / "default.yaml"
WORLD = CONFIGS / "worlds" / "default.yaml"


def _one_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def _mission_with(*sets: str) -> Any:
    return validated(lambda r: build_mission(r, str(MISSION)), read_yaml(MISSION), str(MISSION),
                     [parse_set(s) for s in sets])


def test_set_values_are_read_as_yaml_and_reach_the_mission() -> None:
    m = _mission_with("control.accel_gain=4", "zenoh.connect=[tcp/10.0.0.2:7447]",
                      "arrival.then=land", "gimbal.enabled=false")
    assert m.control.accel_gain == 4.0
    assert m.zenoh.connect == ["tcp/10.0.0.2:7447"]
    assert m.arrival.then == "land" and m.gimbal.enabled is False
    # The file's other values stay.
    assert m.control.damping == build_mission(read_yaml(MISSION), "x").control.damping


@pytest.mark.parametrize(("text", "message"), [
    ("control.accel_gain=fast", "--set control.accel_gain=fast: expected a number"),
    ("control.accel_gain=-1", "--set control.accel_gain=-1: expected"),
    ("control.acel_gain=3", "--set control.acel_gain=3: unknown key (did you mean 'accel_gain'?)"),
    ("arrival.then=fly", "--set arrival.then=fly: "),
    ("mavlink.url=udp:foo", "--set mavlink.url=udp:foo: 'udp:foo': expected HOST:PORT"),
    ("control.accel_gain", "--set control.accel_gain: expected KEY=VALUE"),
    ("control..x=1", "--set control..x=1: 'control..x' is not a dotted key"),
    ("control.accel_gain=", "--set control.accel_gain=: no value"),
    ("control.accel_gain.x=1", "--set control.accel_gain.x=1: control.accel_gain is not a"),
])
def test_a_bad_set_is_one_error_naming_the_flag(text: str, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        _mission_with(text)
    assert str(err.value).startswith(message), str(err.value)


def test_an_error_on_a_key_not_overridden_still_names_the_file() -> None:
    with pytest.raises(ConfigError, match=r"^.*default\.yaml: control\.integral_time_s"):
        _mission_with("control.damping=0.05")  # makes the file's integral time unstable


def test_apply_does_not_change_the_callers_mapping() -> None:
    raw: dict[str, Any] = {"control": {"accel_gain": 3}}
    out = apply(raw, [Override("control.accel_gain", 4, "--set x")])
    assert raw == {"control": {"accel_gain": 3}} and out["control"]["accel_gain"] == 4


@pytest.mark.parametrize(("flags", "message"), [
    (["--mavlink", "udp:foo"], "--mavlink udp:foo: 'udp:foo': expected HOST:PORT"),
    (["--mavlink", "udpin:127.0.0.1:99999"], "--mavlink udpin:127.0.0.1:99999: "),
    (["--connect", "tcp/127.0.0.1:7447", "--connect", "tcp/1.2.3.4:99999"],
     "--connect tcp/127.0.0.1:7447 --connect tcp/1.2.3.4:99999: 'tcp/1.2.3.4:99999': port"),
    (["--listen", "foo"], "--listen foo: 'foo': expected PROTOCOL/ADDRESS"),
    (["--set", "timeouts.bearings_s=0"], "--set timeouts.bearings_s=0: "),
])
def test_homing_fly_flags_are_validated_before_anything_opens(
        flags: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["fly", str(MISSION), *flags]) == 2
    assert _one_line(capsys).startswith(f"homing fly: {message}")


@pytest.mark.parametrize(("argv", "message"), [
    (["demo", str(MISSION)], "this is a mission file; `homing demo` takes a world file"),
    (["simulate", str(MISSION)], "this is a mission file; `homing simulate` takes a world file"),
    (["fly", str(WORLD)], "this is a world file; `homing fly` takes a mission file"),
    (["bench", str(WORLD)], "this is a world file; `homing bench` takes a bench file"),
    (["detect", str(MISSION)], "this is a mission file; `homing detect` takes a camera file"),
    (["sim", str(MISSION)], "this is a mission file; `homing sim` takes a world file"),
])
def test_a_file_of_the_wrong_kind_is_named_as_such(
        argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    line = _one_line(capsys)
    assert line.endswith(message) and "random_worlds" not in line, line


def test_demo_set_is_checked_against_the_world_before_the_processes_start(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", str(WORLD), "--out", str(tmp_path), "--set", "camera.fov_deg=200"]) == 2
    assert _one_line(capsys).startswith("homing demo: --set camera.fov_deg=200: ")
    assert not (tmp_path / "world.yaml").exists()  # nothing ran


def test_simulate_set_changes_the_world_flown(capsys: pytest.CaptureFixture[str]) -> None:
    # A start 1 m out: the episode is short. The summary's straight line is start -> home.
    assert main(["simulate", str(WORLD), "--set", "start=[1.0, 0.0, -15.0]", "--json", "-"]) == 0
    out = capsys.readouterr().out
    assert '"straight_line_m": 1.0' in out


def test_sim_set_is_checked_as_the_worlds_value(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", str(WORLD), "--set", "camera.noise_deg=x"]) == 2
    assert _one_line(capsys) == "homing sim: --set camera.noise_deg=x: expected a number, got 'str'"


# Every shipped bench but the harsh ones (15 random worlds each: a second to load; the same
# loader as the others) and every shipped camera file.
@pytest.mark.parametrize("path", [p for p in sorted((CONFIGS / "bench").glob("*.yaml"))
                                  if not p.name.startswith("harsh")]
                         + sorted((CONFIGS / "cameras").glob("*.yaml")),
                         ids=lambda p: p.name)
def test_homing_check_validates_shipped_bench_and_camera_files(
        path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{path}: {'bench' if path.parent.name == 'bench' else 'camera'} OK")


def test_homing_check_help_names_the_kinds_it_validates(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["check", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "Validate a mission, world, bench or camera file" in out


def test_homing_check_on_a_bad_bench_names_its_file_and_key(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "b.yaml"
    bad.write_text(f"worlds: [{WORLD}]\nstarts: 2\ncontrollers: [paper, nope]\n")
    assert main(["check", str(bad)]) == 2
    assert _one_line(capsys).startswith(f"homing check: {bad}: controllers[1]: unknown controller")


@pytest.mark.parametrize("argv", [
    ["bench", str(CONFIGS / "bench" / "quick.yaml"), "--processes", "0"],
    ["bench", str(CONFIGS / "bench" / "quick.yaml"), "--processes", "-2"],
    ["bench", str(CONFIGS / "bench" / "quick.yaml"), "--starts", "0"],
    ["bench", str(CONFIGS / "bench" / "quick.yaml"), "--batch-size", "0"],
    ["detect", str(CONFIGS / "cameras" / "usb_gimbal.yaml"), "--max-frames", "0"],
    ["detect", str(CONFIGS / "cameras" / "usb_gimbal.yaml"), "--duration", "0"],
    ["detect", str(CONFIGS / "cameras" / "usb_gimbal.yaml"), "--source-timeout", "-1"],
    ["sim", str(WORLD), "--speedup", "0"],
    ["sim", str(WORLD), "--physics-hz", "-50"],
])
def test_non_positive_counts_are_rejected(argv: list[str],
                                          capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert "must be" in capsys.readouterr().err


@pytest.mark.parametrize(("module", "argv", "extra"), [
    ("matplotlib", ["demo"], "homing[sim]"),
    ("matplotlib", ["simulate", str(WORLD), "--plot", "x.png"], "homing[sim]"),
    ("cv2", ["detect", str(CONFIGS / "cameras" / "usb_gimbal.yaml")], "homing[detect]"),
    ("cv2", ["check", str(CONFIGS / "cameras" / "usb_gimbal.yaml")], "homing[detect]"),
])
def test_a_missing_extra_is_one_line_naming_it(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], module: str,
        argv: list[str], extra: str) -> None:
    monkeypatch.setitem(sys.modules, module, None)  # import raises ModuleNotFoundError
    assert main(argv) == 2
    line = _one_line(capsys)
    assert line.startswith(f"homing {argv[0]}: ") and f"pip install '{extra}'" in line, line


def test_an_import_error_deep_in_a_command_is_mapped_to_its_extra(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    def needs_dask(args: object) -> int:
        import distributed  # noqa: F401, PLC0415

        return 0

    monkeypatch.setitem(sys.modules, "distributed", None)
    monkeypatch.setattr(cli, "cmd_check", needs_dask)
    assert main(["check", str(MISSION)]) == 2
    assert "pip install 'homing[cluster]'" in _one_line(capsys)


def test_fly_help_states_the_exit_statuses(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["fly", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "130 after Ctrl-C (SIGINT) and 143 after SIGTERM" in out


def test_a_zenoh_session_that_cannot_open_is_one_line_without_rust_paths(
        capsys: pytest.CaptureFixture[str]) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        code = main(["fly", str(MISSION), "--mavlink", f"udpin:127.0.0.1:{free_port()}",
                     "--listen", f"tcp/127.0.0.1:{port}", "--connect", "tcp/127.0.0.1:1"])
    assert code == 1
    line = _one_line(capsys)
    assert line.startswith("homing fly: zenoh session") and "Address already in use" in line
    assert ".rs" not in line and "Traceback" not in line


@pytest.mark.parametrize(("key", "value", "named"), [
    ("attitude", {"source": "gimbal", "mavlink_url": "udp:foo"}, "attitude.mavlink_url"),
    ("zenoh", {"connect": ["tcp/127.0.0.1:7447"], "listen": ["tcp/127.0.0.1:70000"]},
     "zenoh.listen[0]"),
])
def test_a_camera_files_endpoints_are_checked(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                              key: str, value: object, named: str) -> None:
    raw = read_yaml(CONFIGS / "cameras" / "sim_default.yaml")  # inline calibration
    raw[key] = value
    path = tmp_path / "cam.yaml"
    path.write_text(yaml.safe_dump(raw))
    assert main(["check", str(path)]) == 2
    assert _one_line(capsys).startswith(f"homing check: {path}: {named}: ")


def test_a_broken_optional_package_is_not_called_missing(monkeypatch: pytest.MonkeyPatch) -> None:
    # cv2 installed but its shared library absent: the real error must show, not "pip install".
    def broken(args: object) -> int:
        raise ImportError("libGL.so.1: cannot open shared object file")

    monkeypatch.setattr(cli, "cmd_check", broken)
    with pytest.raises(ImportError, match="libGL"):
        main(["check", str(MISSION)])
