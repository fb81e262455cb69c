"""``homing bench``: the bench file, its episodes, the table rows and the CLI function."""

from __future__ import annotations

import argparse
import dataclasses
import gzip
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion.errors import ConfigError
from sim.bench.command import add_parser, load_bench
from sim.bench.table import ROW_COLUMNS, EpisodeCase, floor_time_s, format_table, summarise

CONFIGS = Path(__file__).resolve().parents[4] / "configs"
WORLDS = CONFIGS / "worlds"


def write_bench(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "b.yaml"
    path.write_text(f"worlds: [{WORLDS / 'default.yaml'}]\ncontrollers: [robust]\n{text}",
                    encoding="utf-8")
    return path


@pytest.mark.parametrize(("text", "key", "reason"), [
    ("startz: 3\n", "startz", "did you mean 'starts'"),
    ("noise_deg: [0, fast]\n", "noise_deg[1]", "expected a number"),
    ("dropout: [1.5]\n", "dropout[0]", "<= 1"),
    ("starts: 0\n", "starts", ">= 1"),
    ("min_dist_m: 9\nmax_dist_m: 4\n", "max_dist_m", "above min_dist_m"),
    ("noise_deg: []\n", "noise_deg", "at least one"),
])
def test_bench_file_errors_name_the_key(tmp_path: Path, text: str, key: str, reason: str) -> None:
    with pytest.raises(ConfigError) as err:
        load_bench(write_bench(tmp_path, text))
    assert f": {key}: " in str(err.value)
    assert reason in str(err.value)


def test_bench_unknown_controller_names_its_index(tmp_path: Path) -> None:
    path = tmp_path / "b.yaml"
    path.write_text(f"worlds: [{WORLDS / 'default.yaml'}]\ncontrollers: [robust, alvv]\n")
    with pytest.raises(ConfigError, match=r"controllers\[1\]: unknown controller 'alvv'"):
        load_bench(path)


def test_bench_missing_world_names_its_index(tmp_path: Path) -> None:
    path = tmp_path / "b.yaml"
    path.write_text("worlds: [nowhere.yaml]\ncontrollers: [robust]\n")
    with pytest.raises(ConfigError, match=r"worlds\[0\]: .*cannot read"):
        load_bench(path)


def test_bench_episodes_cross_every_axis_and_share_seeds_across_controllers() -> None:
    bench = load_bench(CONFIGS / "bench" / "standard.yaml", starts_override=2)
    pairs = bench.cases()
    f = bench.file
    unicycle = sum(w.vehicle.model == "unicycle" for w in bench.worlds)
    per_start = len(f.noise_deg) * len(f.dropout)
    want = 2 * per_start * (len(bench.worlds) * len(f.controllers) - unicycle * 2)
    assert len(pairs) == want
    seeds: dict[tuple[str, int, float, float], set[int]] = {}
    for _, c in pairs:
        seeds.setdefault((c.world, c.start_index, c.noise_deg, c.dropout), set()).add(c.seed)
    assert all(len(s) == 1 for s in seeds.values())
    assert len({next(iter(s)) for s in seeds.values()}) == len(seeds)
    assert not any(c.controller in ("alv", "tron") and "unicycle" in c.world for _, c in pairs)


def test_floor_time_on_hand_computed_cases() -> None:
    # 10 m at 3 m/s^2 and 5 m/s: 5/3 s up to speed (4.17 m), 5/3 s down, 1.67 m at 5 m/s.
    assert floor_time_s(10.0, 3.0, 5.0) == pytest.approx(5 / 3 + 5 / 3 + (10 - 25 / 3) / 5)
    # 3 m never reaches 5 m/s: 1.5 m up in 1 s, 1.5 m down in 1 s.
    assert floor_time_s(3.0, 3.0, 5.0) == pytest.approx(2.0)
    v, a = 5.0, 3.0
    assert floor_time_s(v * v / a, a, v) == pytest.approx(2 * v / a)  # the two profiles meet
    assert floor_time_s(0.0, a, v) == 0.0


def metrics(arrived: bool, t: float | None, viol: int, path: float, final: float,
            t01: float | None, declared_at: float | None = None,
            declared_speed: float | None = None) -> dict[str, Any]:
    return {"arrived": arrived, "time_to_arrival_s": t, "fov_violations": viol,
            "path_length_m": path, "straight_line_m": 10.0, "final_error_m": final,
            "time_to_0p1m_s": t01, "declared_arrived": declared_at is not None,
            "error_at_declaration_m": declared_at, "speed_at_declaration_m_s": declared_speed}


def test_summarise_rows_on_hand_made_episodes() -> None:
    case = EpisodeCase("w", 0, "robust", 0.5, 0.0, 1, 3.0, 5.0)
    other = EpisodeCase("w", 0, "paper", 0.5, 0.0, 1, 3.0, 5.0)
    ms = [metrics(True, 10.0, 0, 12.0, 0.1, 9.0, 0.12, 0.05),
          metrics(True, 20.0, 3, 14.0, 0.2, None, 0.21, 0.31),
          metrics(False, None, 1, 30.0, 4.0, None, None, 0.9),  # not declared: not counted
          metrics(False, None, 0, 5.0, 2.0, None, 1.9),
          metrics(True, 7.0, 0, 11.0, 0.05, 6.0)]
    rows = summarise([case] * 4 + [other], ms, ["paper", "robust"])
    assert [r["controller"] for r in rows] == ["paper", "robust"]
    r = rows[1]
    assert set(r) == set(ROW_COLUMNS)
    assert r["episodes"] == 4 and r["arrival_rate"] == 0.5
    assert r["declared_rate"] == 0.75 and r["max_declaration_error_m"] == 1.9
    assert r["max_declaration_speed_m_s"] == 0.31  # the fastest of the declared episodes
    assert r["vehicle_errors"] is True
    assert rows[0]["declared_rate"] == 0.0 and rows[0]["max_declaration_error_m"] is None
    assert rows[0]["max_declaration_speed_m_s"] is None
    assert r["fov_violation_share"] == 0.5
    assert r["median_time_s"] == 15.0 and r["p90_time_s"] == 19.0
    assert r["median_time_0p1m_s"] == 9.0
    assert r["path_ratio"] == 1.3  # median of 1.2 and 1.4
    assert r["median_final_error_m"] == pytest.approx(1.1)
    floor = floor_time_s(10.0, 3.0, 5.0)
    assert r["floor_ratio"] == pytest.approx(round(15.0 / floor, 2))
    assert rows[0]["p90_time_s"] == 7.0
    table = format_table(rows)
    assert "robust" in table.splitlines()[2] and "50.0%" in table.splitlines()[2]
    assert "75.0%" in table.splitlines()[2] and " on " in table.splitlines()[2]
    assert "vdecl" in table.splitlines()[0] and " 0.310 " in table.splitlines()[2]


def test_vehicle_errors_off_and_on_are_rows_of_their_own() -> None:
    on = EpisodeCase("w", 0, "robust", 0.5, 0.0, 1, 3.0, 5.0, vehicle_errors=True)
    off = EpisodeCase("w", 0, "robust", 0.5, 0.0, 1, 3.0, 5.0, vehicle_errors=False)
    ms = [metrics(True, 10.0, 0, 12.0, 0.1, 9.0, 0.1), metrics(False, None, 0, 12.0, 0.4, None)]
    rows = summarise([off, on], ms, ["robust"])
    assert [(r["vehicle_errors"], r["arrival_rate"]) for r in rows] == [(True, 0.0), (False, 1.0)]
    assert on.key != off.key


def test_quick_bench_runs_via_the_cli_function(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    parser = argparse.ArgumentParser(prog="homing")
    add_parser(parser.add_subparsers(dest="command", required=True))
    out = tmp_path / "quick.json"
    args = parser.parse_args(["bench", str(CONFIGS / "bench" / "quick.yaml"), "--starts", "1",
                              "--max-time", "3", "--processes", "1", "--quiet", "--json",
                              str(out), "--per-episode"])

    code = args.func(args)

    assert code == 0
    data = json.loads(out.read_text())
    bench = load_bench(CONFIGS / "bench" / "quick.yaml", starts_override=1)
    f = bench.file
    assert len(data["rows"]) == len(f.controllers) * len(f.noise_deg) * len(f.dropout)
    assert {(r["controller"], r["noise_deg"], r["dropout"]) for r in data["rows"]} == {
        (c, n, d) for c in f.controllers for n in f.noise_deg for d in f.dropout}
    for row in data["rows"]:
        assert list(row) == list(ROW_COLUMNS)
        assert row["episodes"] == len(f.worlds)
        mine = [e for e in data["per_episode"] if (e["controller"], e["noise_deg"], e["dropout"])
                == (row["controller"], row["noise_deg"], row["dropout"])]
        assert len(mine) == row["episodes"]
        # 3 s is too short to fly 5 m and hold for 1 s: no episode arrives, and the row says so.
        assert not any(e["arrived"] for e in mine)
        assert row["arrival_rate"] == 0.0 and row["median_time_s"] is None
    assert len(data["per_episode"]) == data["episodes"] == len(bench.episodes())
    assert all(math.isclose(e["sim_time_s"], 3.0, abs_tol=0.05) for e in data["per_episode"])
    printed = capsys.readouterr().out
    assert printed.count("\n") >= len(data["rows"]) + 1
    assert "tron" in printed and "T/floor" in printed


def test_parts_of_a_bench_are_the_whole_bench() -> None:
    whole = load_bench(CONFIGS / "bench" / "standard.yaml", starts_override=4)
    tail = load_bench(CONFIGS / "bench" / "standard.yaml", starts_override=4, first_start=3)
    head = [c for c in whole.cases() if c[1].start_index < 3]

    def key(pair: Any) -> tuple[Any, ...]:
        spec, case = pair
        return (case.world, case.start_index, case.controller, case.noise_deg, case.dropout,
                case.seed, tuple(spec.start_m))

    assert sorted(map(key, whole.cases())) == sorted(map(key, head + tail.cases()))
    assert {c.start_index for _, c in tail.cases()} == {3}


def test_first_start_beyond_the_starts_names_the_key(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"starts.*first start 5"):
        load_bench(write_bench(tmp_path, "starts: 5\n"), first_start=5)


def test_merged_parts_give_the_rows_of_the_whole_run(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    parser = argparse.ArgumentParser(prog="homing")
    add_parser(parser.add_subparsers(dest="command", required=True))
    # Long enough for the robust field to arrive from both starts (19 and 33 s), so the time
    # columns are compared too: at 2 s they were all empty.
    quick = tmp_path / "small.yaml"
    quick.write_text(f"worlds: [{WORLDS / 'paper_fig3_2d.yaml'}]\nstarts: 2\nnoise_deg: [0.0]\n"
                     "dropout: [0.0]\ncontrollers: [robust]\n", encoding="utf-8")
    parts = tmp_path / "parts"
    parts.mkdir()
    common = ["--starts", "2", "--max-time", "36", "--processes", "1", "--quiet", "--per-episode"]

    def run(*extra: str) -> dict[str, Any]:
        out = parts / f"run{len(list(parts.iterdir()))}.json"
        args = parser.parse_args(["bench", str(quick), *common, "--json", str(out), *extra])
        assert args.func(args) == 0
        data: dict[str, Any] = json.loads(out.read_text())
        data["_path"] = str(out)
        return data

    whole = run()
    first = run("--starts", "1")
    second = run("--first-start", "1")
    merged_path = tmp_path / "merged.json"
    args = parser.parse_args(["bench", "--merge", first["_path"], second["_path"], "--json",
                              str(merged_path)])
    capsys.readouterr()

    assert args.func(args) == 0
    merged = json.loads(merged_path.read_text())
    assert merged["rows"] == whole["rows"]
    assert merged["rows"] != first["rows"] and merged["rows"] != second["rows"]
    arrivals = [e["time_to_arrival_s"] for part in (first, second) for e in part["per_episode"]
                if e["controller"] == "robust"]
    (robust,) = merged["rows"]
    assert None not in arrivals and robust["median_time_s"] == pytest.approx(
        sum(arrivals) / 2, abs=0.01)  # the median of two: one arrival from each part
    assert merged["episodes"] == whole["episodes"] == first["episodes"] + second["episodes"]
    assert "merged from 2 runs" in capsys.readouterr().out

    packed = tmp_path / "merged.json.gz"
    args = parser.parse_args(["bench", "--merge", first["_path"], second["_path"], "--json",
                              str(packed), "--per-episode"])
    assert args.func(args) == 0
    assert json.loads(gzip.decompress(packed.read_bytes()))["rows"] == whole["rows"]
    capsys.readouterr()

    again = parser.parse_args(["bench", "--merge", first["_path"], first["_path"]])
    assert again.func(again) == 2
    assert "is also in" in capsys.readouterr().err


def test_summarise_splits_violations_by_recoverability() -> None:
    def harsh(recoverable: bool | None) -> EpisodeCase:
        return EpisodeCase("w", 0, "robust", 0.0, 0.0, 1, 3.0, 5.0, recoverable=recoverable)

    def m(viol: int, excess: float) -> dict[str, Any]:
        return {**metrics(True, 10.0, viol, 12.0, 0.1, 9.0), "max_fov_excess_deg": excess}

    cases = [harsh(True), harsh(True), harsh(True), harsh(False), harsh(False)]
    ms = [m(0, 0.0), m(4, 0.7), m(0, 0.0), m(10, 3.5), m(0, 0.0)]
    (row,) = summarise(cases, ms, ["robust"])
    assert row["recoverable_episodes"] == 3
    assert row["fov_violation_share_recoverable"] == pytest.approx(1 / 3, abs=1e-4)
    assert row["max_fov_excess_deg_recoverable"] == 0.7
    assert row["fov_violation_share_unrecoverable"] == 0.5
    assert row["max_fov_excess_deg"] == 3.5 and row["median_frames_out"] == 7.0
    assert row["fov_violation_share"] == 0.4
    assert "viol_rec" in format_table([row]).splitlines()[0]
    # Without labels (the standard bench) the split is absent, and so are its columns.
    (plain,) = summarise([harsh(None)] * 2, ms[:2], ["robust"])
    assert plain["recoverable_episodes"] is None and plain["fov_violation_share_recoverable"] is None
    assert "viol_rec" not in format_table([plain]).splitlines()[0]
    assert plain["recoverable_truth_episodes"] is None
    assert "viol_rec_truth" not in format_table([row]).splitlines()[0]
    # With the tracked label the truth label's split is a column pair of its own.
    tracked = [dataclasses.replace(c, recoverable_truth=t)
               for c, t in zip(cases, [True, True, True, True, False], strict=True)]
    (both,) = summarise(tracked, ms, ["robust"])
    assert both["recoverable_episodes"] == 3
    assert both["recoverable_truth_episodes"] == 4
    assert both["fov_violation_share_recoverable_truth"] == 0.5
    assert "viol_rec_truth" in format_table([both]).splitlines()[0]


def test_harsh_bench_starts_near_the_edge_moving_both_ways(tmp_path: Path) -> None:
    from sim.lockstep.world import cone_offset  # noqa: PLC0415

    (tmp_path / "b.yaml").write_text(
        f"worlds: [{CONFIGS / 'worlds' / 'four_10m.yaml'}]\nrandom_worlds: 1\n"
        "random_world_seed: 100\nstarts: 2\nmin_dist_m: 3.0\nmax_dist_m: 10.0\n"
        "edge_deg: [1.0, 3.0]\nstart_speed_m_s: [1.0, 2.0]\n"
        "start_directions: [widening, random]\ncontrollers: [robust]\n")
    bench = load_bench(tmp_path / "b.yaml")
    assert [len(s) for s in bench.starts] == [4, 4]
    for world, starts, vels in zip(bench.worlds, bench.starts, bench.velocities, strict=True):
        half = world.camera.fov_deg / 2
        for n, (start, v) in enumerate(zip(starts, vels, strict=True)):
            worst, _ = cone_offset(start, world.landmarks_m, world.landmark_ids)
            assert 1.0 <= half - np.degrees(worst) <= 3.0
            assert v is not None and 1.0 <= float(np.linalg.norm(v)) <= 2.0
            if n % 2 == 1:  # the same position, once per direction
                np.testing.assert_array_equal(start, starts[n - 1])
                assert not np.allclose(v / np.linalg.norm(v),
                                       vels[n - 1] / np.linalg.norm(vels[n - 1]))


def test_tracked_labels_replay_the_witness_per_condition(tmp_path: Path) -> None:
    """recoverability_camera: tracked: per (start, noise), a start recoverable on the truth is
    recoverable only if its witness, replayed through the companion's camera with that
    condition's noise and seed, keeps every landmark in view; an unrecoverable start stays so;
    the truth label is kept beside it and the table shows both."""
    from sim.lockstep.recoverability import replay_frames_out  # noqa: PLC0415

    (tmp_path / "b.yaml").write_text(
        f"worlds: [{CONFIGS / 'worlds' / 'four_10m.yaml'}]\nstarts: 4\nmin_dist_m: 3.0\n"
        "max_dist_m: 10.0\nedge_deg: [1.0, 3.0]\nstart_speed_m_s: [0.5, 2.5]\n"
        "recoverability: true\nrecoverability_camera: tracked\nnoise_deg: [0.0, 3.0]\n"
        "controllers: [robust]\n")
    bench = load_bench(tmp_path / "b.yaml")
    verdicts = bench.recoveries(processes=1)
    labels = bench.tracked_labels(verdicts, processes=1)
    assert set(labels) == {(0, s, n, 0) for s in range(4) for n in range(2)}
    # Not vacuous: some episodes keep the label, and some starts recoverable on the truth
    # lose it at 3 deg (the tracked aim wanders by more than their room).
    assert any(labels.values())
    assert any(not labels[(0, s, 1, 0)] and labels[(0, s, 0, 0)] for s in range(4))
    world = bench.worlds[0]
    for (_, s, n, _), label in labels.items():
        verdict = verdicts[(0, s)]
        if verdict.margin_deg < bench.file.recoverable_margin_deg:
            assert label is False
            continue
        v0 = bench.velocities[0][s]
        assert v0 is not None
        frames = replay_frames_out(world, bench.starts[0][s], v0, verdict,
                                   world.mission.control.max_accel, "mean",
                                   bench.file.noise_deg[n], 0.0, bench.seed(0, s, n, 0),
                                   "mission")
        assert label == (frames == 0)
    cases = [case for _, case in bench.cases(bench.recoverability(processes=1), labels)]
    for case in cases:
        n = bench.file.noise_deg.index(case.noise_deg)
        assert case.recoverable == labels[(0, case.start_index, n, 0)]
        truth = verdicts[(0, case.start_index)].margin_deg >= bench.file.recoverable_margin_deg
        assert case.recoverable_truth == truth
