"""The demo stops a companion that is still running with SIGINT; `homing fly` then exits 130
(issue 20), which is no failure of the companion, but the same 130 unasked is one."""

from __future__ import annotations

import signal
from pathlib import Path

from sim.demo import companion_failure


def test_128_plus_the_demos_own_signal_is_no_failure(tmp_path: Path) -> None:
    err = tmp_path / "fly.stderr.txt"
    err.write_text("homing fly: STOPPING -> DONE (stopped)\n")
    assert companion_failure(130, err, stopped_by=signal.SIGINT) is None
    assert companion_failure(130, err) == "exit status 130"
    assert companion_failure(143, err, stopped_by=signal.SIGINT) == "exit status 143"
    assert companion_failure(1, err, stopped_by=signal.SIGINT) == "exit status 1"
