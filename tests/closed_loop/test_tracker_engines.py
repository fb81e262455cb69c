"""The two tracker engines fly the same episode: ``filterpy`` and ``stacked`` in lockstep.

The stacked engine is the filterpy filter batched (tests/unit/core/test_stacked_tracker.py
checks it frame by frame); here each shipped world flies one noisy episode (2 deg, 10 %
dropouts: the gate is busy) under each engine, and every metric must agree. The comparison
means something only if the two runs use two engines: the bearing source each spec builds is
checked to be the engine it names (a factory that ignored ``stacked`` compared filterpy with
itself and stayed green).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from companion.core.stacked_tracker import StackedBearingTracker
from companion.core.tracker import BearingTracker
from sim.lockstep.engine import EpisodeSpec, make_bearing_source, run_episode
from sim.lockstep.world import load_world

ENGINES = {"filterpy": BearingTracker, "stacked": StackedBearingTracker}
WORLDS = sorted((Path(__file__).resolve().parents[2] / "configs" / "worlds").glob("*.yaml"))


@pytest.mark.parametrize("path", WORLDS, ids=[p.stem for p in WORLDS])
def test_engines_fly_the_same_episode(path: Path) -> None:
    world = load_world(path)
    results = {}
    for engine, cls in ENGINES.items():
        spec = EpisodeSpec(world=world, seed=11, noise_deg=2.0, dropout=0.1, law="robust",
                           tracker_engine=engine, max_time_s=60.0)  # type: ignore[arg-type]
        assert type(make_bearing_source(spec)) is cls
        results[engine] = run_episode(spec).metrics
    a, b = results["filterpy"], results["stacked"]

    assert a.keys() == b.keys()
    for key, va in a.items():
        vb = b[key]
        if isinstance(va, float) and isinstance(vb, float):
            assert math.isclose(va, vb, rel_tol=1e-6, abs_tol=1e-6) or (
                math.isnan(va) and math.isnan(vb)), key
        else:
            assert va == vb, key
