"""A CPU-bandwidth cap for one process (Linux cgroups, CFS quota): the companion given a share of
one core, as on a small computer where the camera pipeline takes the rest.

Used by bench/cpu_share.py. Needs write access to the cgroup file system (root, or a delegated
cgroup). cgroup v1 (``/sys/fs/cgroup/cpu/``: ``cpu.cfs_period_us`` and ``cpu.cfs_quota_us``) and
cgroup v2 (``/sys/fs/cgroup/``: ``cpu.max`` = ``"QUOTA PERIOD"``, the cpu controller enabled in
the parent's ``cgroup.subtree_control``) are both handled.

What it is and is not: the kernel lets the group run for ``quota`` microseconds in every
``period``, then stops it until the next period. A process capped at 20 % therefore gets the
CPU time of a core 5x slower on average, but in bursts at this machine's full speed with gaps
of up to ``period - quota`` between them, where a slower core would run it continuously and
slower. The kernel's smallest quota is 1 ms (``cpu.cfs_quota_us`` refuses less), so the cap
keeps the quota at 1 ms and sets the period to 1 ms / share: at 20 % a 5 ms period, at 10 %
10 ms. Caches, memory bandwidth and the vector units of a Raspberry Pi are not modelled.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

MIN_QUOTA_US = 1000
"""The kernel's smallest CFS quota (``cpu.cfs_quota_us``), microseconds."""
MAX_PERIOD_US = 1_000_000
"""The kernel's largest CFS period, microseconds."""


@dataclass(frozen=True)
class Cap:
    """A share of one core as a CFS quota and period, both in microseconds."""

    quota_us: int
    period_us: int

    @property
    def share(self) -> float:
        """The fraction of one core, quota / period."""
        return self.quota_us / self.period_us


def cap_for(share: float) -> Cap:
    """The cap giving ``share`` of one core (0 < share <= 1) with the shortest period the
    kernel allows: the quota at its 1 ms minimum, the period 1 ms / share (rounded to a
    microsecond)."""
    if not 0.0 < share <= 1.0:
        raise ValueError(f"share must be in (0, 1], got {share}")
    period = round(MIN_QUOTA_US / share)
    if period > MAX_PERIOD_US:
        raise ValueError(f"share {share} needs a period of {period} us, over the kernel's "
                         f"{MAX_PERIOD_US} us")
    return Cap(MIN_QUOTA_US, period)


def find_cpu_root(fs: Path = Path("/sys/fs/cgroup")) -> tuple[Path, int]:
    """The cgroup directory under which a capped group can be made, and its version (1 or 2)."""
    v1 = fs / "cpu"
    if (v1 / "cpu.cfs_quota_us").exists():
        return v1, 1
    if (fs / "cgroup.controllers").exists():
        if "cpu" not in (fs / "cgroup.controllers").read_text().split():
            raise OSError(f"cgroup v2 at {fs} has no cpu controller")
        return fs, 2
    raise OSError(f"no cgroup cpu controller under {fs}")


def write_cap(group: Path, version: int, cap: Cap) -> None:
    """Set the group's quota and period (the group directory exists)."""
    if version == 1:
        # The period first: a quota above the current period would otherwise be written first
        # against the old period, which the kernel accepts; the order only matters for v1's
        # hierarchy checks against the parent's quota (none here, the parent is unlimited).
        (group / "cpu.cfs_period_us").write_text(f"{cap.period_us}\n")
        (group / "cpu.cfs_quota_us").write_text(f"{cap.quota_us}\n")
    else:
        (group / "cpu.max").write_text(f"{cap.quota_us} {cap.period_us}\n")


def read_throttling(group: Path) -> dict[str, int]:
    """The group's ``cpu.stat`` counters (v1: nr_periods, nr_throttled, throttled_time in ns;
    v2: nr_periods, nr_throttled, throttled_usec, usage_usec, ...)."""
    out: dict[str, int] = {}
    with contextlib.suppress(OSError):
        for line in (group / "cpu.stat").read_text().splitlines():
            name, _, value = line.partition(" ")
            if value.strip().lstrip("-").isdigit():
                out[name] = int(value)
    return out


@contextlib.contextmanager
def capped_group(share: float, name: str | None = None,
                 fs: Path = Path("/sys/fs/cgroup")) -> Iterator[tuple[Path, Cap]]:
    """A new cgroup capped at ``share`` of one core; removed on exit (after its processes are
    gone: the caller ends them first). Yields the group's directory and its cap; move a
    process into it with :func:`move`."""
    root, version = find_cpu_root(fs)
    cap = cap_for(share)
    group = root / (name or f"homing-cap-{os.getpid()}-{round(share * 1000)}")
    group.mkdir(exist_ok=False)
    try:
        write_cap(group, version, cap)
        yield group, cap
    finally:
        # rmdir only succeeds once the group has no task; the caller ended them.
        with contextlib.suppress(OSError):
            group.rmdir()


def move(group: Path, pid: int) -> None:
    """Move the whole process (all its threads, and the threads it makes later) into the group."""
    (group / "cgroup.procs").write_text(f"{pid}\n")
