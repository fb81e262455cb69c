"""``homing service``: the systemd units parse, name real paths, restart and order as promised."""

from __future__ import annotations

import configparser
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from companion.cli import main
from companion.errors import ConfigError
from companion.service import (
    DETECT_UNIT,
    FLY_UNIT,
    ServiceSpec,
    homing_executable,
    render_units,
)

REPO = Path(__file__).resolve().parents[2]
MISSION = REPO / "configs" / "missions" / "default.yaml"
CAMERA = REPO / "configs" / "cameras" / "usb_gimbal.yaml"


def _parse(text: str) -> configparser.ConfigParser:
    # systemd's syntax is ini-like: sections, Key=Value, '#' comments; '$VAR' must stay literal.
    cp = configparser.ConfigParser(interpolation=None, strict=True, delimiters=("=",))
    cp.optionxform = str  # type: ignore[assignment,method-assign]  # keys are case-sensitive
    cp.read_string(text)
    return cp


def _installed(tmp_path: Path, *extra: str) -> dict[str, configparser.ConfigParser]:
    out = tmp_path / "units"
    code = main(["service", "install", "--dir", str(out), "--mission", str(MISSION),
                 "--camera", str(CAMERA), *extra])
    assert code == 0
    return {p.name: _parse(p.read_text()) for p in out.iterdir()}


def test_units_parse_and_carry_the_promised_keys(tmp_path: Path) -> None:
    units = _installed(tmp_path)
    assert set(units) == {DETECT_UNIT, FLY_UNIT}
    for cp in units.values():
        assert cp.sections() == ["Unit", "Service", "Install"]
        assert cp["Service"]["Restart"] == "on-failure"
        after = cp["Unit"]["After"].split()
        assert "network-online.target" in after and "mavlink-router.service" in after
        assert cp["Service"]["StandardOutput"] == "journal"
        assert cp["Service"]["StandardError"] == "journal"
        assert cp["Install"]["WantedBy"] == "multi-user.target"
        assert set(cp["Service"]["SuccessExitStatus"].split()) == {"130", "143"}
    # The companion starts after the camera pipeline it listens to.
    assert DETECT_UNIT in units[FLY_UNIT]["Unit"]["After"].split()
    # The control loop runs ahead of the camera pipeline (a negative nice), the pipeline at
    # the default priority.
    assert int(units[FLY_UNIT]["Service"]["Nice"]) < 0
    assert "Nice" not in units[DETECT_UNIT]["Service"]


def test_exec_start_names_this_environment_and_real_files(tmp_path: Path) -> None:
    units = _installed(tmp_path)
    homing = Path(sys.executable).parent / "homing"
    fly = units[FLY_UNIT]["Service"]["ExecStart"].split()
    detect = units[DETECT_UNIT]["Service"]["ExecStart"].split()
    assert fly[:3] == [str(homing.absolute()), "fly", str(MISSION)]
    assert detect[:3] == [str(homing.absolute()), "detect", str(CAMERA)]
    for argv in (fly, detect):
        assert Path(argv[0]).is_file() and Path(argv[0]).is_absolute()
        assert Path(argv[2]).is_file()
    assert fly[3] == "$HOMING_FLY_ARGS" and detect[3] == "$HOMING_DETECT_ARGS"


def test_relative_paths_become_absolute(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(REPO)
    out = tmp_path / "u"
    assert main(["service", "install", "--dir", str(out), "--no-detect",
                 "--mission", "configs/missions/default.yaml"]) == 0
    assert [p.name for p in out.iterdir()] == [FLY_UNIT]  # no detect unit asked for
    exec_start = _parse((out / FLY_UNIT).read_text())["Service"]["ExecStart"].split()
    assert exec_start[2] == str(MISSION)


def test_user_and_print(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["service", "print", "--user", "pilot", "--mission", str(MISSION),
                 "--camera", str(CAMERA)]) == 0
    out = capsys.readouterr().out
    assert out.count("[Service]") == 2 and out.count("User=pilot") == 2


def test_install_prints_the_systemctl_commands(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    _installed(tmp_path)
    out = capsys.readouterr().out
    assert "sudo systemctl daemon-reload" in out
    assert "sudo systemctl enable --now homing-detect homing-fly" in out
    assert "journalctl -u homing-fly -f" in out


def test_unwritable_dir_is_one_line_exit_2(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["service", "install", "--dir", str(blocker / "sub")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("homing service: ") and "cannot write the units" in err
    assert "\n" not in err


def test_no_homing_beside_the_interpreter(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no 'homing' executable"):
        homing_executable(str(tmp_path / "python"))


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze not installed")
def test_systemd_accepts_them(tmp_path: Path) -> None:
    spec = ServiceSpec(homing=homing_executable(), mission=MISSION, camera=CAMERA)
    paths = []
    for name, text in render_units(spec).items():
        (tmp_path / name).write_text(text)
        paths.append(str(tmp_path / name))
    proc = subprocess.run(["systemd-analyze", "verify", *paths], capture_output=True, text=True,
                          timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
