"""bench/cpu_cap.py: the share of a core as the kernel's CFS quota and period, written to a cgroup
directory (a temporary directory standing in for /sys/fs/cgroup; the benchmark itself moves a
real process into a real group, which needs root and is not a test)."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.cpu_cap import MIN_QUOTA_US, Cap, cap_for, capped_group, find_cpu_root, move, read_throttling


@pytest.mark.parametrize(("share", "period_us"), [(1.0, 1000), (0.5, 2000), (0.2, 5000),
                                                  (0.1, 10000), (0.05, 20000), (0.3, 3333)])
def test_cap_keeps_the_kernels_minimum_quota_and_stretches_the_period(share: float,
                                                                      period_us: int) -> None:
    cap = cap_for(share)
    assert cap == Cap(1000, period_us)
    assert cap.quota_us == MIN_QUOTA_US == 1000
    assert cap.share == pytest.approx(share, rel=1e-3)


@pytest.mark.parametrize("share", [0.0, -0.1, 1.5, 0.0005])
def test_cap_refuses_a_share_out_of_range(share: float) -> None:
    with pytest.raises(ValueError, match="share"):
        cap_for(share)


def v1_tree(tmp_path: Path) -> Path:
    cpu = tmp_path / "cpu"
    cpu.mkdir()
    for name in ("cpu.cfs_quota_us", "cpu.cfs_period_us", "cgroup.procs"):
        (cpu / name).write_text("")
    return cpu


def test_v1_group_gets_period_and_quota_and_is_removed(tmp_path: Path) -> None:
    root = v1_tree(tmp_path)
    assert find_cpu_root(tmp_path) == (root, 1)
    with capped_group(0.2, name="g", fs=tmp_path) as (group, cap):
        assert group == root / "g"
        assert (group / "cpu.cfs_period_us").read_text() == "5000\n"
        assert (group / "cpu.cfs_quota_us").read_text() == "1000\n"
        assert cap.share == pytest.approx(0.2)
        move(group, 4242)
        assert (group / "cgroup.procs").read_text() == "4242\n"
        # A real cgroup's files vanish with it; a temporary directory's must go first.
        for f in group.iterdir():
            f.unlink()
    assert not (root / "g").exists()


def test_v2_group_writes_cpu_max(tmp_path: Path) -> None:
    (tmp_path / "cgroup.controllers").write_text("cpuset cpu io memory pids\n")
    assert find_cpu_root(tmp_path) == (tmp_path, 2)
    with capped_group(0.1, name="g", fs=tmp_path) as (group, _cap):
        assert (group / "cpu.max").read_text() == "1000 10000\n"
        for f in group.iterdir():
            f.unlink()


def test_no_cpu_controller_is_a_clear_error(tmp_path: Path) -> None:
    (tmp_path / "cgroup.controllers").write_text("memory pids\n")
    with pytest.raises(OSError, match="no cpu controller"):
        find_cpu_root(tmp_path)
    with pytest.raises(OSError, match="no cgroup cpu controller"):
        find_cpu_root(tmp_path / "missing")


def test_throttling_counters_are_read(tmp_path: Path) -> None:
    (tmp_path / "cpu.stat").write_text("nr_periods 94\nnr_throttled 81\nthrottled_time 199689857\n")
    assert read_throttling(tmp_path) == {"nr_periods": 94, "nr_throttled": 81,
                                         "throttled_time": 199689857}
    assert read_throttling(tmp_path / "gone") == {}
