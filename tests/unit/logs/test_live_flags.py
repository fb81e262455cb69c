"""``--foxglove`` on ``homing fly``, ``sim`` and ``demo``: bad input is one line and exit 2
before anything flies, the missing extra names ``homing[live]``, and ``--help`` says what the
server exposes."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from companion.cli import main
from tests.conftest import CONFIGS

MISSION = str(CONFIGS / "missions" / "default.yaml")
WORLD = str(CONFIGS / "worlds" / "default.yaml")


def _one_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize("argv", [["fly", MISSION, "--foxglove", "host:"],
                                  ["sim", WORLD, "--foxglove", "70000"],
                                  ["demo", "--foxglove", "0"]])
def test_a_bad_endpoint_is_one_line_and_exit_2(argv: list[str], tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    if argv[0] == "demo":
        argv = [*argv, "--out", str(tmp_path)]
    assert main(argv) == 2
    assert "--foxglove" in _one_line(capsys)


def test_without_the_sdk_the_flag_names_the_extra(monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, "foxglove", None)  # import foxglove -> ModuleNotFoundError
    assert main(["fly", MISSION, "--foxglove", "0", "--quiet"]) == 2
    assert _one_line(capsys) == ("homing fly: --foxglove needs foxglove, which is not installed: "
                                 "pip install 'homing[live]'")


@pytest.mark.parametrize("argv", [["fly", "--help"], ["sim", "--help"], ["demo", "--help"]])
def test_help_says_loopback_by_default_and_what_is_exposed(
        argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(argv)
    text = " ".join(capsys.readouterr().out.split())
    assert "--foxglove [HOST:]PORT" in text
    assert "on 127.0.0.1:PORT" in text
    assert "anyone who reaches the port sees the whole flight" in text
    assert "0.0.0.0: every interface" in text
