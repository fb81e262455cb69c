"""bench/sitl/runs.py: the --runs table and its verdict on hand-made run records (the flights
themselves are a benchmark, not a test). The targets are the issue's: every run declared within
0.3 m, under 0.2 m/s, within 60 s."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import pytest

from bench.sitl.cli import main, parse_args
from bench.sitl.runs import RunRow, misses, row_from_summary, summary_line, table_lines


def _summary(error: float = 0.06, speed: float = 0.05, t: float = 10.2, **extra: Any) -> dict[str, Any]:
    return {"declared": True, "error_at_declaration_m": error, "speed_at_declaration_m_s": speed,
            "declared_time_s": t, "handover": {"mode": "LOITER"},
            "load_average": {"start": [7.5, 6.0, 5.0]}, "not_done": [],
            "companion": {"exit_status": 0, "cpu_percent_homing": 12.3}, **extra}


def _row(i: int, **kw: Any) -> RunRow:
    return row_from_summary(i, 0, _summary(**kw))


def test_a_row_reads_the_declaration_the_hand_over_and_the_load() -> None:
    row = row_from_summary(2, 0, _summary())
    assert (row.run, row.declared, row.error_m, row.speed_m_s, row.time_s) == (2, True, 0.06, 0.05, 10.2)
    assert (row.handover, row.load_1min, row.companion_cpu) == ("LOITER", 7.5, 12.3)
    line = table_lines([row])[2]
    assert line.split("|")[1:-1] == [" 2 ", " yes ", " 0.060 ", " 0.050 ", " 10.2 ", " LOITER ",
                                     " 12.3 ", " 7.5 ", " 0 ", " yes "]
    # a summary from before the CPU was sampled: no figure
    assert row_from_summary(2, 0, {**_summary(), "companion": {}}).companion_cpu is None


def test_each_target_is_missed_on_its_own_side_of_the_bound() -> None:
    assert misses(_row(1, error=0.30, speed=0.199, t=60.0)) == []  # within, under, within
    assert misses(_row(1, error=0.301)) == ["error 0.301 m > 0.3 m"]
    assert misses(_row(1, speed=0.2)) == ["speed 0.200 m/s >= 0.2 m/s"]  # "under": 0.2 misses
    assert misses(_row(1, t=60.1)) == ["time 60.1 s > 60 s"]
    assert misses(row_from_summary(1, 1, {"declared": False, "not_done": ["no arrival declared"]})) \
        == ["not declared"]
    # declared, but a figure is missing: it cannot be shown to meet the target
    assert misses(row_from_summary(1, 0, _summary(speed=None))) == ["speed - m/s >= 0.2 m/s"]  # type: ignore[arg-type]


def test_the_summary_passes_only_when_every_wanted_run_met_the_targets() -> None:
    good = [_row(i) for i in range(1, 6)]
    assert summary_line(good, 5).endswith(": PASS")
    assert "5 of 5 runs met them, 5 of 5 declared" in summary_line(good, 5)
    one_fast = [*good[:4], _row(5, speed=0.22)]
    line = summary_line(one_fast, 5)
    assert "4 of 5 runs met them, 5 of 5 declared" in line
    assert "worst declared: 0.060 m, 0.220 m/s, 10.2 s" in line
    assert line.endswith(": FAIL")
    # Ctrl-C after four good runs: the fifth never flew
    assert summary_line(good[:4], 5).endswith(": FAIL")


def test_a_failed_set_up_is_a_row_that_says_where() -> None:
    row = row_from_summary(3, 3, {"error": "no GPS fix within 90 s", "phase": "arm and take off",
                                  "load_average": {"start": [24.0, 20.0, 15.0]}})
    assert not row.declared and row.handover is None and row.exit_status == 3
    cells = table_lines([row])[2].split("|")[1:-1]
    assert cells[1:5] == [" no ", " - ", " - ", " - "]
    assert cells[-1] == " no: not declared (arm and take off: no GPS fix within 90 s) "
    assert "0 of 1 declared" in summary_line([row], 1)


def test_runs_needs_a_fresh_sitl_each_time(capsys: pytest.CaptureFixture[str]) -> None:
    assert parse_args(["--autopilot", "ardupilot", "--runs", "5"]).runs == 5
    for bad in (["--runs", "0"], ["--runs", "2", "--connect"]):
        with pytest.raises(SystemExit) as exc:
            parse_args(["--autopilot", "ardupilot", *bad])
        assert exc.value.code == 2
        assert "--runs N needs N >= 1 and --launch" in capsys.readouterr().err


def test_runs_flies_each_run_and_tables_them_all(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # A launcher that is not there: each run fails at its launch (exit 3, nothing started),
    # the next run is still flown, and the table and the JSON hold both.
    out = tmp_path / "out"
    code = main(["--autopilot", "ardupilot", "--runs", "2", "--ardupilot-launcher",
                 str(tmp_path / "no_launcher.sh"), "--out", str(out), "--json", str(tmp_path / "r.json")])
    assert code == 1
    printed = capsys.readouterr().out
    assert "##### run 2 of 2" in printed
    assert "0 of 2 runs met them, 0 of 2 declared: FAIL" in printed
    got = json.loads((tmp_path / "r.json").read_text())
    rows = [(r["run"], r["exit_status"], r["declared"]) for r in got["table"]]
    assert rows == [(1, 3, False), (2, 3, False)]
    assert all("launch the SITL: launcher" in r["note"] for r in got["table"])
    assert (out / "run-1" / "summary.json").is_file() and (out / "run-2" / "sitl_flight.log").is_file()


def test_the_companion_s_cpu_is_taken_over_its_sampled_span() -> None:
    """CompanionProcess.cpu_percent: the CPU seconds between the first and the last sample over
    their monotonic span (1.5 CPU s over 10 s: 15 %), none under 2 s of samples; poll samples a
    live process (this one's CPU time grows) and not a finished one."""
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415

    from bench.sitl.companion import CompanionProcess  # noqa: PLC0415

    c = CompanionProcess.__new__(CompanionProcess)
    c.cpu_samples = [(100.0, 3.0), (105.0, 3.6), (110.0, 4.5)]
    assert c.cpu_percent() == 15.0
    assert c.cpu_percent(since_s=104.0) == 18.0  # from the first sample after HOMING began
    assert c.cpu_percent(since_s=109.0) is None
    c.cpu_samples = [(100.0, 3.0), (101.5, 3.6)]
    assert c.cpu_percent() is None
    spin = "import time\nt = time.time()\nwhile time.time() - t < 1.5: pass"
    busy = subprocess.Popen([sys.executable, "-c", spin])
    try:
        c.proc, c.exited_s, c.cpu_samples = busy, None, []
        c.poll()
        time.sleep(0.6)
        c.poll()
        assert len(c.cpu_samples) == 2 and c.cpu_samples[1][1] > c.cpu_samples[0][1]
        busy.wait(10.0)
        c.poll()
        assert len(c.cpu_samples) == 2  # finished: not sampled
    finally:
        busy.kill()
        busy.wait()
