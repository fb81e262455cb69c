"""`homing demo --camera render`: the whole chain as processes, pixels included, arrives.

rendered frames (homing sim --camera render) -> homing detect -> bearings on Zenoh ->
homing fly -> MAVLink -> the mock. make test flies the default world from its own start
(about 40 s of real time), secured as ``homing demo --secure`` secures it (every Zenoh link
over mutual TLS, the companion taking bearings only from the certificate named camera: the
detector's; every MAVLink link signed); HOMING_PIXEL_DEMO_ALL=1 flies every shipped 3-D
world (several minutes), the others without TLS.

Besides the contract's FOV metric (a landmark outside the cone), the truth stream gives
the camera axis: a marker centre that projects outside the picture counts as having
left the image.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from sim.camera.image_node import axis_rotation, render_setup
from sim.camera.render import project_points
from sim.demo import DemoSecurity, Watcher, run_demo
from sim.lockstep.world import load_world

WORLDS = Path(__file__).resolve().parents[2] / "configs" / "worlds"
ALL = ["default", "four_10m", "six", "near_coincident", "paper_fig3_3d"]
NAMES = ALL if os.environ.get("HOMING_PIXEL_DEMO_ALL") else ["default"]


class ImageWatch:
    """Counts truth samples in which a marker centre left the picture."""

    def __init__(self, world_path: Path) -> None:
        world = load_world(world_path)
        self.setup = render_setup(world)
        self.centres = np.vstack([p.centre_ned for p in self.setup.plates])
        self.samples = 0
        self.outside = 0

    def check(self, position: np.ndarray, axis: np.ndarray) -> None:
        cam = self.setup.camera
        pix, depth = project_points(self.centres, position, axis_rotation(axis), cam)
        inside = (depth > 0) & (pix[:, 0] >= 0) & (pix[:, 0] <= cam.width_px - 1) & (
            pix[:, 1] >= 0) & (pix[:, 1] <= cam.height_px - 1)
        self.samples += 1
        self.outside += int(not bool(inside.all()))


@pytest.mark.timeout(900)
@pytest.mark.parametrize("name", NAMES)
def test_demo_through_pixels_arrives(tmp_path: Path, name: str,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    world_path = WORLDS / f"{name}.yaml"
    watch = ImageWatch(world_path)
    axes: list[tuple[np.ndarray, np.ndarray]] = []
    original = Watcher.on_truth

    def on_truth(self: Watcher, msg: dict[str, object]) -> None:
        original(self, msg)
        axes.append((np.asarray(msg["position"], float), np.asarray(msg["camera_axis"], float)))

    monkeypatch.setattr(Watcher, "on_truth", on_truth)  # also keep the camera axes
    secure = name == "default" and shutil.which("openssl") is not None
    security = DemoSecurity.make(tmp_path) if secure else None
    m = run_demo(world_path, tmp_path, plot=None, log=tmp_path / "flight.jsonl",
                 json_out=tmp_path / "m.json", quiet=True, camera="render", security=security)
    for pos, axis in axes[::5]:
        watch.check(pos, axis)
    detect_log = (tmp_path / "detect.stderr.txt").read_text()
    assert m["arrived"], (m, detect_log[-2000:])
    assert m["fov_violations"] == 0
    assert watch.samples > 100 and watch.outside == 0
    assert m["bearing_msgs_rejected"] == 0
    assert "homing detect:" in detect_log and "published" in detect_log  # it stopped cleanly
    if secure:  # the bearings came over TLS from the detector's certificate, and only there
        fly_log = (tmp_path / "fly.stderr.txt").read_text()
        assert "authenticated as camera" in fly_log, fly_log[-2000:]
        assert "tcp/" not in (tmp_path / "mission.yaml").read_text()
        assert "tcp/" not in (tmp_path / "camera.yaml").read_text()
        # ... and MAVLink signed: the companion's link and the detector's attitude link
        assert "signing_key_file" in (tmp_path / "mission.yaml").read_text()
        assert "signing_key_file" in (tmp_path / "camera.yaml").read_text()
    if name != "near_coincident":  # there P2 hides behind P1's marker near home
        assert m["declared_arrived"] and m["error_at_declaration_m"] <= 0.3
