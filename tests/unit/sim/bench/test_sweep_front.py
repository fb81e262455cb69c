"""bench/sweep.py's Pareto front on hand-made rows: dominated settings drop out, ties stay,
settings below the arrival floor never enter, and the direction of the margin measure counts."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

SPEC = importlib.util.spec_from_file_location(
    "sweep", Path(__file__).resolve().parents[4] / "bench" / "sweep.py")
assert SPEC is not None and SPEC.loader is not None
sweep = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(sweep)


def row(gain: float, t50: float, median: float, excess: float, rate: float = 1.0) -> dict[str, Any]:
    return {"accel_gain": gain, "damping": 1.0, "guard_margin": 0.0, "rate": rate, "t50_s": t50,
            "median_margin_deg": median, "worst_margin_deg": 20.0, "max_margin_excess_deg": excess}


ROWS = [row(1, 10.0, 30.0, 2.0), row(2, 20.0, 35.0, 1.0), row(3, 30.0, 34.0, 0.5),
        row(4, 5.0, 40.0, 0.0, rate=0.5), row(5, 20.0, 35.0, 1.0)]


def test_front_on_a_higher_is_better_margin() -> None:
    front = sweep.pareto(ROWS, 0.9, "median_margin_deg", True)
    assert [r["accel_gain"] for r in front] == [1, 2, 5]  # 3 is dominated by 2; 4 arrives too rarely


def test_front_on_a_lower_is_better_margin() -> None:
    front = sweep.pareto(ROWS, 0.9, "max_margin_excess_deg", False)
    assert [r["accel_gain"] for r in front] == [1, 2, 5, 3]


def test_arrival_floor_admits_the_fast_setting() -> None:
    front = sweep.pareto(ROWS, 0.5, "median_margin_deg", True)
    assert [r["accel_gain"] for r in front] == [4]  # faster and wider than every other
