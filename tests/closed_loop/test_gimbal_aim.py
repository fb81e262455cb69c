"""The gimbal aimed at the centre of the bearings' smallest enclosing cone (``gimbal.aim:
enclosing``, companion/core/aim.py) keeps a harsh start in view that the mean aim loses
(issue 13).

The episode is the harsh bench's (configs/bench/harsh.yaml) default.yaml start 4 at 2 deg
camera noise, the one recoverable start that every guarded law broke with the mean aim,
filter or not (docs/safety.md): its truth path leaves 0.75 deg of room around the mean
bearing, 3.25 deg around the enclosing cone's centre, and in its first second the fresh
tracks' errors (1-4 deg per landmark) move the mean aim by 1.5-4.6 deg, so landmark C leaves
the camera, its coasting track drifts and drags the aim further. With the enclosing aim the
robust field keeps every landmark in view, with the filter too, and arrives. Seeded: one
fixed property of the laws and models. Both engines fly it alike.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from sim.bench.batch import run_many
from sim.lockstep.engine import EpisodeSpec
from sim.lockstep.world import load_world
from tests.closed_loop.test_fov_guard import WORLDS_DIR

START = [-3.4975, -0.6933, -10.8063]
VELOCITY = [0.0359, 0.0775, 1.0081]
SEED = 3350934046  # the harsh bench's noise seed of this start and condition
LAWS = ("robust+mean", "robust+enclosing", "robust+enclosing+safety")


def _spec(law: str) -> EpisodeSpec:
    return EpisodeSpec(world=load_world(WORLDS_DIR / "default.yaml"), seed=SEED,
                       start_m=np.array(START), start_velocity_m_s=np.array(VELOCITY),
                       noise_deg=2.0, dropout=0.0, law=law, max_time_s=20.0,
                       tracker_engine="stacked")


@pytest.fixture(scope="module")
def flown() -> dict[str, dict[str, Any]]:
    return dict(zip(LAWS, run_many([_spec(law) for law in LAWS], processes=2), strict=True))


def test_enclosing_aim_keeps_the_start_the_mean_aim_loses(flown: dict[str, dict[str, Any]]
                                                          ) -> None:
    for law, m in flown.items():
        print(f"default.yaml harsh start 4, 2 deg: {law}: {m['fov_violations']} frames out "
              f"(deepest {m['max_fov_excess_deg']} deg), arrived {m['arrived']}")
    assert flown["robust+mean"]["fov_violations"] > 0  # the mean aim loses a landmark here
    for law in LAWS[1:]:
        assert flown[law]["fov_violations"] == 0, law
        assert flown[law]["arrived"], law


def test_engines_fly_the_enclosing_aim_alike() -> None:
    specs = [_spec("robust+enclosing+safety")]
    assert run_many(specs, processes=1, engine="scalar") == run_many(specs, processes=1,
                                                                     engine="batched")
