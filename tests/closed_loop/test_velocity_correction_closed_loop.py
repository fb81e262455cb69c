"""The velocity correction closed loop in lockstep (control.velocity_correction: bearings).

On the PX4 twin (configs/worlds/px4_sih.yaml: velocity setpoints, the estimate's error a
0.08 m/s bias walking 0.2 m/s over 2 s) the autopilot flies the companion's reference on
its biased estimate, so the vehicle wanders about home. With the correction the companion
sends the reference plus its bearing-only estimate of that error, and the truth moves less.

The second test: the batched engine flies the scalar engine's episodes with the correction
on (velocity and acceleration setpoints, with and without the gain schedule, the arrival
test on the corrected speed), the same metrics.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from companion.config import build_mission
from companion.core.measurement import bearings_from
from companion.filedecode import read_yaml
from sim.lockstep.batched import batch_key, run_batched
from sim.lockstep.engine import EpisodeSpec, run_episode
from sim.lockstep.scenarios import random_starts
from sim.lockstep.world import World, load_world, mission_overrides

ROOT = Path(__file__).resolve().parents[2]
WORLDS = ROOT / "configs" / "worlds"


def with_mission(world: World, **sections: dict[str, Any]) -> World:
    """``world`` with ``sections`` (section -> keys) written into its mission."""
    raw = read_yaml(world.mission_path)
    raw.update(mission_overrides(world.landmark_ids, bearings_from(world.home_m,
                                                                   world.landmarks_m),
                                 world.camera.fov_deg))
    for name, keys in sections.items():
        raw[name] = {**(raw.get(name) or {}), **keys}
    return dataclasses.replace(world, mission=build_mission(raw, str(world.mission_path)))


def truth_speed_rms(world: World, start: np.ndarray) -> float:
    """RMS true speed from 15 to 30 s (from the traced positions), the arrival test off."""
    r = run_episode(EpisodeSpec(world=world, seed=0, start_m=start, noise_deg=0.0,
                                keep_trace=True, max_time_s=30.0))
    t = np.array(r.trace.t_s)
    p = np.array(r.trace.position_m)
    v = np.diff(p, axis=0) / np.diff(t)[:, None]
    late = t[1:] >= 15.0
    assert float(np.max(np.array(r.trace.distance_m)[1:][late])) < 1.0  # near home
    return float(np.sqrt(np.mean(np.sum(v[late] ** 2, axis=1))))


def test_the_truth_moves_less_near_home_with_the_correction() -> None:
    base = load_world(WORLDS / "px4_sih.yaml")
    start = random_starts(base, 1, seed=7)[0]
    never = {"max_speed": 1e-9}  # the arrival test never declares: the flight goes on
    velocity = {"setpoint": "velocity"}  # PX4's default until the inertial velocity
    off = truth_speed_rms(with_mission(base, arrival=never, mavlink=velocity), start)
    on = truth_speed_rms(with_mission(base, arrival=never, mavlink=velocity,
                                      control={"velocity_correction": "bearings",
                                               "correction_time_s": 0.3}), start)
    # Measured: 0.169 m/s without, 0.133 with (clean bearings, the estimate's error as in
    # PX4 SITL); the bearings cannot see the error faster than the tracker's rates follow
    # (about 0.2 s late), so part of it stays.
    assert on < 0.9 * off


def test_the_batched_engine_flies_the_correction_as_the_scalar_engine_does() -> None:
    sih = load_world(WORLDS / "px4_sih.yaml")
    on = {"velocity_correction": "bearings"}
    worlds = [
        (with_mission(sih, control=on, mavlink={"setpoint": "velocity"}), "mission"),
        (with_mission(sih, control={**on, "gain_schedule": "none"},
                      arrival={"corrected_speed": True}, mavlink={"setpoint": "velocity"}),
         "mission"),
        (with_mission(sih, control=on), "accel"),
        (with_mission(load_world(WORLDS / "default.yaml"), control=on), "mission"),
    ]
    specs = []
    for n, (world, setpoint) in enumerate(worlds):
        start = random_starts(world, 1, seed=n, min_dist_m=5.0, max_dist_m=10.0)[0]
        specs.append(EpisodeSpec(world=world, seed=n, start_m=start, noise_deg=0.5,
                                 tracker_engine="stacked", max_time_s=8.0, setpoint=setpoint))
    assert all(batch_key(s) is not None for s in specs)
    scalar = [run_episode(s).metrics for s in specs]
    batch = [r.metrics for r in run_batched(specs)]
    assert batch == scalar
    # The correction acted in every episode: without it each flies otherwise.
    plain = [dataclasses.replace(s, world=with_mission(
        s.world, control={"velocity_correction": "none"}, arrival={"corrected_speed": False}))
        for s in specs]
    uncorrected = [r.metrics for r in run_batched(plain)]
    assert all(a != b for a, b in zip(uncorrected, batch, strict=True))
