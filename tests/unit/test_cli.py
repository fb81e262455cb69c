"""The `homing` command: exit codes, one-line errors, check and simulate on shipped files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from companion.cli import main

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def test_cli_help_lists_every_subcommand(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for name in ("fly", "sim", "demo", "simulate", "snapshot", "check", "bench", "certs", "keygen"):
        assert name in out


def test_cli_bad_flag_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["simulate", str(CONFIGS / "worlds" / "default.yaml"), "--controller", "nope"])
    assert info.value.code == 2


def test_cli_bad_file_is_one_line_naming_the_key(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "m.yaml"
    bad.write_text("landmarks: [A, B]\nhome: {bearings: {A: [0, 0, 1], B: [0, 0.5, 0.87]}}\n"
                   "fov_deg: 90\ncontrol: {max_accel: -1}\n")
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "control.max_accel" in err[0] and str(bad) in err[0]


def test_cli_check_prints_derived_values(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(CONFIGS / "worlds" / "four_10m.yaml")]) == 0
    out = capsys.readouterr().out
    assert "eps bound" in out and "eps in use" in out and "chosen pair at home" in out
    assert "NE-SW: 80.6" in out
    assert "safety filter (docs/safety.md): on (safety.enabled: auto)" in out


def test_cli_check_says_why_auto_left_the_safety_filter_off(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = (CONFIGS / "missions" / "default.yaml").read_text()
    mission = tmp_path / "m.yaml"
    mission.write_text(text.replace("  margin_deg: 2.0\n", "  margin_deg: 20.0\n"))
    assert main(["check", str(mission)]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "safety filter" in x)
    assert "off (safety.enabled: auto, but 20 deg leaves no room at home" in line
    assert main(["check", str(CONFIGS / "missions" / "paper.yaml")]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "safety filter" in x)
    assert "off (safety.enabled: false" in line


def test_cli_check_prints_the_safety_filters_room(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    text = (CONFIGS / "missions" / "default.yaml").read_text()
    mission = tmp_path / "m.yaml"
    mission.write_text(text + "\nsafety: {enabled: true, margin_deg: 3}\n")
    assert main(["check", str(mission)]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if "safety filter" in x)
    # The default mission's camera is 90 deg: 45 - 3 = 42 deg off the gimbal axis.
    assert "on (safety.enabled: true), constraint cone" in line and "42.0 deg" in line


def test_cli_check_prints_the_gimbal_aim(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = (CONFIGS / "missions" / "default.yaml").read_text()
    assert "  rate_hz: 10\n" in text
    mission = tmp_path / "m.yaml"
    mission.write_text(text.replace("  rate_hz: 10\n", "  rate_hz: 10\n  aim: mean\n", 1))
    assert main(["check", str(mission)]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if "gimbal aim" in x)
    assert "the mean bearing" in line
    assert main(["check", str(CONFIGS / "missions" / "default.yaml")]) == 0  # the default
    line = next(x for x in capsys.readouterr().out.splitlines() if "gimbal aim" in x)
    assert "smallest enclosing cone" in line


@pytest.mark.parametrize("world", sorted((CONFIGS / "worlds").glob("*.yaml")), ids=lambda p: p.stem)
def test_cli_simulate_arrives_on_every_shipped_world(world: Path, tmp_path: Path) -> None:
    out = tmp_path / "m.json"
    plot = tmp_path / "p.png"
    assert main(["simulate", str(world), "--json", str(out), "--plot", str(plot)]) == 0
    m = json.loads(out.read_text())
    assert m["arrived"] and m["fov_violations"] == 0
    assert m["declared_arrived"] and m["error_at_declaration_m"] <= 0.3
    # px4_sih (PX4's errors) was an xfail here until PX4's defaults flew acceleration
    # setpoints damped on the inertial velocity (issue 21): it declared at 0.214 m/s true.
    assert m["speed_at_declaration_m_s"] < 0.2  # and still
    assert plot.stat().st_size > 10_000


def test_homing_fly_starts_without_importing_the_simulator(tmp_path: Path) -> None:
    """The companion on the drone must not pull in sim/ (the bench's parser lives there)."""
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415

    code = ("import sys\nfrom companion.cli import main\n"
            "try:\n    main(['fly', '--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m == 'sim' or m.startswith('sim.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         cwd=tmp_path, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_cli_check_says_a_unicycle_world_flies_without_the_safety_filter(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(CONFIGS / "worlds" / "paper_fig3_unicycle.yaml")]) == 0
    assert "safety filter is not flown on this world" in capsys.readouterr().out
    assert main(["check", str(CONFIGS / "worlds" / "four_10m.yaml")]) == 0
    assert "not flown on this world" not in capsys.readouterr().out
