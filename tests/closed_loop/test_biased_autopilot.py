"""Against an autopilot as biased as the real ones, the law must still finish (issue 10).

The failure measured on ArduCopter SITL (CONTRACT section 6; configs/worlds/sitl_arducopter.yaml
is that flight as a world): with the velocity estimate reading 0.022 m/s while still, the
law that damps on the raw reported velocity rests where accel_gain f = damping b, 0.18 m
from home, and never declares arrival. The mock reproduces it (the first test, with the law
shipped until 2026-12-15); the law of the mission defaults (a stiffer tangential pull and
integral action on the field near home) brings the vehicle inside the arrival region and
declares, here and on every shipped world with its SITL-like default errors.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim.bench.batch import run_many
from sim.lockstep.engine import EpisodeSpec, run_episode
from sim.lockstep.laws import TunedField
from sim.lockstep.scenarios import random_starts
from sim.lockstep.world import load_world
from tests.closed_loop.test_velocity_correction_closed_loop import with_mission

WORLDS = Path(__file__).resolve().parents[2] / "configs" / "worlds"
SITL = WORLDS / "sitl_arducopter.yaml"
# The law shipped until 2026-12-15 with the gains it shipped with (3, 1.2/s): the stall is
# damping b / (accel_gain x field slope) from home, so at the default mission's stiffer gains of
# 2026-12-24 (9, 2.2/s: 0.61x the offset) the same law rests inside the arrival region and
# declares (seen: this start declared); the reproduction is of the law as it flew on SITL.
CLASSIC = TunedField("robust-classic", accel_gain=3.0, damping_per_s=1.2)
# The shipped worlds with the ArduCopter-SITL-like default errors (the Fig. 3 worlds keep the
# paper's ideal vehicle; px4_sih, far noisier, is counted over starts in its own test).
ERRORS_ON = [p for p in sorted(WORLDS.glob("*.yaml"))
             if "paper_fig3" not in p.name and p.name != "px4_sih.yaml"]


def test_the_biased_mock_reproduces_the_arducopter_sitl_stall() -> None:
    world = load_world(SITL)
    m = run_episode(EpisodeSpec(world=world, seed=1, law=CLASSIC, max_time_s=120.0,
                                keep_trace=True)).metrics
    print("robust-classic on sitl_arducopter:", m)
    assert not m["declared_arrived"]
    # At rest near home, short of the arrival region (the SITL run: 0.18 m, then still).
    assert 0.1 <= m["final_error_m"] <= 0.3


def test_the_same_vehicle_without_its_errors_lets_the_classic_law_declare() -> None:
    world = load_world(SITL)
    m = run_episode(EpisodeSpec(world=world, seed=1, law=CLASSIC, max_time_s=120.0,
                                perfect_vehicle=True)).metrics
    assert m["declared_arrived"] and m["error_at_declaration_m"] <= 0.15


def test_the_mission_law_finishes_against_the_biased_sitl_like_vehicle() -> None:
    world = load_world(SITL)
    m = run_episode(EpisodeSpec(world=world, seed=1, law="mission", max_time_s=120.0)).metrics
    print("mission law on sitl_arducopter:", m)
    assert m["arrived"] and m["declared_arrived"]
    assert m["error_at_declaration_m"] <= 0.15
    assert m["time_to_arrival_s"] <= 40.0


@pytest.mark.parametrize("path", ERRORS_ON, ids=lambda p: p.stem)
def test_every_shipped_world_with_autopilot_errors_declares_within_the_radius(path: Path) -> None:
    world = load_world(path)
    starts = random_starts(world, 4, seed=77)
    ms = run_many([EpisodeSpec(world=world, seed=n, start_m=s, noise_deg=0.5, dropout=0.05)
                   for n, s in enumerate(starts)], processes=2)
    declared = [m["error_at_declaration_m"] for m in ms if m["declared_arrived"]]
    print(f"{path.stem}: {len(declared)}/{len(ms)} declared, errors {declared}, "
          f"T {[m['time_to_arrival_s'] for m in ms]}")
    assert len(declared) == len(ms)
    assert max(declared) <= world.file.arrival_radius_m
    assert all(m["arrived"] for m in ms)
    assert np.median([m["time_to_arrival_s"] for m in ms]) <= 40.0


def test_px4_sih_like_vehicle_classic_law_wanders_mission_law_declares() -> None:
    # configs/worlds/px4_sih.yaml carries PX4 SITL's measured errors: the law until
    # 2026-12-15 wandered there 1-2 m and never declared; the PX4 mission (velocity
    # setpoints) declared. Counted over starts: single episodes of this vehicle are a lottery.
    # The classic law damps on the reported velocity (PX4's defaults now damp on the inertial
    # velocity, which makes even the classic law declare: issue 21, sixth session).
    world = load_world(WORLDS / "px4_sih.yaml")
    reported = with_mission(world, mavlink={"setpoint": "velocity"})  # as until then
    starts = random_starts(world, 6, seed=3)
    specs = [EpisodeSpec(world=reported if law == "robust-classic" else world, seed=n,
                         start_m=s, law=law)
             for law in ("robust-classic", "mission") for n, s in enumerate(starts)]
    ms = run_many(specs, processes=2)
    classic, mission = ms[:6], ms[6:]
    print("px4_sih classic:", [(m["declared_arrived"], m["final_error_m"]) for m in classic])
    print("px4_sih mission:", [(m["declared_arrived"], m["error_at_declaration_m"]) for m in mission])
    assert sum(m["declared_arrived"] for m in classic) <= 1
    assert np.median([m["final_error_m"] for m in classic]) >= 0.5
    declared = [m["error_at_declaration_m"] for m in mission if m["declared_arrived"]]
    assert len(declared) >= 4 and max(declared) <= 0.3
