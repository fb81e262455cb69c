"""Closed-loop episodes that need each part of the safety filter's model (issue 13).

The filter (companion.core.safety) predicts h'' of every landmark's cone constraint from the
tracked bearings, their rates and 1/range; three parts of that model are checked here in
closed loop (camera, tracker, filter, vehicle), each by an episode the filter keeps inside
the cone and that is lost when the part is dropped:

1. **The looming term** 2 rho (u . w) u' of u'' (flying at landmarks spreads their bearings
   ever faster) and 2. **the lag compensation** (the tracker's constant-rate filter reports
   the rate of about ``rate_lag_s`` ago while the bearings accelerate; the filter's observer
   of that lag). The nominal command here is an adversary, not the homing law: full
   acceleration (``control.max_accel``) along the gimbal axis, i.e. straight at the
   landmarks, which widens their cone fastest, from 18 m above four_10m's home at rest, at
   2 deg camera noise. The filter must stop a dive that reaches about 7 m/s. With the
   default settings it does, on every seed flown (0-7; the worst landmark stays 0.8-2.3 deg
   inside the cone). Measured with the part dropped (bench/safety_terms_search.py): without
   the looming term 5 of those 8 seeds leave the cone (15-101 frames), without the lag
   compensation 2 (seeds 0 and 5: 96 and 3 frames). The test flies seeds 0, 1 and 5.
3. **The recovery gain** (gamma where the barrier is already negative, a start inside the
   margin band): a harsh-bench start (near_coincident.yaml, start 5: 4.5 m/s along the
   direction that widens the cone fastest), flown by the field without its FOV guard, so
   that the filter alone keeps the cone: 0 frames out with the filter, 17 with the recovery
   gain set to the in-set gain (``recovery_gain_per_s`` = ``gain_per_s``), 23 without
   the filter.

Dropping a part was done by editing a copy of companion/core/safety.py (the report of the
session that wrote this lists each edit and the failures seen). Noise seeds are fixed, so
each episode is one fixed property of the laws and models.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from companion.core.homing import HomingLaw, HomingParams, HomingStep
from companion.core.safety import SafetyParams
from companion.core.types import FloatArray, TrackedBearings
from sim.bench.batch import run_many
from sim.lockstep.engine import EpisodeSpec
from sim.lockstep.laws import TunedField
from sim.lockstep.world import load_world
from tests.closed_loop.aims import mean_aim
from tests.closed_loop.test_fov_guard import WORLDS_DIR

DIVE_START = [0.0, 0.0, -28.0]
DIVE_SEEDS = (0, 1, 5)
DIVE_NOISE_DEG = 2.0
DIVE_TIME_S = 8.0
DEFAULT_SAFETY = SafetyParams()
RECOVERY_START = ([4.5666, 1.9257, -8.4489], [3.8564, -1.3990, 1.8964])


@dataclasses.dataclass(frozen=True)
class Dive:
    """A law factory whose command is full acceleration along the gimbal axis (at the
    landmarks), flown with the safety filter ``safety`` (None: without one). Bearing-only:
    the axis is the homing law's (the mean of the tracked bearings)."""

    safety: SafetyParams | None = DEFAULT_SAFETY

    def __call__(self, params: HomingParams) -> _DiveLaw:
        return _DiveLaw(HomingLaw(params), params.gains.max_accel_m_s2)

    def safety_for(self, mission: SafetyParams) -> SafetyParams | None:
        return self.safety


class _DiveLaw:
    def __init__(self, law: HomingLaw, max_accel_m_s2: float) -> None:
        self.law = law
        self.max_accel = max_accel_m_s2

    def step(self, tracked: TrackedBearings, velocity_m_s: FloatArray) -> HomingStep:
        hs = self.law.step(tracked, velocity_m_s)
        if hs.accel_ned_m_s2 is None or hs.gimbal_axis_ned is None:
            return hs
        return dataclasses.replace(hs, accel_ned_m_s2=self.max_accel * hs.gimbal_axis_ned)


def _dive(seed: int, law: Dive) -> EpisodeSpec:
    world = mean_aim(load_world(WORLDS_DIR / "four_10m.yaml"))  # found with the mean aim
    return EpisodeSpec(world=world, seed=seed, start_m=np.array(DIVE_START),
                       start_velocity_m_s=np.zeros(3), noise_deg=DIVE_NOISE_DEG, dropout=0.0,
                       velocity_noise_m_s=0.0, law=law, max_time_s=DIVE_TIME_S,
                       tracker_engine="stacked")


def _recovery(law: TunedField) -> EpisodeSpec:
    world = mean_aim(load_world(WORLDS_DIR / "near_coincident.yaml"))  # found with the mean aim
    start, v0 = RECOVERY_START
    return EpisodeSpec(world=world, seed=0, start_m=np.array(start),
                       start_velocity_m_s=np.array(v0), noise_deg=0.0, dropout=0.0,
                       velocity_noise_m_s=0.0, law=law, max_time_s=30.0,
                       tracker_engine="stacked")


@pytest.fixture(scope="module")
def flown() -> list[dict[str, Any]]:
    specs = [_dive(seed, Dive()) for seed in DIVE_SEEDS]
    specs.append(_dive(DIVE_SEEDS[0], Dive(safety=None)))
    specs.append(_recovery(TunedField("robust-noguard", safety=True)))
    specs.append(_recovery(TunedField("robust-noguard", safety=False)))
    return run_many(specs, processes=2)


def test_filter_stops_a_dive_at_the_landmarks_inside_the_cone(flown: list[dict[str, Any]]) -> None:
    """Fails without the looming term (seeds 0, 1) or the lag compensation (seeds 0, 5)."""
    dives, bare = flown[:len(DIVE_SEEDS)], flown[len(DIVE_SEEDS)]
    for seed, m in zip(DIVE_SEEDS, dives, strict=True):
        print(f"dive, seed {seed}: {m['fov_violations']} frames out (deepest "
              f"{m['max_fov_excess_deg']} deg), peak speed {m['max_speed_mps']} m/s, filter "
              f"active {m['safety_ticks']} ticks")
    print(f"dive without the filter: {bare['fov_violations']} frames out")
    assert bare["fov_violations"] > 0  # the dive does leave the cone unless stopped
    for seed, m in zip(DIVE_SEEDS, dives, strict=True):
        assert m["safety_ticks"] > 0, seed
        assert m["max_speed_mps"] > 5.0, seed  # a fast approach: looming and lag both matter
        assert m["fov_violations"] == 0, seed


def test_recovery_gain_brings_a_harsh_start_back_inside(flown: list[dict[str, Any]]) -> None:
    """Fails when the recovery gain is the in-set gain (17 frames out)."""
    filtered, bare = flown[-2:]
    print(f"near_coincident start 5, no guard: filtered {filtered['fov_violations']} frames out "
          f"(arrived {filtered['arrived']}), unfiltered {bare['fov_violations']}")
    assert bare["fov_violations"] > 0
    assert filtered["fov_violations"] == 0
    assert filtered["arrived"]
