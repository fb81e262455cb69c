"""A declaration is a promise that the vehicle is home and still (issue 21).

PX4 SITL declared while it reported 0.15 m/s and the vehicle drifted 0.2 m/s: the autopilot
flies its velocity loop on its own estimate, so an estimate error b makes the vehicle move at
-b while the reported velocity (the estimate) reads the setpoint, near zero. The arrival test's
mean reported velocity cannot see that drift; the bearings can. configs/worlds/px4_sih.yaml
carries PX4 SITL's measured estimate error (a walk of 0.2 m/s per axis over 2 s); on it, start
5 of ``random_starts(world, 12, seed=5)`` declared at a truth speed of 0.26 m/s with the
half-window stillness thresholds of 2 max_angle and 2 max_delta used until then (measured
2026-12-24 with this test's episode). With max_angle / 2 and max_delta / 2 (the deltas' drift
averaged over the pairs) it declares 0.107 m from home at 0.118 m/s.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from sim.bench.batch import run_many
from sim.lockstep.engine import EpisodeSpec, run_episode
from sim.lockstep.scenarios import random_starts
from sim.lockstep.world import load_world

WORLDS = Path(__file__).resolve().parents[2] / "configs" / "worlds"


def _px4_drift_spec() -> EpisodeSpec:
    world = load_world(WORLDS / "px4_sih.yaml")
    start = random_starts(world, 12, seed=5)[5]
    return EpisodeSpec(world=world, seed=5, start_m=start, max_time_s=60.0)


@pytest.fixture(scope="module")
def scalar() -> dict[str, Any]:
    return run_episode(_px4_drift_spec()).metrics


def test_a_drifting_px4_like_vehicle_is_declared_only_when_still(scalar: dict[str, Any]) -> None:
    m = scalar
    print("px4_sih start 5:", m)
    assert m["declared_arrived"]
    assert m["speed_at_declaration_m_s"] is not None
    assert m["speed_at_declaration_m_s"] < 0.2
    assert m["error_at_declaration_m"] <= 0.3


def test_the_batched_engine_records_the_same_declaration(scalar: dict[str, Any]) -> None:
    batched = run_many([_px4_drift_spec()], processes=1, engine="batched")[0]
    for key in ("declared_arrived", "error_at_declaration_m", "speed_at_declaration_m_s"):
        assert batched[key] == scalar[key], key
