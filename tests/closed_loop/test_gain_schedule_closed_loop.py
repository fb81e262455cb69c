"""Gains that follow the range, closed loop in lockstep (control.gain_schedule: range).

PX4's defaults (accel_gain 20, damping 4, velocity setpoints) were tuned with the landmarks
10-15 m away; 2-3 m from them (the planar paper_fig3_2d world with px4_sih's autopilot
errors, as bench/px4_fig3_safety.py flies it) the same pair is a loop about sqrt(7) times
faster and less damped, which swings through home: with the gains fixed the vehicle reaches
0.1 m and keeps moving (0 of 20 starts arrived on that bench). With the schedule the gain
shrinks with the range estimated from the bearings' parallax and the same start arrives.

The second test: the batched engine flies the scalar engine's episodes with the schedule on,
the same metrics (as tests/unit/sim/lockstep/test_batched.py checks without it).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from companion.config import build_mission
from companion.core.measurement import bearings_from
from companion.filedecode import read_yaml
from sim.lockstep.batched import batch_key, run_batched
from sim.lockstep.engine import EpisodeSpec, run_episode
from sim.lockstep.scenarios import random_starts
from sim.lockstep.world import World, load_world, mission_overrides

ROOT = Path(__file__).resolve().parents[2]
WORLDS = ROOT / "configs" / "worlds"
PX4_MISSION = ROOT / "configs" / "missions" / "px4.yaml"


def with_control(world: World, **control: Any) -> World:
    """``world`` with ``control`` keys written into its mission."""
    raw = read_yaml(world.mission_path)
    raw.update(mission_overrides(world.landmark_ids, bearings_from(world.home_m,
                                                                   world.landmarks_m),
                                 world.camera.fov_deg))
    raw["control"] = {**(raw.get("control") or {}), **control}
    return dataclasses.replace(world, mission=build_mission(raw, str(world.mission_path)))


def fig3_on_px4() -> World:
    """paper_fig3_2d (landmarks 2-3 m from home) flown by configs/missions/px4.yaml with
    px4_sih's vehicle errors (its thrust offset as a magnitude in the plane)."""
    sih = yaml.safe_load((WORLDS / "px4_sih.yaml").read_text())
    vehicle = dict(sih["vehicle"])
    vehicle["accel_offset_m_s2"] = float(np.linalg.norm(vehicle["accel_offset_m_s2"]))
    return load_world(WORLDS / "paper_fig3_2d.yaml",
                      {"vehicle": vehicle, "mission": str(PX4_MISSION)})


def test_close_landmarks_arrive_with_the_schedule_where_px4s_fixed_gains_do_not() -> None:
    base = fig3_on_px4()
    assert base.mission.control.accel_gain == 20.0  # PX4's defaults fly
    start = random_starts(base, 1, seed=0, min_dist_m=5.0, max_dist_m=15.0, margin_deg=5.0)[0]

    def fly(schedule: str) -> dict[str, Any]:
        world = with_control(base, gain_schedule=schedule)
        return run_episode(EpisodeSpec(world=world, seed=0, start_m=start, noise_deg=0.5,
                                       max_time_s=30.0)).metrics

    fixed = fly("none")
    scheduled = fly("range")
    assert not fixed["arrived"]
    assert scheduled["arrived"]  # the truth: within 0.1 m of home, slower than 0.2 m/s
    assert scheduled["fov_violations"] == 0


def test_the_batched_engine_flies_the_schedule_as_the_scalar_engine_does() -> None:
    fig3 = with_control(fig3_on_px4(), gain_schedule="range")
    sih = with_control(load_world(WORLDS / "px4_sih.yaml"), gain_schedule="range",
                       schedule_range_m=40.0)
    default = with_control(load_world(WORLDS / "default.yaml"), gain_schedule="range",
                           schedule_range_m=30.0, schedule_min_scale=0.3)
    specs = []
    for world, seed in ((fig3, 1), (sih, 3), (default, 4)):
        start = random_starts(world, 1, seed=seed, min_dist_m=5.0, max_dist_m=10.0)[0]
        specs.append(EpisodeSpec(world=world, seed=seed, start_m=start, noise_deg=0.5,
                                 tracker_engine="stacked", max_time_s=8.0))
    assert all(batch_key(s) is not None for s in specs)
    scalar = [run_episode(s).metrics for s in specs]
    batch = [r.metrics for r in run_batched(specs)]
    assert batch == scalar
    # The schedule acted in every episode: with fixed gains each flies otherwise.
    fixed = [dataclasses.replace(s, world=with_control(s.world, gain_schedule="none"))
             for s in specs]
    unscheduled = [r.metrics for r in run_batched(fixed)]
    assert all(a != b for a, b in zip(unscheduled, batch, strict=True))
