"""World files: truth-derived mission, and errors that name the key."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion.core.measurement import bearings_from
from companion.errors import ConfigError
from sim.lockstep.world import build_world

BASE: dict[str, Any] = {
    "landmarks": {"A": [5, -8, 0], "B": [4, 9, 0], "C": [-10, 1, 0]},
    "home": [0, 0, -15],
    "start": [12, 6, -18],
}


def world(**changes: Any) -> Any:
    return build_world({**BASE, **changes}, "w.yaml", Path.cwd())


def test_world_fills_mission_from_truth() -> None:
    w = world()
    np.testing.assert_allclose(w.mission.home_bearings,
                               bearings_from(w.home_m, w.landmarks_m))
    assert w.mission.landmark_ids == ("A", "B", "C")
    assert w.mission.fov_rad == pytest.approx(np.radians(90))
    assert w.file.max_time_s == 120 and w.file.arrival_radius_m == 0.3


@pytest.mark.parametrize(
    ("changes", "key"),
    [
        ({"start": [1, 2]}, "start"),
        ({"home": [0, 0, -3]}, "home"),  # the cone at home cannot hold every landmark
        ({"camera": {"fov_deg": 200}}, "camera.fov_deg"),
        ({"vehicle": {"drgg": 1}}, "vehicle.drgg"),
        ({"landmarks": {"A": [0, 0, 0]}}, "landmarks"),
        ({"start": [0, 0, 5]}, "start"),
        ({"faults": [{"kind": "occlude", "at_s": 1, "duration_s": 1, "landmark": "Z"}]},
         "faults.landmark"),
        ({"vehicle": {"model": "unicycle"}}, "vehicle.model"),
    ],
)
def test_world_error_names_the_key(changes: dict[str, Any], key: str) -> None:
    with pytest.raises(ConfigError) as info:
        world(**changes)
    assert f"w.yaml: {key}: " in str(info.value)
