"""Home snapshot without Zenoh: averaging, refusals, the mission file round trip, the CLI."""

from __future__ import annotations

import argparse
import itertools
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from companion.config import load_mission
from companion.core.snapshot import SnapshotCriteria, summarise_snapshot
from companion.core.types import BearingFrame, Detection, FloatArray
from companion.errors import ConfigError
from companion.io.zenoh_bus import Received
from companion.snapshot import (
    _main,
    add_parser,
    base_mapping,
    collect_frames,
    save_snapshot,
    take_snapshot,
    zenoh_config,
)
from tests.conftest import CONFIGS

TRUTH = {
    "A": np.array([0.2822, -0.4515, 0.8465]),
    "B": np.array([0.2229, 0.5016, 0.8359]),
    "C": np.array([-0.5538, 0.0554, 0.8308]),
}
for _k, _v in TRUTH.items():
    TRUTH[_k] = _v / np.linalg.norm(_v)


def angle_deg(a: FloatArray, b: FloatArray) -> float:
    return math.degrees(math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b)))


def noisy(u: FloatArray, sigma_rad: float, rng: np.random.Generator) -> FloatArray:
    v = u + rng.normal(0.0, sigma_rad, 3)
    v -= (v @ u - 1.0) * u  # keep the perturbation tangent, roughly
    return v / np.linalg.norm(v)


def frames_at(truth: dict[str, FloatArray], n: int, sigma_deg: float = 0.3, seed: int = 0,
              drop: dict[str, int] | None = None) -> list[BearingFrame]:
    """n frames of noisy bearings; ``drop[id] = k`` leaves id out of every frame but each k-th."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        dets = tuple(
            Detection(lid, noisy(u, math.radians(sigma_deg), rng))
            for lid, u in truth.items()
            if drop is None or lid not in drop or i % drop[lid] == 0
        )
        out.append(BearingFrame(stamp_s=1000.0 + i / 30, detections=dets))
    return out


def rotate_z(u: FloatArray, rad: float) -> FloatArray:
    c, s = math.cos(rad), math.sin(rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ u


class FakeBus:
    """Frames handed out one per wait, each 1/30 s later on a fake clock."""

    def __init__(self, frames: list[BearingFrame], held: BearingFrame | None = None) -> None:
        self.now_s = 0.0
        self.queue = list(frames)
        self.seq = 0
        self.latest: Received[BearingFrame] | None = None
        if held is not None:
            self.seq = 1
            self.latest = Received(held, -1.0, 1)

    def clock(self) -> float:
        return self.now_s

    def latest_bearings(self) -> Received[BearingFrame] | None:
        return self.latest

    def wait_bearings(self, after_seq: int, timeout_s: float) -> Received[BearingFrame] | None:
        step = min(timeout_s, 1 / 30)
        self.now_s += step
        if not self.queue or step < 1 / 30:
            return None
        self.seq += 1
        self.latest = Received(self.queue.pop(0), self.now_s, self.seq)
        return self.latest


def test_summarise_snapshot_steady_frames_averaged() -> None:
    frames = frames_at(TRUTH, 150)

    result = summarise_snapshot(frames, ["A", "B", "C"])

    assert result.accepted and result.refusal is None
    assert result.frames == 150 and result.landmark_ids == ("A", "B", "C")
    for s in result.stats:
        rows = np.array([d.bearing_ned for f in frames for d in f.detections
                         if d.landmark_id == s.landmark_id])
        mean = rows.sum(axis=0) / np.linalg.norm(rows.sum(axis=0))
        np.testing.assert_allclose(s.bearing_ned, mean, atol=1e-12)
        assert angle_deg(s.bearing_ned, TRUTH[s.landmark_id]) < 0.1
        assert s.frames_seen == 150
        assert 0.25 < math.degrees(s.spread_rad) < 0.6  # 0.3 deg per axis: ~0.42 RMS


def test_summarise_snapshot_moving_vehicle_refused() -> None:
    # A slow yaw sweep of every bearing: 0.1 deg per frame, 9 deg over 90 frames.
    frames = [BearingFrame(i / 30, tuple(Detection(k, rotate_z(u, math.radians(0.1 * i)))
                                         for k, u in TRUTH.items())) for i in range(90)]

    result = summarise_snapshot(frames, ["A", "B", "C"])

    assert not result.accepted
    assert result.refusal is not None and "not steady" in result.refusal
    assert "moving" in result.refusal and "\n" not in result.refusal
    assert all(math.degrees(s.spread_rad) > 1.0 for s in result.stats)


def test_summarise_snapshot_spread_limit_configurable() -> None:
    frames = frames_at(TRUTH, 60, sigma_deg=0.3)

    tight = summarise_snapshot(frames, None, SnapshotCriteria(max_spread_rad=math.radians(0.2)))
    loose = summarise_snapshot(frames, None, SnapshotCriteria(max_spread_rad=math.radians(1.0)))

    assert not tight.accepted and "not steady" in (tight.refusal or "")
    assert loose.accepted


def test_summarise_snapshot_missing_landmark_refused() -> None:
    frames = frames_at({"A": TRUTH["A"], "C": TRUTH["C"]}, 60)

    result = summarise_snapshot(frames, ["A", "B", "C"])

    assert not result.accepted
    assert result.refusal == ("landmark(s) not seen often enough: B in 0 of 60 frames "
                              "(need >= 30)")
    assert result.stats[1].frames_seen == 0 and math.isnan(result.stats[1].spread_rad)


def test_summarise_snapshot_rarely_seen_landmark_refused() -> None:
    frames = frames_at(TRUTH, 60, drop={"C": 3})  # C in 20 of 60 frames

    result = summarise_snapshot(frames, ["A", "B", "C"])

    assert not result.accepted and "C in 20 of 60" in (result.refusal or "")
    assert summarise_snapshot(frames_at(TRUTH, 60, drop={"C": 2}), ["A", "B", "C"]).accepted


def test_summarise_snapshot_needs_min_frames_however_short() -> None:
    result = summarise_snapshot(frames_at(TRUTH, 4), ["A", "B", "C"])

    assert not result.accepted and "need >= 5" in (result.refusal or "")


def test_summarise_snapshot_unknown_ids_ignored() -> None:
    frames = frames_at({**TRUTH, "Z": np.array([1.0, 0.0, 0.0])}, 60, drop={"Z": 7})

    result = summarise_snapshot(frames, ["A", "B", "C"])

    assert result.accepted
    assert result.landmark_ids == ("A", "B", "C") and result.ignored == ("Z",)
    assert "Z" not in result.bearings()


def test_summarise_snapshot_default_ids_every_id_seen_in_first_seen_order() -> None:
    frames = [BearingFrame(0.0, (Detection("C", TRUTH["C"]),)), *frames_at(TRUTH, 30)]

    result = summarise_snapshot(frames)

    assert result.accepted and result.landmark_ids == ("C", "A", "B")


def test_summarise_snapshot_no_frames_refused() -> None:
    result = summarise_snapshot([], ["A", "B"])

    assert not result.accepted and "no bearings frame" in (result.refusal or "")
    assert "no landmark" in (summarise_snapshot([BearingFrame(0.0)] * 10).refusal or "")


def test_collect_frames_skips_held_frame_and_ends_with_window() -> None:
    held = BearingFrame(-5.0, (Detection("A", -TRUTH["A"]),))
    bus = FakeBus(frames_at(TRUTH, 300), held=held)
    progress: list[tuple[float, int]] = []

    frames = collect_frames(bus, 2.0, bus.clock, lambda left, n: progress.append((left, n)))

    assert held not in frames
    assert 58 <= len(frames) <= 61  # 30 Hz for 2 s
    assert bus.now_s == pytest.approx(2.0, abs=1 / 30)
    assert progress[0][1] == 0 and progress[-1] == (0.0, len(frames))
    assert all(a[0] >= b[0] for a, b in itertools.pairwise(progress))


def test_take_snapshot_averages_what_the_bus_delivers() -> None:
    bus = FakeBus(frames_at(TRUTH, 300, seed=3))

    result = take_snapshot(bus, ["A", "B", "C"], 3.0, bus.clock)

    assert result.accepted and 88 <= result.frames <= 91
    assert max(angle_deg(result.bearings()[k], TRUTH[k]) for k in TRUTH) < 0.15


def write_mission(tmp_path: Path, **changes: object) -> Path:
    raw = yaml.safe_load((CONFIGS / "missions" / "default.yaml").read_text())
    raw.update(changes)
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def test_save_snapshot_keeps_other_keys_and_their_order(tmp_path: Path) -> None:
    path = write_mission(tmp_path, landmarks=["A", "B", "C", "D"],
                         control={"accel_gain": 2.5, "max_speed": 3.0})
    before = yaml.safe_load(path.read_text())
    raw, _ = base_mapping(path, None)
    result = summarise_snapshot(frames_at(TRUTH, 60), ["A", "B", "C"])

    assert save_snapshot(path, raw, result, 2.0) is None

    text = path.read_text()
    after = yaml.safe_load(text)
    assert text.startswith("# home.bearings from `homing snapshot`")
    assert list(after) == list(before)
    assert {k: v for k, v in after.items() if k not in ("landmarks", "home")} == \
        {k: v for k, v in before.items() if k not in ("landmarks", "home")}
    assert after["landmarks"] == ["A", "B", "C"]
    mission = load_mission(path)
    assert mission.control.accel_gain == 2.5
    for row, lid in zip(mission.home_bearings, mission.landmark_ids, strict=True):
        assert angle_deg(row, result.bearings()[lid]) < 1e-4
    assert [p.name for p in tmp_path.iterdir()] == ["mission.yaml"]  # no temp file left


def test_save_snapshot_template_into_new_file(tmp_path: Path) -> None:
    template = write_mission(tmp_path)
    out = tmp_path / "new.yaml"
    raw, _ = base_mapping(out, template)

    assert save_snapshot(out, raw, summarise_snapshot(frames_at(TRUTH, 30)), 1.0) is None
    assert load_mission(out).landmark_ids == ("A", "B", "C")
    assert out.stat().st_mode & 0o777 == 0o644


def test_save_snapshot_invalid_result_leaves_file_untouched(tmp_path: Path) -> None:
    path = write_mission(tmp_path, fov_deg=55)  # A-C are 58.5 deg apart: breaks a 55 deg FOV
    before = path.read_bytes()
    raw, _ = base_mapping(path, None)
    result = summarise_snapshot(frames_at(TRUTH, 60), ["A", "B", "C"])
    assert result.accepted

    reason = save_snapshot(path, raw, result, 2.0)

    assert reason is not None and "breaks the FOV" in reason
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["mission.yaml"]


def test_save_snapshot_refused_result_leaves_file_untouched(tmp_path: Path) -> None:
    path = write_mission(tmp_path)
    before = path.read_bytes()
    raw, _ = base_mapping(path, None)
    result = summarise_snapshot(frames_at({"A": TRUTH["A"]}, 60), ["A", "B", "C"])

    assert save_snapshot(path, raw, result, 2.0) == result.refusal
    assert path.read_bytes() == before


def test_base_mapping_rejects_bad_keys_before_listening(tmp_path: Path) -> None:
    bad = write_mission(tmp_path, contrl={"accel_gain": 1.0})
    with pytest.raises(ConfigError, match=r"contrl: unknown key \(did you mean 'control'\?\)"):
        base_mapping(bad, None)
    with pytest.raises(ConfigError, match="does not exist; give --mission"):
        base_mapping(tmp_path / "none.yaml", None)
    raw = yaml.safe_load((CONFIGS / "missions" / "default.yaml").read_text())
    del raw["fov_deg"]
    (tmp_path / "nofov.yaml").write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match="fov_deg"):
        base_mapping(tmp_path / "nofov.yaml", None)


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="homing")
    add_parser(parser.add_subparsers(dest="command", required=True))
    return parser.parse_args(["snapshot", *argv])


def test_add_parser_registers_snapshot_with_defaults() -> None:
    args = parse("--out", "m.yaml")

    assert args.out == Path("m.yaml") and args.seconds == 5.0 and args.max_spread_deg == 1.0
    assert args.mission is None and args.landmarks is None and args.func.__name__ == "cmd_snapshot"


def test_zenoh_config_flags_override_mission_endpoints(tmp_path: Path) -> None:
    _, mf = base_mapping(write_mission(tmp_path), None)

    kept = zenoh_config(mf, parse("--out", "m.yaml"))
    flags = zenoh_config(mf, parse("--out", "m.yaml", "--listen", "tcp/127.0.0.1:7500",
                                   "--key", "cam/b"))
    both = zenoh_config(mf, parse("--out", "m.yaml", "--connect", "tcp/127.0.0.1:1,tcp/127.0.0.1:2"))

    assert kept.connect == ["tcp/127.0.0.1:7447"] and kept.bearings_key == "homing/bearings"
    assert flags.connect == [] and flags.listen == ["tcp/127.0.0.1:7500"]
    assert flags.bearings_key == "cam/b"
    assert both.connect == ["tcp/127.0.0.1:1", "tcp/127.0.0.1:2"]


def test_main_bad_input_exits_2_without_listening(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    assert _main(["--out", str(tmp_path / "none.yaml")]) == 2
    assert _main(["--out", str(write_mission(tmp_path)), "--seconds", "0"]) == 2
    assert _main(["--out", str(tmp_path / "no" / "dir.yaml")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3 and all(line.startswith("homing snapshot: ") for line in err)
    assert "--seconds" in err[1]


# --- Rules the mutation run (tests/mutation) checks: each refusal's exact text, the spread of
# known angles, bearings that cancel out, the planar case, the rounding of the frame count.


def swing(u: FloatArray, deg: float, n: int) -> list[FloatArray]:
    """n bearings alternating +deg and -deg about z from a horizontal u: each exactly deg
    from their mean u, so the RMS spread is deg."""
    return [rotate_z(u, math.radians(deg if i % 2 else -deg)) for i in range(n)]


def test_snapshot_spread_is_the_rms_angle_and_the_refusal_names_the_worst() -> None:
    a = swing(np.array([1.0, 0.0, 0.0]), 1.5, 20)
    b = swing(np.array([0.0, 2.0, 0.0]), 1.2, 20)  # not unit on the wire: normalised
    frames = [BearingFrame(float(i), (Detection("A", a[i]), Detection("B", b[i])))
              for i in range(20)]

    result = summarise_snapshot(frames, ["A", "B"])

    assert [math.degrees(s.spread_rad) for s in result.stats] == [pytest.approx(1.5),
                                                                  pytest.approx(1.2)]
    np.testing.assert_allclose(result.stats[0].bearing_ned, [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(result.stats[1].bearing_ned, [0.0, 1.0, 0.0], atol=1e-12)
    assert result.refusal == (
        "bearings not steady: A spread 1.50 deg RMS > 1 deg (is the vehicle moving? hover "
        "still at home, or raise --max-spread-deg for a noisy camera)")
    loose = summarise_snapshot(frames, ["A", "B"], SnapshotCriteria(math.radians(1.6)))
    assert loose.accepted


def test_snapshot_of_bearings_that_cancel_out_is_refused() -> None:
    u = np.array([0.0, 0.0, 1.0])
    frames = [BearingFrame(float(i), (Detection("A", u if i % 2 else -u),)) for i in range(10)]

    result = summarise_snapshot(frames, ["A"])

    (stats,) = result.stats
    assert stats.spread_rad == math.pi and stats.frames_seen == 10
    np.testing.assert_array_equal(stats.bearing_ned, [0.0, 0.0, 0.0])
    assert (result.refusal or "").startswith("bearings not steady: A spread 180.00 deg RMS")


def test_snapshot_in_the_plane() -> None:
    rows = [np.array([math.cos(a), math.sin(a)]) for a in
            (math.radians(30.0 + (2.0 if i % 2 else -2.0)) for i in range(10))]
    frames = [BearingFrame(float(i), (Detection("A", rows[i]),)) for i in range(10)]

    result = summarise_snapshot(frames, ["A"], SnapshotCriteria(math.radians(3.0)))

    (stats,) = result.stats
    assert math.degrees(stats.spread_rad) == pytest.approx(2.0)
    np.testing.assert_allclose(stats.bearing_ned, [math.cos(math.radians(30.0)),
                                                   math.sin(math.radians(30.0))], atol=1e-12)
    assert result.accepted


def test_snapshot_seen_fraction_is_not_rounded_up_by_float_error() -> None:
    """0.3 of 10 frames is 3 (0.3 * 10 is 3.0000000000000004 in floats)."""
    frames = frames_at(TRUTH, 10, drop={"C": 4})  # C in frames 0, 4, 8: 3 of 10
    crit = SnapshotCriteria(min_seen_fraction=0.3, min_frames=1)

    assert summarise_snapshot(frames, ["A", "B", "C"], crit).accepted
    two = frames_at(TRUTH, 10, drop={"C": 5})  # 2 of 10
    assert summarise_snapshot(two, ["A", "B", "C"], crit).refusal == (
        "landmark(s) not seen often enough: C in 2 of 10 frames (need >= 3)")


def test_snapshot_lists_every_rare_landmark_and_takes_each_id_once() -> None:
    frames = frames_at(TRUTH, 10, drop={"A": 4, "C": 5})

    result = summarise_snapshot(frames, ["A", "B", "A", "C"])

    assert result.landmark_ids == ("A", "B", "C")
    assert result.refusal == ("landmark(s) not seen often enough: A in 3, C in 2 of 10 frames "
                              "(need >= 5)")


def test_snapshot_refusals_without_frames_or_landmarks_say_so() -> None:
    assert summarise_snapshot([], ["A"]).refusal == (
        "no bearings frame received in the window (is the camera pipeline publishing on this "
        "key and endpoint?)")
    assert summarise_snapshot([BearingFrame(0.0)] * 10).refusal == \
        "no landmark detected in 10 frame(s)"
    assert summarise_snapshot([BearingFrame(0.0)] * 3, []).refusal == \
        "no landmark detected in 3 frame(s)"


def test_snapshot_result_bearings_in_order() -> None:
    result = summarise_snapshot(frames_at(TRUTH, 30), ["C", "A"])

    assert list(result.bearings()) == ["C", "A"]
    assert result.ignored == ("B",)
    for s in result.stats:
        np.testing.assert_array_equal(result.bearings()[s.landmark_id], s.bearing_ned)
