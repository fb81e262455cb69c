"""The camera file: what it accepts and the one-line errors for what it does not."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from companion.detect.camera_file import build_camera, load_camera
from companion.errors import ConfigError

CONFIGS = Path(__file__).resolve().parents[3] / "configs" / "cameras"

INLINE: dict[str, Any] = {
    "source": "zenoh:homing/camera/image",
    "calibration": {"width": 640, "height": 480,
                    "camera_matrix": [[240, 0, 319.5], [0, 240, 239.5], [0, 0, 1]]},
    "markers": {"ids": {0: "A", 1: "B"}},
    "attitude": {"source": "frame"},
}


def build(**changes: Any) -> Any:
    raw = {**INLINE, **changes}
    return build_camera(raw, "cam.yaml", CONFIGS)


def test_inline_camera_loads_with_defaults() -> None:
    setup = build()
    assert setup.marker_ids == {0: "A", 1: "B"}
    assert setup.calibration.focal_px == 240.0
    assert setup.zenoh.status_key == "homing/detect/status"  # not the companion's status key
    assert setup.file.publish_frame == "camera"


def test_shipped_example_with_a_filestorage_calibration() -> None:
    setup = load_camera(CONFIGS / "usb_gimbal.yaml")
    assert setup.calibration.model == "pinhole" and setup.calibration.dist_coeffs.shape == (5,)
    assert setup.attitude.source == "gimbal"


def test_shipped_example_with_ros_fisheye_and_a_body_mount() -> None:
    setup = load_camera(CONFIGS / "fixed_down_ros.yaml")
    assert setup.calibration.model == "fisheye"
    assert setup.attitude.mount_frame == "body" and setup.attitude.q_mount is not None


@pytest.mark.parametrize(("changes", "needle"), [
    ({"sourc": "x"}, "unknown key"),
    ({"markers": {"ids": {0: "A"}, "dictionary": "apriltag_99"}}, "markers.dictionary"),
    ({"markers": {"ids": {700: "A"}}}, "markers.ids.700"),
    ({"markers": {"ids": {0: "A", 1: "A"}}}, "mapped from two markers"),
    ({"markers": {"ids": {}}}, "at least one"),
    ({"attitude": {"source": "gimbal"}}, "attitude.mavlink_url"),
    ({"attitude": {"source": "mount"}}, "mount"),
    ({"calibration": {"width": 640, "height": 480}}, "calibration"),
    ({"calibration": {"file": "x.yaml", "camera_matrix": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}},
     "not both"),
    ({"calibration": {"camera_matrix": [[240, 0, 319.5], [0, 240, 239.5], [0, 0, 1]]}},
     "width and height"),
    ({"attitude": {"source": "frame", "max_age_s": -1}}, "attitude.max_age_s"),
])
def test_bad_camera_files_name_the_key(changes: dict[str, Any], needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        build(**changes)


def test_unknown_key_suggests_the_right_one(tmp_path: Path) -> None:
    path = tmp_path / "cam.yaml"
    path.write_text(yaml.safe_dump({**INLINE, "markers": {"ids": {0: "A"}, "refin": "subpix"}}))
    with pytest.raises(ConfigError, match=r"markers\.refin: unknown key \(did you mean 'refine'"):
        load_camera(path)
