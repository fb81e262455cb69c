"""``homing demo`` judges the companion's run, not only the vehicle's arrival."""

from __future__ import annotations

from pathlib import Path

from sim.demo import companion_failure

TRACE = """homing fly: HOMING -> ARRIVED (arrived)
Traceback (most recent call last):
  File "companion/app.py", line 203, in step
companion.errors.LocalProtocolError: unknown px4 mode 'AUTO.LOITER'
"""


def test_a_clean_exit_is_no_failure(tmp_path: Path) -> None:
    err = tmp_path / "fly.stderr.txt"
    err.write_text("homing fly: HOMING -> ARRIVED (arrived)\n")
    assert companion_failure(0, err) is None
    assert companion_failure(None, tmp_path / "missing.txt") is None


def test_a_non_zero_exit_or_a_traceback_is_a_failure(tmp_path: Path) -> None:
    err = tmp_path / "fly.stderr.txt"
    err.write_text("homing fly: HOMING\n")
    assert companion_failure(1, err) == "exit status 1"
    err.write_text(TRACE)
    assert companion_failure(0, err) == "a traceback on stderr"
    assert companion_failure(-2, err) == "exit status -2 and a traceback on stderr"
