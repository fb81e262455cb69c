"""The inertial velocity estimate closed loop in lockstep (control.velocity_source:
bearings_inertial, acceleration setpoints).

On the PX4 twin (configs/worlds/px4_sih.yaml: the velocity estimate's error a 0.08 m/s bias
walking 0.2 m/s over 2 s, drag 1 / s, a 0.3 m/s^2 sink) PX4's default velocity setpoints fly
the autopilot's velocity loop on that estimate, and acceleration setpoints damped on it carry
its error into the motion; damped on the filter's velocity (the bearings' displacement and the
companion's own commands) the vehicle holds still at home.

The second test: the batched engine flies the scalar engine's episodes with the option on,
the same metrics.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sim.lockstep.batched import batch_key, run_batched
from sim.lockstep.engine import EpisodeSpec, run_episode
from sim.lockstep.scenarios import random_starts
from sim.lockstep.world import World, load_world
from tests.closed_loop.test_velocity_correction_closed_loop import with_mission

ROOT = Path(__file__).resolve().parents[2]
WORLDS = ROOT / "configs" / "worlds"
NEVER = {"max_speed": 1e-9}  # the arrival test never declares: the flight goes on
INERTIAL = {"velocity_source": "bearings_inertial"}


def truth_speed_rms(world: World, start: np.ndarray) -> float:
    """RMS true speed from 15 to 25 s (from the traced positions), the arrival test off."""
    r = run_episode(EpisodeSpec(world=world, seed=0, start_m=start, noise_deg=0.0,
                                keep_trace=True, max_time_s=25.0))
    t = np.array(r.trace.t_s)
    p = np.array(r.trace.position_m)
    v = np.diff(p, axis=0) / np.diff(t)[:, None]
    late = t[1:] >= 15.0
    assert float(np.max(np.array(r.trace.distance_m)[1:][late])) < 1.0  # near home
    return float(np.sqrt(np.mean(np.sum(v[late] ** 2, axis=1))))


def test_the_vehicle_holds_still_on_the_filter_s_velocity() -> None:
    base = load_world(WORLDS / "px4_sih.yaml")
    start = random_starts(base, 1, seed=7)[0]
    # velocity setpoints (PX4's default until the sixth session of issue 21)
    shipped = truth_speed_rms(with_mission(base, arrival=NEVER, mavlink={"setpoint": "velocity"}),
                              start)
    reported = truth_speed_rms(with_mission(base, arrival=NEVER, mavlink={"setpoint": "accel"},
                                            control={"velocity_source": "reported"}), start)
    inertial = truth_speed_rms(with_mission(base, arrival=NEVER, mavlink={"setpoint": "accel"},
                                            control=INERTIAL), start)
    # Measured (bench/accel_oracle.py --still, 6 starts, 20-40 s): 0.163, 0.213, 0.002 m/s.
    assert shipped > 0.08 and reported > 0.08
    assert inertial < 0.25 * min(shipped, reported)


def test_the_batched_engine_flies_it_as_the_scalar_engine() -> None:
    base = load_world(WORLDS / "px4_sih.yaml")
    world = with_mission(base, mavlink={"setpoint": "accel"}, control=INERTIAL)
    starts = random_starts(base, 2, seed=3)
    specs = [EpisodeSpec(world=world, seed=n, start_m=s, noise_deg=0.5, max_time_s=40.0)
             for n, s in enumerate(starts)]
    assert batch_key(specs[0]) is not None
    batched = run_batched(specs)
    for spec, b in zip(specs, batched, strict=True):
        scalar = run_episode(spec).metrics
        assert scalar["declared_arrived"] and b.metrics["declared_arrived"]
        for key in ("error_at_declaration_m", "speed_at_declaration_m_s", "time_to_arrival_s"):
            assert b.metrics[key] == scalar[key], key


def test_speed_sigmas_only_delays_a_declaration_and_the_engines_agree() -> None:
    """arrival.speed_sigmas (the filter's speed plus z of its 1-sigma at every tick) makes the
    clause stricter and the flight does not depend on the test before its declaration, so with
    z = 1 each episode declares no sooner than with z = 0, at least one later (at 0.5 deg noise
    the filter's sigma near home is a few cm/s), and the batched engine declares where the
    scalar engine does."""
    base = load_world(WORLDS / "px4_sih.yaml")
    starts = random_starts(base, 2, seed=3)
    times: dict[float, list[float]] = {}
    for z in (0.0, 3.0):
        world = with_mission(base, mavlink={"setpoint": "accel"}, control=INERTIAL,
                             arrival={"speed_sigmas": z})
        specs = [EpisodeSpec(world=world, seed=n, start_m=s, noise_deg=0.5, max_time_s=25.0)
                 for n, s in enumerate(starts)]
        batched = run_batched(specs)
        times[z] = []
        for spec, b in zip(specs, batched, strict=True):
            one = run_episode(spec)
            scalar = one.metrics
            assert b.metrics["declared_arrived"] == scalar["declared_arrived"]
            assert scalar["declared_arrived"] or z > 0.0
            for key in ("error_at_declaration_m", "speed_at_declaration_m_s", "time_to_arrival_s"):
                assert b.metrics[key] == scalar[key], (z, key)
            # the episode ends once the truth has arrived and the companion has declared (the
            # truth arrives first on these starts: the end is the declaration), or at 25 s
            assert b.sim_time_s == one.sim_time_s
            times[z].append(one.sim_time_s)
    assert all(t1 >= t0 for t0, t1 in zip(times[0.0], times[3.0], strict=True)), times
    assert any(t1 > t0 for t0, t1 in zip(times[0.0], times[3.0], strict=True)), times
