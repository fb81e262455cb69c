"""bench/sitl/pairs.py: the paired table and its ratios on hand-made flight summaries (the
flights themselves are a benchmark, not a test). A pair is fair when its two hand-overs on the
boot clock are within 1 s; the target is render's time to declare at most 1.2 times truth's."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest

from bench.sitl.pairs import (
    Pair,
    first_camera,
    flight_dir,
    load_pairs,
    main,
    ratio,
    side_from_summary,
    summary_line,
    table_lines,
    verdict,
)


def _summary(t: float | None = 10.0, error: float = 0.1, engaged: float = 132.0,
             **extra: Any) -> dict[str, Any]:
    return {"declared": t is not None, "error_at_declaration_m": error, "speed_at_declaration_m_s": 0.08,
            "declared_time_s": t, "engaged_at_boot_s": engaged,
            "load_average": {"start": [4.5, 3.0, 2.0], "end": [5.5, 3.0, 2.0]}, "not_done": [], **extra}


def _pair(t_truth: float | None, t_render: float | None, *, at: float = 130.0, engaged_render: float = 132.0,
          error_render: float = 0.1) -> Pair:
    return Pair(at_s=at, truth=side_from_summary(_summary(t_truth)),
                render=side_from_summary(_summary(t_render, error_render, engaged_render)))


def test_a_side_reads_the_declaration_hand_over_detector_and_replay() -> None:
    det = {"cpu_percent": 41.5, "latency_ms_homing": {"p50_median": 112.0, "p99_max": 230.5, "max": 300.0}}
    s = side_from_summary(_summary(18.1, detect=det), {"declared_without_speed_clause_s": 13.5})
    assert (s.declared, s.error_m, s.speed_m_s, s.time_s, s.engaged_boot_s) == (True, 0.1, 0.08, 18.1, 132.0)
    assert (s.load_start, s.load_end) == (4.5, 5.5)
    assert (s.detect_p50_ms, s.detect_p99_ms, s.detect_cpu_percent) == (112.0, 230.5, 41.5)
    assert s.nospeed_time_s == 13.5
    undeclared = side_from_summary(_summary(None, not_done=["no arrival declared"]))
    assert (undeclared.declared, undeclared.time_s, undeclared.error_m) == (False, None, None)
    assert undeclared.note == "no arrival declared"


def test_the_ratio_is_render_over_truth_for_fair_pairs_where_both_declared() -> None:
    assert ratio(_pair(10.0, 12.0)) == pytest.approx(1.2)
    assert ratio(_pair(12.0, 10.0)) == pytest.approx(10.0 / 12.0)
    assert ratio(_pair(10.0, 12.0, engaged_render=133.0)) == pytest.approx(1.2)  # 1.0 s apart: fair
    assert ratio(_pair(10.0, 12.0, engaged_render=133.5)) is None  # 1.5 s apart: different noise
    assert ratio(_pair(None, 12.0)) is None
    assert ratio(_pair(10.0, None)) is None
    assert ratio(Pair(at_s=130.0, truth=None, render=side_from_summary(_summary(12.0)))) is None


def test_the_verdict_averages_the_fair_pairs_and_counts_every_render_flight() -> None:
    pairs = [_pair(10.0, 12.0), _pair(20.0, 20.0), _pair(15.0, 30.0),
             _pair(10.0, 50.0, engaged_render=140.0),  # unfair: not in the ratios
             _pair(None, 25.0, error_render=0.35)]  # truth never declared; render outside 0.3 m
    v = verdict(pairs)
    assert v.ratios == pytest.approx([1.2, 1.0, 2.0])
    assert v.mean_ratio == pytest.approx(4.2 / 3)
    assert v.median_ratio == pytest.approx(1.2)
    assert v.geometric_mean_ratio == pytest.approx((1.2 * 1.0 * 2.0) ** (1.0 / 3.0))
    assert v.ratio_of_means == pytest.approx(62.0 / 45.0)
    assert (v.render_within, v.render_flown, v.pairs_compared, v.pairs) == (4, 5, 3, 5)
    assert summary_line(v).endswith("NOT MET")


def test_met_needs_every_render_within_the_radius_and_a_ratio_of_mean_times_at_most_1_2() -> None:
    assert summary_line(verdict([_pair(10.0, 12.0), _pair(10.0, 12.0)])).endswith(": MET")
    assert summary_line(verdict([_pair(10.0, 12.1), _pair(10.0, 12.0)])).endswith("NOT MET")
    # Twice as slow in one pair, twice as fast in the other: the mean of the ratios is 1.25
    # (over 1.2), the ratio of the mean times (20 + 10) / (10 + 20) = 1: the verdict is on the latter.
    swapped = verdict([_pair(10.0, 20.0), _pair(20.0, 10.0)])
    assert swapped.mean_ratio == pytest.approx(1.25)
    assert summary_line(swapped).endswith(": MET")
    # and the other way: ratios 1.0 and 1.0 + a long slow pair dominate the mean times
    slow_long = verdict([_pair(10.0, 10.0), _pair(10.0, 10.0), _pair(60.0, 80.0)])
    assert slow_long.mean_ratio == pytest.approx((1.0 + 1.0 + 80.0 / 60.0) / 3)  # 1.11: under 1.2
    assert slow_long.ratio_of_means == pytest.approx(100.0 / 80.0)  # 1.25: over
    assert summary_line(slow_long).endswith("NOT MET")
    outside = _pair(10.0, 10.0, error_render=0.31)
    assert summary_line(verdict([_pair(10.0, 10.0), outside])).endswith("NOT MET")
    assert summary_line(verdict([_pair(10.0, None)])).endswith("NOT MET")


def test_the_table_has_a_line_a_pair_with_its_ratio() -> None:
    lines = table_lines([_pair(10.0, 12.0), _pair(10.0, 12.0, at=140.0, engaged_render=145.0)])
    assert len(lines) == 4
    cells = lines[2].split("|")[1:-1]
    assert cells[0].strip() == "130"
    assert cells[2].strip() == "yes, 0.100, 0.080, 10.0"
    assert cells[5].strip() == "1.20"
    assert lines[3].split("|")[6].strip() == "- (hand-overs apart)"


def test_the_cameras_alternate_which_flies_first() -> None:
    assert [first_camera(i) for i in range(4)] == ["truth", "render", "truth", "render"]


def test_load_pairs_reads_the_series_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for cam, t in (("truth", 10.0), ("render", 11.0)):
        run = flight_dir(tmp_path, 130.0, cam) / "run-1"
        run.mkdir(parents=True)
        (run / "summary.json").write_text(json.dumps(_summary(t)), encoding="utf-8")
    run = flight_dir(tmp_path, 140.0, "render") / "run-1"
    run.mkdir(parents=True)
    (run / "summary.json").write_text(json.dumps(_summary(12.0)), encoding="utf-8")  # truth not yet
    (flight_dir(tmp_path, 150.0, "render") / "run-1").mkdir(parents=True)  # flying: no summary yet
    pairs = load_pairs(tmp_path)
    assert [p.at_s for p in pairs] == [130.0, 140.0]
    assert ratio(pairs[0]) == pytest.approx(1.1)
    assert pairs[1].truth is None and pairs[1].render is not None and ratio(pairs[1]) is None
    assert main(["table", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "over 1 of 2 pairs" in out and "mean 1.10" in out and "geometric mean 1.10" in out
    assert main(["table", str(tmp_path / "missing")]) == 2



def test_a_wider_fair_tolerance_counts_pairs_handed_over_further_apart() -> None:
    # ArduCopter: the companion's own start-up (2-5 s at a load of 15) sets its first HOMING,
    # so two interleaved flights at one S hand over seconds apart; --fair-s inf compares them all.
    pairs = [_pair(10.0, 12.0), _pair(10.0, 30.0, engaged_render=135.0)]  # 3 s apart
    assert verdict(pairs).ratios == pytest.approx([1.2])
    assert verdict(pairs, 3.0).ratios == pytest.approx([1.2, 3.0])
    assert verdict(pairs, math.inf).ratio_of_means == pytest.approx(42.0 / 20.0)
    assert "(hand-overs apart)" in table_lines(pairs)[-1]
    assert "(hand-overs apart)" not in table_lines(pairs, math.inf)[-1]
