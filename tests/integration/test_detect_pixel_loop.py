"""Every shipped 3-D world flown through pixels in simulated time (no sockets).

render -> homing detect's pipeline -> tracker -> homing law (sim.camera.pixel_loop), and
the bearing-level lockstep loop on the same start and seed for comparison. make test
flies each world from its own start; HOMING_PIXEL_STARTS=N adds N random starts per
world. The episodes run on two worker processes (the machine's two cores), then each
case is checked on its own.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sim.camera.pixel_loop import run_pixel_episode
from sim.lockstep.engine import EpisodeSpec, run_episode
from sim.lockstep.scenarios import random_starts
from sim.lockstep.world import load_world

WORLDS = Path(__file__).resolve().parents[2] / "configs" / "worlds"
EXTRA = int(os.environ.get("HOMING_PIXEL_STARTS", "0"))
CASES = [(name, n) for name in ("default", "four_10m", "six", "near_coincident", "paper_fig3_3d")
         for n in range(1 + EXTRA)]


def fly(case: tuple[str, int]) -> dict[str, Any]:
    """The bearing-level and the pixel episode of one case (plain data: it crosses processes)."""
    name, start = case
    world = load_world(WORLDS / f"{name}.yaml")
    start_m = None if start == 0 else random_starts(world, EXTRA, seed=14)[start - 1]
    spec = EpisodeSpec(world=world, seed=start, start_m=start_m)
    bearing_run = run_episode(spec)
    # The pixel flight may take a quarter longer (plus 5 s) than the bearing-level one to
    # arrive. It is stopped 10 s after the later of that and the bearing loop's declaration
    # (its episode ends there), so that one that cannot declare (near_coincident) does not
    # run to max_time_s.
    t_bearing = bearing_run.metrics["time_to_arrival_s"]
    limit_s = 1.25 * t_bearing + 5.0 if t_bearing is not None else None
    stop_s = max(limit_s or 0.0, bearing_run.sim_time_s) + 10.0
    pixels = run_pixel_episode(replace(spec, max_time_s=stop_s))
    return {"bearing": bearing_run.metrics, "limit_s": limit_s, "pixel": pixels.metrics,
            "stats": pixels.pixels.summary(),
            "err_p99": float(np.percentile(pixels.pixels.bearing_error_deg, 99))
            if pixels.pixels.bearing_error_deg else float("inf"),
            "outside": pixels.pixels.frames_marker_outside,
            "detection_rate": pixels.pixels.detection_rate}


@pytest.fixture(scope="module")
def flights() -> dict[tuple[str, int], dict[str, Any]]:
    with ProcessPoolExecutor(max_workers=2) as pool:
        return dict(zip(CASES, pool.map(fly, CASES), strict=True))


@pytest.mark.timeout(900)
@pytest.mark.parametrize(("name", "start"), CASES, ids=[f"{w}-{n}" for w, n in CASES])
def test_world_through_pixels_arrives_like_the_bearing_loop(
        flights: dict[tuple[str, int], dict[str, Any]], name: str, start: int) -> None:
    got = flights[(name, start)]
    bearing, m = got["bearing"], got["pixel"]
    assert bearing["arrived"] and bearing["declared_arrived"]
    assert m["arrived"], (m, got["stats"])
    assert m["fov_violations"] == 0 and got["outside"] == 0
    assert got["err_p99"] < 0.5
    if name == "near_coincident":
        # P2 sits 0.9 deg behind P1 seen from home: P1's marker hides it there, so not every
        # landmark is detected, the companion cannot declare (the truth still arrives), and
        # the last metres, flown on three landmarks, are slower than the bearing loop's.
        assert got["detection_rate"] > 0.5
        return
    assert got["detection_rate"] > 0.9
    assert m["declared_arrived"] and m["error_at_declaration_m"] <= 0.3
    assert m["time_to_arrival_s"] <= got["limit_s"]
