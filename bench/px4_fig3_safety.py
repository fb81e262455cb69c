"""The safety filter with configs/missions/px4.yaml (issue 13): the narrow-FOV planar world and px4_sih.

configs/missions/px4.yaml doubles the default mission's stiffness (field.tangential_gain 6,
control.accel_gain 6, velocity setpoints) for PX4, and its header says that on the planar
paper_fig3 world with PX4's autopilot errors the faster approach broke the camera cone in 11
of 20 starts. This flies that case with the filter off and on:

1. paper_fig3_2d.yaml's landmarks, home and 100 deg camera, with px4.yaml as its mission and
   configs/worlds/px4_sih.yaml's vehicle errors (its 0.3 m/s^2 vertical thrust offset as a
   magnitude in a seeded direction of the plane; written to a temporary world file), the
   standard bench's starts (20, seed 0, 5-15 m, 5 deg inside the cone), noise 0 / 0.5 / 2 deg:
   the laws ``robust`` (px4.yaml's field and gains; the filter off) and ``robust+safety``
   (the same with the mission's filter settings on), plus the enclosing aim;
2. configs/worlds/px4_sih.yaml in lockstep as tests/closed_loop/test_lockstep_closed_loop.py
   flies it (starts seed 2024; noise off, and 0.5 deg with 5 % dropouts), 40 starts, with
   and without the filter.

Run: ``.venv/bin/python bench/px4_fig3_safety.py [--starts 20] [--sih-starts 40]`` (about
2 min on 2 cores); results in bench/results/px4_fig3_safety.txt.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sim.bench.batch import run_many
from sim.bench.command import load_bench, run_bench
from sim.bench.table import format_table
from sim.lockstep.engine import EpisodeSpec
from sim.lockstep.scenarios import random_starts
from sim.lockstep.world import load_world

ROOT = Path(__file__).resolve().parents[1]
WORLDS = ROOT / "configs" / "worlds"
LAWS = ["robust", "robust+safety", "robust+enclosing", "robust+enclosing+safety"]


def fig3_px4_world(directory: Path) -> Path:
    """paper_fig3_2d with px4.yaml and px4_sih's vehicle errors, as a world file."""
    fig3 = yaml.safe_load((WORLDS / "paper_fig3_2d.yaml").read_text())
    sih = yaml.safe_load((WORLDS / "px4_sih.yaml").read_text())
    vehicle = dict(sih["vehicle"])
    offset = vehicle.get("accel_offset_m_s2", 0.0)
    vehicle["accel_offset_m_s2"] = float(np.linalg.norm(offset))  # planar: a magnitude
    fig3["vehicle"] = vehicle
    fig3["mission"] = str(ROOT / "configs" / "missions" / "px4.yaml")
    fig3["max_time_s"] = 120
    path = directory / "fig3_2d_px4.yaml"
    path.write_text(yaml.safe_dump(fig3))
    return path


def summary(ms: list[dict[str, Any]]) -> str:
    t = [m["time_to_arrival_s"] for m in ms if m["arrived"]]
    med = f"{np.median(t):.1f}" if t else "-"
    declared = [m["error_at_declaration_m"] for m in ms if m["declared_arrived"]]
    far = f"{max(declared):.3f} m" if declared else "-"
    return (f"{len(t)}/{len(ms)} arrived (T50 {med} s), {len(declared)}/{len(ms)} declared "
            f"(farthest {far}), FOV-violating {sum(m['fov_violations'] > 0 for m in ms)}, "
            f"filter acted in {sum(m['safety_ticks'] > 0 for m in ms)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=20)
    ap.add_argument("--sih-starts", type=int, default=40)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        world = fig3_px4_world(Path(tmp))
        bench_file = Path(tmp) / "bench.yaml"
        bench_file.write_text(yaml.safe_dump({
            "worlds": [str(world)], "starts": args.starts, "start_seed": 0,
            "min_dist_m": 5.0, "max_dist_m": 15.0, "margin_deg": 5.0,
            "noise_deg": [0.0, 0.5, 2.0], "dropout": [0.0], "controllers": LAWS, "seed": 0,
            "bearing_filter": "tracker", "tracker_engine": "stacked"}))
        out = run_bench(load_bench(bench_file), processes=2, progress=False)
        print("# 1. paper_fig3_2d + px4.yaml + PX4's errors "
              f"({args.starts} starts; the header's case)")
        print(format_table(out["rows"]))
    sih = load_world(WORLDS / "px4_sih.yaml")
    starts = random_starts(sih, args.sih_starts, seed=2024)
    print(f"# 2. px4_sih.yaml, lockstep, {args.sih_starts} starts (seed 2024)")
    for law in LAWS:
        for noisy in (False, True):
            quiet: dict[str, Any] = {} if noisy else {"velocity_noise_m_s": 0.0}
            specs = [EpisodeSpec(world=sih, seed=n, start_m=s, noise_deg=0.5 if noisy else 0.0,
                                 dropout=0.05 if noisy else 0.0, law=law, **quiet)
                     for n, s in enumerate(starts)]
            label = "0.5 deg, 5 % dropouts" if noisy else "noise off"
            print(f"{law:24s} {label:22s} {summary(run_many(specs, processes=2))}", flush=True)


if __name__ == "__main__":
    main()
