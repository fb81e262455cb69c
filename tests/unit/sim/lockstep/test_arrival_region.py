"""The arrival test's region in metres, and every shipped world's thresholds against its radius."""

from __future__ import annotations

import math
from pathlib import Path

import msgspec
import numpy as np
import pytest

from sim.lockstep.arrival_region import _passes, arrival_region, directions
from sim.lockstep.world import build_world, load_world
from tests.conftest import CONFIGS

SHIPPED = sorted((CONFIGS / "worlds").glob("*.yaml"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_no_shipped_world_can_declare_outside_its_arrival_radius(path: Path) -> None:
    world = load_world(path)
    region = arrival_region(world, n_directions=200)
    assert 0.0 < region.inner_m <= region.outer_m <= world.file.arrival_radius_m


def test_region_edges_are_where_the_test_changes() -> None:
    world = load_world(CONFIGS / "worlds" / "default.yaml")
    region = arrival_region(world, n_directions=100)
    home = world.home_m
    for d in directions(100, 3):
        assert _passes(world, home + 0.98 * region.inner_m * d)
    assert not _passes(world, home + (region.outer_m + 0.01) * region.worst_direction)
    assert _passes(world, home + (region.outer_m - 0.01) * region.worst_direction)


def test_a_looser_angle_threshold_widens_the_region(tmp_path: Path) -> None:
    raw = msgspec.to_builtins(load_world(CONFIGS / "worlds" / "default.yaml").file)
    mission = CONFIGS / "missions" / "default.yaml"
    tight = build_world({**raw, "mission": str(mission)}, "tight", CONFIGS / "worlds")
    loose_path = tmp_path / "loose.yaml"
    loose_path.write_text(mission.read_text().replace("max_angle_deg: 0.5", "max_angle_deg: 2.0")
                          .replace("max_delta: 0.005", "max_delta: 0.05"))
    loose = build_world({**raw, "mission": str(loose_path)}, "loose", CONFIGS / "worlds")
    r_tight = arrival_region(tight, n_directions=100)
    r_loose = arrival_region(loose, n_directions=100)
    # Angle-limited when delta is loose: 4x the angle gives about 4x the region.
    assert r_loose.outer_m > 2.0 * r_tight.outer_m
    assert r_loose.outer_m > 0.3  # what the shipped thresholds must not allow


def test_directions_are_unit_and_spread() -> None:
    d3 = directions(500, 3)
    assert np.allclose(np.linalg.norm(d3, axis=1), 1.0)
    assert abs(d3.mean(axis=0)).max() < 0.02
    d2 = directions(8, 2)
    assert np.allclose(np.linalg.norm(d2, axis=1), 1.0)
    assert math.isclose(float(d2[0] @ d2[1]), math.cos(math.pi / 4), abs_tol=1e-9)
