"""bench/sitl_flight.py is the package's command line: the script runs :func:`bench.sitl.cli.main`
(its parser, its exit status) from a plain ``python bench/sitl_flight.py``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[4] / "bench" / "sitl_flight.py"


def test_the_script_is_the_package_cli(tmp_path: Path) -> None:
    out = subprocess.run([sys.executable, str(SCRIPT), "--autopilot", "px4", "--out", str(tmp_path),
                          "--set", "control.dampng=1"], capture_output=True, text=True, timeout=60,
                         check=False, cwd=tmp_path)
    assert out.returncode == 2
    assert "control.dampng: unknown key" in out.stderr
    assert out.stdout == ""
