"""Every shipped 3-D world flown through pixels in simulated time (no sockets).

render -> homing detect's pipeline -> tracker -> homing law (sim.camera.pixel_loop), and
the bearing-level lockstep loop on the same start and seed for comparison. make test
flies each world from its own start; HOMING_PIXEL_STARTS=N adds N random starts per
world (what docs/detect.md reports).
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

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


@pytest.mark.timeout(600)
@pytest.mark.parametrize(("name", "start"), CASES, ids=[f"{w}-{n}" for w, n in CASES])
def test_world_through_pixels_arrives_like_the_bearing_loop(name: str, start: int) -> None:
    world = load_world(WORLDS / f"{name}.yaml")
    start_m = None if start == 0 else random_starts(world, EXTRA, seed=14)[start - 1]
    spec = EpisodeSpec(world=world, seed=start, start_m=start_m)
    bearing_run = run_episode(spec)
    bearing = bearing_run.metrics
    assert bearing["arrived"] and bearing["declared_arrived"]
    # The pixel flight may take a quarter longer (plus 5 s) than the bearing-level one to
    # arrive. It is stopped 10 s after the later of that and the bearing loop's declaration
    # (its episode ends there), so that one that cannot declare (near_coincident) does not
    # run to max_time_s.
    limit_s = 1.25 * bearing["time_to_arrival_s"] + 5.0
    stop_s = max(limit_s, bearing_run.sim_time_s) + 10.0
    pixels = run_pixel_episode(replace(spec, max_time_s=stop_s))
    m = pixels.metrics
    assert m["arrived"], (m, pixels.pixels.summary())
    assert m["fov_violations"] == 0 and pixels.pixels.frames_marker_outside == 0
    assert np.percentile(pixels.pixels.bearing_error_deg, 99) < 0.5
    if name == "near_coincident":
        # P2 sits 0.9 deg behind P1 seen from home: P1's marker hides it there, so not every
        # landmark is detected, the companion cannot declare (the truth still arrives), and
        # the last metres, flown on three landmarks, are slower than the bearing loop's.
        assert pixels.pixels.detection_rate > 0.5
        return
    assert pixels.pixels.detection_rate > 0.9
    assert m["declared_arrived"] and m["error_at_declaration_m"] <= 0.3
    assert m["time_to_arrival_s"] <= limit_s
