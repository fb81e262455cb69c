"""Gains that follow the range (``control.gain_schedule: range``), with and without, in one run.

Three cases, each flown twice: the missions with ``control.gain_schedule: none`` (fixed
gains) and with ``range`` (the rest of each mission as it is):

1. ``fig3``: bench/px4_fig3_safety.py's case 1, paper_fig3_2d.yaml's landmarks (2-3 m from
   home) with configs/missions/px4.yaml (PX4's defaults: accel_gain 20, damping 4, velocity
   setpoints) and px4_sih.yaml's vehicle errors, the standard bench's 20 starts (seed 0,
   5-15 m, 5 deg inside the cone), noise 0 / 0.5 / 2 deg; laws ``mission`` (the mission as it
   flies, its safety filter on) and ``robust`` (the filter off);
2. ``sih``: configs/worlds/px4_sih.yaml (landmarks 10-15 m away) in lockstep as
   bench/px4_fig3_safety.py's case 2 flies it (starts seed 2024; noise off, and 0.5 deg with
   5 % dropouts), the mission law;
3. ``standard``: configs/bench/standard_mission.yaml (its worlds, starts, conditions and laws)
   with fewer starts per world (``--standard-starts``), each world's own mission.

And ``truth`` (flown once, the missions as they are): the learnt range against the true one
near home, per world of a bench file (``--bench``, default the standard bench; its
``error_profile`` and ``mission`` keys applied): ``--truth-starts`` random starts a world
(seed 7) flown ``--truth-time`` s in the scalar engine with the arrival test off, camera noise
``--noise``; over the ticks from ``--truth-from`` s on, the ratio of the schedule's range
(1 / mean rho over the tracked landmarks) to the true 1 / mean(1 / r) over the same landmarks,
and of the range the gains fly (the same corrected by the inertial filter's k where it runs
settled, companion.core.inertial_velocity): median and 10-90 % of the ticks.

``--range-m`` and ``--min-scale`` set ``control.schedule_range_m`` and
``control.schedule_min_scale`` of the schedule's runs (default: the missions' own values).

Run: ``.venv/bin/python bench/range_schedule.py [--cases fig3,sih,standard] [--starts 20]
[--sih-starts 40] [--standard-starts 10]``; prints the tables. The truth:
``.venv/bin/python bench/range_schedule.py --cases truth [--bench
configs/bench/standard_mission_px4.yaml] [--noise 0 0.5]``. A SITL flight's
(``bench/sitl_flight.py --out OUT``): ``.venv/bin/python bench/range_schedule.py --sitl
OUT/run-*`` prints the same two ratios from its flight log and truth at the first HOMING
tick within 1 m of home, at the declaration (the last HOMING tick) and over the HOMING ticks within 1 m.
"""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

import sim.lockstep.engine as engine
from companion.core.gain_schedule import RangeGainSchedule
from companion.core.inertial_velocity import SETTLED_SIGMA_M_S, TrackedInertial
from companion.core.types import TrackedBearings
from companion.filedecode import read_yaml
from sim.bench.batch import run_many
from sim.bench.command import build_bench, run_bench
from sim.bench.table import format_table
from sim.lockstep.engine import EpisodeSpec, run_episode
from sim.lockstep.error_profiles import with_error_profile
from sim.lockstep.scenarios import random_starts
from sim.lockstep.world import World, load_world

ROOT = Path(__file__).resolve().parents[1]
WORLDS = ROOT / "configs" / "worlds"
MISSIONS = ROOT / "configs" / "missions"
STANDARD = ROOT / "configs" / "bench" / "standard_mission.yaml"


def schedule_keys(args: argparse.Namespace) -> dict[str, Any]:
    """The control keys of the schedule's runs."""
    keys: dict[str, Any] = {"gain_schedule": "range"}
    if args.range_m is not None:
        keys["schedule_range_m"] = args.range_m
    if args.min_scale is not None:
        keys["schedule_min_scale"] = args.min_scale
    return keys


def mission_variant(path: Path, control: Mapping[str, Any] | None, directory: Path,
                    name: str) -> Path:
    """The mission at ``path`` with ``control`` keys merged in (None: the file itself)."""
    if control is None:
        return path
    raw = read_yaml(path)
    raw["control"] = {**(raw.get("control") or {}), **control}
    out = directory / name
    out.write_text(yaml.safe_dump(raw))
    return out


def world_variant(path: Path, control: Mapping[str, Any] | None, directory: Path,
                  edit: Mapping[str, Any] | None = None) -> Path:
    """The world at ``path`` flying its mission with ``control`` merged in, as a file in
    ``directory`` (``edit``: more top-level keys to replace)."""
    raw = yaml.safe_load(path.read_text())
    mission = (path.parent / raw["mission"]).resolve() if raw.get("mission") else \
        MISSIONS / "default.yaml"
    raw.update(edit or {})
    if "mission" in (edit or {}):
        mission = Path(str(raw["mission"]))
    raw["mission"] = str(mission_variant(mission, control, directory,
                                         f"{path.stem}_mission.yaml"))
    out = directory / f"{path.stem}.yaml"
    out.write_text(yaml.safe_dump(raw))
    return out


def fig3_edit() -> dict[str, Any]:
    """paper_fig3_2d's keys replaced as bench/px4_fig3_safety.py replaces them (px4.yaml and
    px4_sih's vehicle errors, the thrust offset as a magnitude in the plane)."""
    sih = yaml.safe_load((WORLDS / "px4_sih.yaml").read_text())
    vehicle = dict(sih["vehicle"])
    vehicle["accel_offset_m_s2"] = float(np.linalg.norm(vehicle.get("accel_offset_m_s2", 0.0)))
    return {"vehicle": vehicle, "mission": str(MISSIONS / "px4.yaml"), "max_time_s": 120}


def summary(ms: list[dict[str, Any]]) -> str:
    t = [m["time_to_arrival_s"] for m in ms if m["arrived"]]
    med = f"{np.median(t):.1f}" if t else "-"
    declared = [m["error_at_declaration_m"] for m in ms if m["declared_arrived"]]
    far = f"{max(declared):.3f} m" if declared else "-"
    fast = [m.get("speed_at_declaration_m_s") for m in ms if m["declared_arrived"]]
    fast_s = f"{max(v for v in fast if v is not None):.3f} m/s" if any(
        v is not None for v in fast) else "-"
    return (f"{len(t)}/{len(ms)} arrived (T50 {med} s), {len(declared)}/{len(ms)} declared "
            f"(farthest {far}, fastest {fast_s}), FOV-violating "
            f"{sum(m['fov_violations'] > 0 for m in ms)}")


def run_fig3(args: argparse.Namespace, control: Mapping[str, Any] | None, tmp: Path) -> str:
    world = world_variant(WORLDS / "paper_fig3_2d.yaml", control, tmp, fig3_edit())
    bench = build_bench({
        "worlds": [str(world)], "starts": args.starts, "start_seed": 0, "min_dist_m": 5.0,
        "max_dist_m": 15.0, "margin_deg": 5.0, "noise_deg": [0.0, 0.5, 2.0], "dropout": [0.0],
        "controllers": args.fig3_laws.split(","), "seed": 0, "bearing_filter": "tracker",
        "tracker_engine": "stacked"}, "range_schedule fig3", tmp)
    return format_table(run_bench(bench, processes=args.processes, progress=False)["rows"])


def run_sih(args: argparse.Namespace, control: Mapping[str, Any] | None, tmp: Path) -> str:
    sih = load_world(world_variant(WORLDS / "px4_sih.yaml", control, tmp))
    starts = random_starts(sih, args.sih_starts, seed=2024)
    lines = []
    for noisy in (False, True):
        quiet: dict[str, Any] = {} if noisy else {"velocity_noise_m_s": 0.0}
        specs = [EpisodeSpec(world=sih, seed=n, start_m=s, noise_deg=0.5 if noisy else 0.0,
                             dropout=0.05 if noisy else 0.0, law="mission", **quiet)
                 for n, s in enumerate(starts)]
        label = "0.5 deg, 5 % dropouts" if noisy else "noise off"
        lines.append(f"mission {label:22s} {summary(run_many(specs, processes=args.processes))}")
    return "\n".join(lines)


def run_standard(args: argparse.Namespace, control: Mapping[str, Any] | None, tmp: Path) -> str:
    raw = yaml.safe_load(STANDARD.read_text())
    raw["worlds"] = [str(world_variant((STANDARD.parent / w).resolve(), control, tmp))
                     for w in raw["worlds"]]
    bench = build_bench(raw, "range_schedule standard", tmp, args.standard_starts)
    return format_table(run_bench(bench, processes=args.processes, progress=False)["rows"])


_TICK: dict[str, Any] = {}
"""The truth case's hooks: this tick's schedule (its tracked ids) and inertial filter."""
_SAMPLES: list[tuple[float, float, float]] = []
"""(t s, the schedule's range / truth, the gains' range / truth) per tick with an estimate."""
_schedule_step = RangeGainSchedule.step_tracked
_inertial_step = TrackedInertial.step
_sample = engine.EpisodeRecorder.sample


def _schedule_step_noted(self: RangeGainSchedule, tracked: TrackedBearings,
                         velocity_m_s: Any) -> float:
    out = _schedule_step(self, tracked, velocity_m_s)
    _TICK.update(schedule=self, ids=tracked.landmark_ids, inertial=None)
    return out


def _inertial_step_noted(self: TrackedInertial, tracked: TrackedBearings,
                         velocity_m_s: Any) -> Any:
    out = _inertial_step(self, tracked, velocity_m_s)
    _TICK["inertial"] = self
    return out


def _sample_noted(self: Any, t_s: float, position_m: Any, *a: Any, **k: Any) -> None:
    _sample(self, t_s, position_m, *a, **k)
    sched = _TICK.get("schedule")
    world = _TICK.get("world")
    if sched is None or world is None:
        return
    rows = [n for n, lid in enumerate(sched.landmark_ids) if lid in set(_TICK["ids"])]
    rho = np.asarray(sched.rho)[rows]
    rows = [n for n, r in zip(rows, rho, strict=True) if np.isfinite(r)]
    if not rows:
        return
    mean = float(np.mean(np.asarray(sched.rho)[rows]))
    index = {lid: n for n, lid in enumerate(world.landmark_ids)}
    marks = np.array([world.landmarks_m[index[sched.landmark_ids[n]]] for n in rows])
    truth = float(1.0 / np.mean(1.0 / np.linalg.norm(marks - np.asarray(position_m), axis=1)))
    learnt = 1.0 / mean / truth
    flown = learnt
    inertial = _TICK.get("inertial")
    if inertial is not None and float(inertial.filter.velocity_sigma()) <= SETTLED_SIGMA_M_S:
        flown = learnt / float(inertial.filter.x[-1])
    _SAMPLES.append((float(t_s), learnt, flown))


def truth_worlds(bench_path: Path) -> list[World]:
    """The bench file's worlds with its ``mission`` and ``error_profile`` applied."""
    raw = yaml.safe_load(bench_path.read_text())
    mission = raw.get("mission")
    over = {"mission": str((bench_path.parent / mission).resolve())} if mission else None
    worlds = [load_world((bench_path.parent / w).resolve(), over) for w in raw["worlds"]]
    if raw.get("error_profile"):
        worlds = [with_error_profile(w, raw["error_profile"]) for w in worlds]
    return worlds


def fly_truth(job: tuple[World, int, Any, float, float, float]) -> list[tuple[float, float, float]]:
    """One episode of the truth case: the (t, learnt / truth, flown / truth) samples."""
    world, seed, start, noise, seconds, since = job
    RangeGainSchedule.step_tracked = _schedule_step_noted  # type: ignore[method-assign]
    TrackedInertial.step = _inertial_step_noted  # type: ignore[method-assign]
    engine.EpisodeRecorder.sample = _sample_noted  # type: ignore[method-assign]
    _SAMPLES.clear()
    _TICK.clear()
    _TICK["world"] = world
    run_episode(EpisodeSpec(world=world, seed=seed, start_m=start, noise_deg=noise,
                            law="mission", max_time_s=seconds))
    return [s for s in _SAMPLES if s[0] >= since]


def never_declares(world: World) -> World:
    """``world`` with its mission's arrival test unpassable (the vehicle keeps homing)."""
    import dataclasses  # noqa: PLC0415

    import msgspec  # noqa: PLC0415
    m = world.mission
    a = msgspec.structs.replace(m.file.arrival, max_speed=1e-9)
    return dataclasses.replace(world, mission=dataclasses.replace(
        m, file=msgspec.structs.replace(m.file, arrival=a)))


def run_truth(args: argparse.Namespace, control: Mapping[str, Any] | None, tmp: Path) -> str:
    from multiprocessing import Pool  # noqa: PLC0415
    bench = Path(args.bench).resolve()
    lines = [f"# learnt / true range near home, {bench.name}, {args.truth_starts} starts a "
             f"world (seed 7), arrival off, ticks {args.truth_from:g}-{args.truth_time:g} s"]
    with Pool(args.processes) as pool:
        for world in truth_worlds(bench):
            name = Path(world.source).stem
            starts = random_starts(world, args.truth_starts, seed=7)
            for noise in args.noise:
                jobs = [(never_declares(world), n, s, noise, args.truth_time, args.truth_from)
                        for n, s in enumerate(starts)]
                samples = [x for out in pool.map(fly_truth, jobs) for x in out]
                if not samples:
                    lines.append(f"{name:22s} {noise:3g} deg: no schedule")
                    continue
                arr = np.array(samples)
                q = np.percentile(arr[:, 1:], [10, 50, 90], axis=0)
                lines.append(f"{name:22s} {noise:3g} deg: schedule {q[1, 0]:.2f} "
                             f"({q[0, 0]:.2f}-{q[2, 0]:.2f}), the gains' {q[1, 1]:.2f} "
                             f"({q[0, 1]:.2f}-{q[2, 1]:.2f})")
    return "\n".join(lines)


def sitl_ranges(run_dir: Path) -> str:
    """One SITL run's learnt and flown ranges over the truth (module docstring)."""
    import gzip  # noqa: PLC0415
    import json  # noqa: PLC0415
    summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    marks = np.asarray(list(summary["scenario"]["landmarks"].values()), dtype=np.float64)
    home = np.asarray(summary["scenario"]["home"], dtype=np.float64)
    with gzip.open(run_dir / "samples.json.gz", "rt", encoding="utf-8") as fh:
        truth = np.asarray(json.load(fh)["truth"], dtype=np.float64)
    rows = []
    with (run_dir / "flight.jsonl").open(encoding="utf-8") as fh:
        for line in fh:
            rec = json.loads(line)
            if rec.get("kind") != "tick" or rec.get("state") != "HOMING":
                continue
            sched = {**(rec.get("safety") or {}), **rec}  # top level in the tick record
            r = sched.get("range_estimate_m")
            if r is None:
                continue
            t = float(rec["t"])
            x = np.array([np.interp(t, truth[:, 0], truth[:, i]) for i in (1, 2, 3)])
            true_r = float(1.0 / np.mean(1.0 / np.linalg.norm(marks - x, axis=1)))
            k = sched.get("inertial_scale")
            sig = sched.get("inertial_sigma_m_s")
            flown = r / k if k and sig is not None and sig <= SETTLED_SIGMA_M_S else r
            rows.append((t, float(np.linalg.norm(x - home)), r, flown, true_r))
    near = [row for row in rows if row[1] <= 1.0]
    if not near:
        return f"{run_dir}: no HOMING tick within 1 m of home with a range estimate"
    first = near[0]
    at = rows[-1] if summary.get("declared") else None  # the last HOMING tick: the declaration
    lr = np.array([row[2] / row[4] for row in near])
    fr = np.array([row[3] / row[4] for row in near])

    def fmt(row: tuple[float, float, float, float, float]) -> str:
        return (f"learnt {row[2]:.1f} m, flown {row[3]:.1f} m, true {row[4]:.1f} m "
                f"({row[1]:.2f} m from home)")

    return (f"{run_dir}: first within 1 m: {fmt(first)}; at the declaration: "
            f"{fmt(at) if at is not None else '-'}; within 1 m ({len(near)} ticks): learnt / true "
            f"{np.median(lr):.2f} ({lr.min():.2f}-{lr.max():.2f}), flown / true "
            f"{np.median(fr):.2f} ({fr.min():.2f}-{fr.max():.2f})")


CASES = {"fig3": run_fig3, "sih": run_sih, "standard": run_standard, "truth": run_truth}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="fig3,sih,standard")
    ap.add_argument("--starts", type=int, default=20)
    ap.add_argument("--sih-starts", type=int, default=40)
    ap.add_argument("--standard-starts", type=int, default=10)
    ap.add_argument("--fig3-laws", default="mission,robust")
    ap.add_argument("--range-m", type=float, default=None)
    ap.add_argument("--min-scale", type=float, default=None)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--bench", default=str(STANDARD), help="the truth case's bench file")
    ap.add_argument("--truth-starts", type=int, default=3)
    ap.add_argument("--truth-time", type=float, default=30.0)
    ap.add_argument("--truth-from", type=float, default=15.0)
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.5])
    ap.add_argument("--only", choices=["none", "range"], default=None,
                    help="fly one arm only (default: both)")
    ap.add_argument("--sitl", nargs="+", default=None,
                    help="SITL run folders (bench/sitl_flight.py's OUT/run-N): their ranges")
    args = ap.parse_args()
    if args.sitl:
        for run in args.sitl:
            print(sitl_ranges(Path(run)), flush=True)
        return
    arms: list[tuple[str, dict[str, Any] | None]] = [
        ("fixed gains", {"gain_schedule": "none"}), ("scheduled", schedule_keys(args))]
    if args.only is not None:
        arms = [arms[0] if args.only == "none" else arms[1]]
    for case in args.cases.split(","):
        if case == "truth":  # the missions as they are
            print(run_truth(args, None, Path()), flush=True)
            continue
        for label, control in arms:
            with tempfile.TemporaryDirectory() as tmp:
                print(f"# {case}: {label} {dict(control or {})}", flush=True)
                print(CASES[case](args, control, Path(tmp)), flush=True)


if __name__ == "__main__":
    main()
