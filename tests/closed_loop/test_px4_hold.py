"""Holding still near home on PX4 with velocity setpoints (issue 21).

With velocity setpoints PX4 flies its velocity loop on its own estimate, so the vehicle moves
at the reference minus the estimate's error; only the companion's loop through the bearings
takes that error out, and only below its bandwidth. PX4 SITL's error wanders 0.15-0.3 m/s per
axis over seconds; with the gains PX4 flew until then (accel_gain 6, damping 1.2: a loop
whose pole pair near home rings at about 1.3 rad/s) the SITL vehicle kept moving 0.1-0.3 m/s
about home and never declared in 90 s. PX4's defaults now keep the low-frequency stiffness
(accel_gain / damping = 5 m/s) with a faster, better damped loop (20 and 4). On the lockstep
twin (configs/worlds/px4_sih.yaml) with the arrival test disabled, the true speed between 20
and 40 s measured (6 starts) 0.12-0.18 m/s RMS against 0.16-0.24 m/s with the old gains,
25 % less on every start (each pair has the same estimate error: same seed).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from companion.config import build_mission
from companion.core.measurement import bearings_from
from companion.filedecode import read_yaml
from sim.lockstep.engine import EpisodeSpec, run_episode
from sim.lockstep.scenarios import random_starts
from sim.lockstep.world import World, load_world, mission_overrides

WORLDS = Path(__file__).resolve().parents[2] / "configs" / "worlds"


def _world(**sections: dict[str, Any]) -> World:
    """px4_sih with its mission (configs/missions/px4.yaml: PX4's defaults) and ``sections``
    written into it, the arrival test disabled (a hold that never ends)."""
    world = load_world(WORLDS / "px4_sih.yaml")
    raw = read_yaml(world.mission_path)
    raw.update(mission_overrides(world.landmark_ids, bearings_from(world.home_m,
                                                                   world.landmarks_m),
                                 world.camera.fov_deg))
    raw["arrival"] = {"max_angle_deg": 1e-6}
    raw.update(sections)
    return dataclasses.replace(world, mission=build_mission(raw, str(world.mission_path)))


def _rms_true_speed(world: World) -> float:
    """RMS of the true speed (0.5 s central differences of the truth) from 20 to 40 s."""
    start = random_starts(world, 1, seed=0)[0]
    trace = run_episode(EpisodeSpec(world=world, seed=0, start_m=start, max_time_s=40.0,
                                    keep_trace=True)).trace
    t = np.array(trace.t_s)
    p = np.array(trace.position_m)
    k = 25  # 0.5 s at the 50 Hz control rate
    v = (p[2 * k:] - p[:-2 * k]) / (t[2 * k:] - t[:-2 * k])[:, None]
    speed = np.linalg.norm(v, axis=1)[t[k:-k] > 20.0]
    return float(np.sqrt(np.mean(speed ** 2)))


def test_px4s_defaults_hold_stiller_than_the_gains_it_flew_before() -> None:
    # velocity setpoints, PX4's default until the inertial velocity (issue 21, sixth session:
    # tests/closed_loop/test_inertial_velocity_closed_loop.py holds it against these)
    velocity = {"autopilot": "px4", "setpoint": "velocity"}
    new = _rms_true_speed(_world(mavlink=velocity))
    old = _rms_true_speed(_world(control={"accel_gain": 6.0, "damping": 1.2}, mavlink=velocity))
    print(f"px4_sih start 0, 20-40 s: RMS true speed {new:.3f} m/s (old gains {old:.3f})")
    # measured 0.75 x on this start (0.72-0.78 x over 6 starts)
    assert new < 0.85 * old
