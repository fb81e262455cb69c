"""bench/sitl/launch.py: a launcher that returns before its detached shell has written the pid
file (ArduCopter's does) still gives a SITL that is seen and stopped; two runs started within a
second get two run directories."""

from __future__ import annotations

import contextlib
import os
import signal
import time
from pathlib import Path

from bench.sitl.launch import Sitl, _pid_alive, unique_dir

LATE_LAUNCHER = """#!/bin/sh
mkdir -p "$1"
( sleep 0.3; sleep 30 & echo $! > "$1/arducopter.pid" ) < /dev/null > /dev/null 2>&1 &
"""


def test_a_pid_file_written_after_the_launcher_returned_is_waited_for(tmp_path: Path) -> None:
    launcher = tmp_path / "run_arducopter.sh"
    launcher.write_text(LATE_LAUNCHER)
    launcher.chmod(0o755)
    run_dir = tmp_path / "run"
    try:
        sitl = Sitl("ardupilot", launcher, run_dir, [])
        assert len(sitl.pids) == 1 and _pid_alive(sitl.pids[0])
        pid = sitl.pids[0]
        sitl.stop()
        assert not _pid_alive(pid)
    finally:  # whatever happened, the stand-in simulator does not outlive the test
        time.sleep(0.4)
        with contextlib.suppress(OSError, ValueError):
            os.kill(int((run_dir / "arducopter.pid").read_text()), signal.SIGKILL)


def test_run_directories_are_never_shared(tmp_path: Path) -> None:
    base = tmp_path / "sitl_flight-ardupilot-20261224-132022-28987"
    assert unique_dir(base) == base
    base.mkdir()
    assert unique_dir(base) == base.with_name(base.name + "-2")
    base.with_name(base.name + "-2").mkdir()
    assert unique_dir(base) == base.with_name(base.name + "-3")
