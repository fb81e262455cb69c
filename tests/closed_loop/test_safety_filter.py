"""Closed-loop episodes where the FOV safety filter (companion.core.safety) is what keeps the
landmarks in the camera (issue 13).

1. The field without its FOV guard (the ``robust-noguard`` ablation) flown with the filter,
   from the six harsh starts of tests/closed_loop/test_fov_guard.py: that test shows the
   ablation loses landmarks from each (6 to 1784 frames); here the filter alone, a separate
   stage after the law, keeps every landmark in view on all six and the vehicle arrives.
   Disabling the filter (or breaking it) fails this.
2. A start from the search for harsh starts (random world 106, 8.8 m from the nearest
   landmark, 1.55 m/s along the direction that widens the cone fastest; a brake-then-hold
   witness clears the edge by 0.17 deg, so it can be saved, though the harsh bench's 0.5 deg
   label calls it unrecoverable): the guarded robust field (the mission default) loses a
   landmark for 2 frames, the same field with the filter none.

Noise is off, so each episode is a fixed property of the laws and the models (the tracker
still filters the bearings and estimates their rates: the filter reads the tracker's rates,
and its range estimates come from their parallax). How they were found: the six starts are
test_fov_guard's; the seventh is one of 45 edge starts (2-5 deg inside, 1-2.5 m/s, 16
random worlds, seeds 100-115) flown with and without the filter, the only one with a
witness (margin >= 0) where the unfiltered field broke the cone and the filtered did not.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sim.bench.batch import run_many
from sim.lockstep.engine import EpisodeSpec
from sim.lockstep.laws import TunedField
from sim.lockstep.scenarios import random_world
from sim.lockstep.world import World, load_world
from tests.closed_loop.aims import mean_aim
from tests.closed_loop.test_fov_guard import EPISODES, MAX_TIME_S, WORLDS_DIR

FILTERED_NOGUARD = TunedField("robust-noguard", safety=True)
FILTERED = TunedField("robust", safety=True)
UNFILTERED = TunedField("robust", safety=False)
RANDOM_WORLD_SEED = 106
HARSH_START = ([-3.125, 1.944, -10.0], [-0.035, -1.013, 1.177])


def _spec(world: World, start: list[float], v0: list[float], law: TunedField | str
          ) -> EpisodeSpec:
    return EpisodeSpec(world=world, seed=0, start_m=np.array(start),
                       start_velocity_m_s=np.array(v0), noise_deg=0.0, dropout=0.0,
                       velocity_noise_m_s=0.0, law=law, max_time_s=MAX_TIME_S,
                       tracker_engine="stacked")


@pytest.fixture(scope="module")
def flown() -> list[dict[str, Any]]:
    worlds = {name: load_world(WORLDS_DIR / f"{name}.yaml") for name, *_ in EPISODES}
    specs = [_spec(worlds[name], start, v0, FILTERED_NOGUARD) for name, start, v0, _ in EPISODES]
    harsh = mean_aim(random_world(RANDOM_WORLD_SEED))
    specs += [_spec(harsh, *HARSH_START, law) for law in (FILTERED, UNFILTERED)]
    # What a user flies: the mission as it stands (law "mission"), whose safety.enabled is
    # the default auto (on: the margin leaves room at home), and the same mission with the
    # filter turned off (safety_on False, as `safety: {enabled: false}` gives).
    off = dataclasses.replace(harsh, mission=dataclasses.replace(harsh.mission, safety_on=False))
    specs += [_spec(harsh, *HARSH_START, "mission"), _spec(off, *HARSH_START, "mission")]
    return run_many(specs, processes=2)


def test_filter_alone_keeps_the_cone_where_the_guardless_field_loses_it(
        flown: list[dict[str, Any]]) -> None:
    for (name, start, _, note), m in zip(EPISODES, flown, strict=False):
        print(f"{name} {start} ({note}): filtered, no guard: {m['fov_violations']} frames out, "
              f"filter active {m['safety_ticks']} ticks, arrived {m['arrived']} in "
              f"{m['time_to_arrival_s']} s")
    for (name, start, _, _), m in zip(EPISODES, flown, strict=False):
        assert m["safety_ticks"] > 0, (name, start)
        assert m["fov_violations"] == 0, (name, start)
        assert m["arrived"], (name, start)


def test_filter_keeps_the_cone_on_a_recoverable_harsh_start_the_field_breaks(
        flown: list[dict[str, Any]]) -> None:
    filtered, bare = flown[len(EPISODES):len(EPISODES) + 2]
    print(f"random world {RANDOM_WORLD_SEED} {HARSH_START}: filtered {filtered['fov_violations']}"
          f" frames out (arrived {filtered['arrived']}), unfiltered {bare['fov_violations']}")
    assert bare["fov_violations"] > 0  # the episode is one where the filter matters
    assert filtered["fov_violations"] == 0
    assert filtered["arrived"]


def test_scalar_and_batched_engines_fly_the_filter_alike() -> None:
    # With noise, so the filter's range estimates and the tracker's rates are exercised on
    # noisy draws; the two engines share the noise streams (sim.lockstep.streams).
    harsh = random_world(RANDOM_WORLD_SEED)
    world = load_world(WORLDS_DIR / "four_10m.yaml")
    name, start, v0, _ = EPISODES[1]
    assert name == "four_10m"
    specs = [dataclasses.replace(_spec(harsh, *HARSH_START, FILTERED), noise_deg=0.5),
             dataclasses.replace(_spec(world, start, v0, FILTERED_NOGUARD), noise_deg=0.5)]
    scalar = run_many(specs, processes=1, engine="scalar")
    batched = run_many(specs, processes=1, engine="batched")
    assert all(m["safety_ticks"] > 0 for m in scalar)
    assert scalar == batched


def test_the_default_mission_flies_the_filter(flown: list[dict[str, Any]]) -> None:
    """safety.enabled: auto (the default) flies the filter where the margin leaves room: the
    mission as it stands keeps the cone on the harsh start above, as the robust field with
    the filter does (the same metrics), and the same mission with the filter off breaks it,
    as the robust field alone does."""
    filtered, bare, mission, mission_off = flown[len(EPISODES):]
    assert random_world(RANDOM_WORLD_SEED).mission.safety.enabled == "auto"
    assert mission == filtered and mission["safety_ticks"] > 0
    assert mission_off == bare and mission_off["fov_violations"] > 0


def test_a_narrow_camera_and_a_stiff_law_need_the_filter(tmp_path: Path) -> None:
    """configs/worlds/sitl_arducopter.yaml (the SITL flights' geometry) with a 76 deg camera
    and twice the mission's accel_gain: without the filter the vehicle overshoots the landmarks'
    cone near home, loses them and never arrives; with it (the default, safety.enabled: auto)
    no landmark leaves the camera and it arrives. ArduCopter SITL did the same both ways
    (docs/safety.md, "Against the real autopilots")."""
    text = (WORLDS_DIR / "sitl_arducopter.yaml").read_text()
    assert "fov_deg: 100" in text
    (tmp_path / "w.yaml").write_text(text.replace("fov_deg: 100", "fov_deg: 76"))
    world = load_world(tmp_path / "w.yaml")
    assert world.mission.safety_on
    laws = [TunedField("robust", gain_scale=2.0, safety=s) for s in (True, False)]
    filtered, bare = run_many([EpisodeSpec(world=world, law=law, seed=0, noise_deg=0.0,
                                           max_time_s=30.0) for law in laws], processes=2)
    assert bare["fov_violations"] > 0 and not bare["arrived"]
    assert filtered["fov_violations"] == 0 and filtered["arrived"]
    assert filtered["safety_ticks"] > 0
