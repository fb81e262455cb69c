"""Benchmark: another tree's arrival monitor against this one's, in one process, alternately.

Run: ``.venv/bin/python bench/arrival_ab.py BEFORE_TREE [--ks 4 16] [--blocks 30]``. The steps
(``HomingStep`` and the reported velocity of each control tick) are recorded from the companion
of bench/latency_micro.py (the process benchmark's mission and geometry, 3,000 ticks while
HOMING); then ``BEFORE_TREE/companion/core/arrival.py``'s ``ArrivalMonitor`` (loaded as a
module of its own) and this tree's are fed the same steps in blocks, alternately, each block a
fresh monitor: thread CPU time per ``update``, the minimum and the median over the blocks, and
whether every verdict was the same. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from latency_micro import NOISE_DEG, _Bus, _Clock, _Link, _mission  # bench/ on sys.path

from companion.app import Companion
from companion.core.arrival import ArrivalMonitor
from companion.core.types import BearingFrame, Detection


def recorded_steps(k: int, ticks: int = 3000) -> tuple[list[tuple[float, Any, Any]], Any, str]:
    """(t, HomingStep, velocity) of ``ticks`` HOMING ticks, the thresholds and the smoothing."""
    with tempfile.TemporaryDirectory(prefix="homing-arrival-ab-") as tmp:
        mission, ids, bearings = _mission(k, Path(tmp), "stacked")
    clock = _Clock()
    app = Companion(mission, _Link(), _Bus(), mono=clock, wall=clock)
    rng = np.random.default_rng(3)
    steps: list[tuple[float, Any, Any]] = []
    inner = app.monitor.update

    def record(t_s: float, step: Any, velocity: Any) -> bool:
        steps.append((t_s, step, velocity))
        return inner(t_s, step, velocity)

    for n in range(300 + ticks):
        if n == 300:
            app.monitor.update = record  # type: ignore[method-assign]
        clock.t += 0.02
        if n % 5 in (0, 2, 3):
            b = bearings + math.radians(NOISE_DEG) * rng.standard_normal(bearings.shape)
            b /= np.linalg.norm(b, axis=1, keepdims=True)
            app.ingest(BearingFrame(clock.t, tuple(Detection(i, row)
                                                   for i, row in zip(ids, b, strict=True))))
        app.step(new_frame=n % 5 in (0, 2, 3))
    return steps, app.monitor.thresholds, app.monitor.smoothing


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before", type=Path, help="a checkout of this repository")
    ap.add_argument("--ks", type=int, nargs="+", default=[4, 16])
    ap.add_argument("--blocks", type=int, default=30)
    args = ap.parse_args()
    spec = importlib.util.spec_from_file_location(
        "arrival_before", args.before / "companion" / "core" / "arrival.py")
    assert spec is not None and spec.loader is not None
    before = importlib.util.module_from_spec(spec)
    sys.modules["arrival_before"] = before
    spec.loader.exec_module(before)
    monitors = {"before": before.ArrivalMonitor, "after": ArrivalMonitor}
    for k in args.ks:
        steps, th, smoothing = recorded_steps(k)
        us: dict[str, list[float]] = {"before": [], "after": []}
        verdicts: dict[str, list[bool]] = {}
        for block in range(args.blocks):
            for name in ("before", "after") if block % 2 == 0 else ("after", "before"):
                monitor = monitors[name](th, smoothing)
                t0 = time.thread_time_ns()
                verdicts[name] = [monitor.update(t, s, v) for t, s, v in steps]
                us[name].append((time.thread_time_ns() - t0) / len(steps) / 1e3)
        same = verdicts["before"] == verdicts["after"]
        print(f"k {k:>2}: ArrivalMonitor.update, thread CPU us per call (min / median of "
              f"{args.blocks} blocks of {len(steps)}): before {min(us['before']):.2f} / "
              f"{statistics.median(us['before']):.2f}, after {min(us['after']):.2f} / "
              f"{statistics.median(us['after']):.2f}; verdicts the same: {same} "
              f"({sum(verdicts['after'])} arrived)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
