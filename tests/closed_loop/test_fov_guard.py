"""Closed-loop episodes where the FOV guard is what keeps the landmarks in view.

On the shipped worlds' admissible starts (5 deg inside the cone, at rest) the guard never
binds: deleting it (``if delta_min >= -guard_margin:`` made always true) left every other
closed-loop test green (issue 11). These episodes start near the edge of the camera cone
(2-4 deg inside it), some close to the landmarks, most moving at 1.5 m/s along the
direction that widens the landmarks' cone fastest (toward the obstacle set): the robust
field (the mission default) flies them home with no landmark ever outside the cone, and the
same field without its guard (the ``robust-noguard`` ablation of sim/lockstep/laws.py, the
repel branch deleted) loses landmarks for the number of frames noted.

How they were found: ``bench/fov_guard_search.py`` (``--starts 30``, the shipped 3-D worlds,
positions from ``random_starts(..., margin_deg=0.5)`` kept within 4 deg of the edge, at 2-15 m
from home, speeds 0, 1.5 and 3 m/s along ``widening_direction``; noise off) flew 375
episodes a law; these are the ones where the guarded field kept the cone and the ablation did
not (8 of them; 2 more close to home with ``--min-dist 1 --max-dist 6``, in
``bench/results/fov_guard_search_close.txt``). The search also found
that from such starts the guarded field itself loses a landmark in about half the episodes
(the guard bounds pairwise angles, not the gimbal's cone): the harsh-starts issue's safety
filter, not this test, is where that is measured. Noise is off, so each episode is a fixed
property of the field and the models; positions and velocities are rounded to the mm. The
search ran on the law before integral action (issue 10); the frame counts noted are those
of the law with it, which keeps all six episodes of this kind. They fly the gains they were
found with (3, 1.2/s, the code defaults): at the default mission's stiffer gains of 2026-12-24
(9, 2.2/s) the guard alone, with the mean aim, lets a landmark out for 2 frames on the ``six``
and ``default`` starts (seen; 0 with the enclosing aim, and 0 on all six with the safety
filter, as that mission flies); this test is about what the guard adds, not about that mission.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sim.bench.batch import run_many
from sim.lockstep.engine import EpisodeSpec
from sim.lockstep.laws import TunedField
from sim.lockstep.world import World, load_world
from tests.closed_loop.aims import mean_aim

WORLDS_DIR = Path(__file__).resolve().parents[2] / "configs" / "worlds"

EPISODES: list[tuple[str, list[float], list[float], str]] = [
    ("four_10m", [-6.471, 7.642, -1.436], [0.0, 0.0, 0.0],
     "at rest 3.7 deg inside the edge, 1.4 m up, 2.2 m from a landmark; ablation: 1746 frames"),
    ("four_10m", [-0.286, 8.356, -6.501], [0.039, -0.911, 1.191],
     "3.0 deg inside, 1.5 m/s toward the obstacle set; ablation: 1784 frames"),
    ("four_10m", [1.99, -9.367, -5.405], [-0.329, 1.006, 1.063],
     "3.1 deg inside, 1.5 m/s toward the obstacle set; ablation: 1783 frames"),
    ("six", [9.938, -0.389, -4.708], [-1.264, -0.291, 0.754],
     "3.0 deg inside, 5.1 m from a landmark, 1.5 m/s toward the obstacle set; ablation: 58"),
    ("default", [-6.658, 9.446, -7.273], [0.745, -0.813, 1.017],
     "2.0 deg inside, 1.5 m/s toward the obstacle set; ablation: 16 frames"),
    ("near_coincident", [-2.602, -0.84, -9.436], [0.511, 0.041, 1.41],
     "2.5 deg inside, 3.7 m from home, 1.5 m/s toward the obstacle set; ablation: 3 frames"),
]
MAX_TIME_S = 90.0
# The field with and without its guard, at the gains the episodes were found with (docstring).
LAWS = {name: TunedField(name, accel_gain=3.0, damping_per_s=1.2)
        for name in ("robust", "robust-noguard")}


def _spec(world: World, start: list[float], v0: list[float], law: str) -> EpisodeSpec:
    return EpisodeSpec(world=world, seed=0, start_m=np.array(start),
                       start_velocity_m_s=np.array(v0), noise_deg=0.0, dropout=0.0,
                       velocity_noise_m_s=0.0, law=LAWS[law], max_time_s=MAX_TIME_S)


@pytest.fixture(scope="module")
def flown() -> list[tuple[dict[str, Any], dict[str, Any]]]:
    # The starts were found with the gimbal aimed at the mean bearing (the default until the
    # enclosing aim); with the enclosing aim the unguarded field keeps them in view too, so
    # they would no longer show what the guard adds.
    worlds = {name: mean_aim(load_world(WORLDS_DIR / f"{name}.yaml")) for name, *_ in EPISODES}
    specs = [_spec(worlds[name], start, v0, law) for name, start, v0, _ in EPISODES
             for law in ("robust", "robust-noguard")]
    ms = run_many(specs, processes=2)
    return list(zip(ms[0::2], ms[1::2], strict=True))


def test_fov_guard_keeps_every_landmark_in_view_where_the_ablation_loses_one(
        flown: list[tuple[dict[str, Any], dict[str, Any]]]) -> None:
    for (name, start, _, note), (guarded, bare) in zip(EPISODES, flown, strict=True):
        print(f"{name} {start} ({note}): guarded {guarded['fov_violations']} frames out of "
              f"the cone, arrived {guarded['arrived']} in {guarded['time_to_arrival_s']} s; "
              f"without the guard {bare['fov_violations']} frames")
    for (name, start, _, _), (guarded, bare) in zip(EPISODES, flown, strict=True):
        assert guarded["fov_violations"] == 0, (name, start)
        assert guarded["arrived"], (name, start)
        # The episode is one where the guard matters: without it a landmark leaves the cone.
        assert bare["fov_violations"] > 0, (name, start)
