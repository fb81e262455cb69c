"""Every YAML file under configs/ loads (DESIGN.md), as the kind its folder says."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.config import load_mission
from sim.lockstep.world import load_world

CONFIGS = Path(__file__).resolve().parents[3] / "configs"
ALL = sorted(CONFIGS.rglob("*.yaml"))


def test_configs_exist() -> None:
    names = {p.relative_to(CONFIGS).as_posix() for p in ALL}
    for want in ["missions/default.yaml", "missions/paper.yaml", "worlds/default.yaml",
                 "worlds/paper_fig3_2d.yaml", "worlds/paper_fig3_3d.yaml", "worlds/four_10m.yaml",
                 "worlds/six.yaml", "worlds/near_coincident.yaml"]:
        assert want in names


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.relative_to(CONFIGS).as_posix())
def test_config_file_loads(path: Path) -> None:
    kind = path.parent.name
    if kind == "missions":
        m = load_mission(path)
        assert len(m.landmark_ids) >= 2
    elif kind == "worlds":
        w = load_world(path)
        assert w.mission.landmark_ids == w.landmark_ids
    elif kind == "cameras":
        from companion.detect.camera_file import load_camera  # noqa: PLC0415

        assert load_camera(path).marker_ids
    elif kind == "calibrations":
        from companion.detect.calibration import load_calibration  # noqa: PLC0415

        assert load_calibration(path).check() is None
    elif kind == "bench":
        from sim.bench.command import load_bench  # noqa: PLC0415

        assert load_bench(path).episodes()
    else:
        pytest.fail(f"unknown config folder {kind}")


def test_paper_mission_is_the_paper_exactly() -> None:
    m = load_mission(CONFIGS / "missions" / "paper.yaml")
    assert (m.field.terminal, m.field.range_proxy, m.field.guard_margin) == ("paper", "min", 0.0)
    assert m.control.damping == 1.0


def test_near_coincident_world_has_a_nearly_coincident_pair() -> None:
    w = load_world(CONFIGS / "worlds" / "near_coincident.yaml")
    assert min(w.mission.desired_pair_angles_deg().values()) < 1.0
