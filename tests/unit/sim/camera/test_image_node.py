"""The rendering camera plugin: rate, stamps, true attitude, faults, and its camera file."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion.detect.camera_file import build_camera
from companion.detect.image_codec import decode_image
from companion.detect.markers import MarkerDetector
from companion.errors import ConfigError
from companion.protocol.bearing_codec import quaternion_matrix
from sim.autopilot.gimbal import Gimbal
from sim.camera.image_node import (
    ImageCameraNode,
    angular_velocity,
    axis_rotation,
    camera_file_for,
    camera_rotation,
    render_setup,
)
from sim.lockstep.truth import SimTruth
from sim.lockstep.world import load_world

WORLDS = Path(__file__).resolve().parents[4] / "configs" / "worlds"


class FakeAutopilot:
    def __init__(self, gimbal: Gimbal) -> None:
        self.gimbal = gimbal


def run_node(world_name: str, seconds: float, faults: list[dict[str, Any]] | None = None
             ) -> tuple[list[bytes], Any]:
    world = load_world(WORLDS / world_name, {"faults": faults} if faults else None)
    sent: list[bytes] = []
    node = ImageCameraNode(world, np.random.default_rng(0), publish=sent.append)
    gimbal = Gimbal.aimed_at(world.start_m, world.landmarks_m)
    node.attach(FakeAutopilot(gimbal))
    for n in range(int(seconds * 200)):
        t = n / 200.0
        node(SimTruth(t, 1000.0 + t, world.start_m, np.zeros(3), gimbal.axis_ned))
    return sent, world


def test_frames_at_the_world_rate_with_capture_stamps_and_true_attitude() -> None:
    sent, world = run_node("default.yaml", 1.0)
    assert len(sent) == 30
    msgs = [decode_image(p) for p in sent]
    assert [m.seq for m in msgs] == list(range(1, 31))
    assert msgs[1].stamp_s - msgs[0].stamp_s == pytest.approx(1 / 30, abs=0.005)
    gimbal = Gimbal.aimed_at(world.start_m, world.landmarks_m)
    assert msgs[0].q_ned_camera is not None
    axis = quaternion_matrix(msgs[0].q_ned_camera) @ [0.0, 0.0, 1.0]
    assert np.allclose(axis, gimbal.axis_ned, atol=1e-9)
    assert msgs[0].image.shape == (480, 640)
    found = {m.marker_id for m in MarkerDetector().detect(msgs[0].image)}
    assert found == {0, 1, 2}  # every landmark of the default world, at its start


def test_camera_off_and_occlusion_faults() -> None:
    sent, _ = run_node("default.yaml", 1.0, [{"kind": "camera_off", "at_s": 0.0,
                                               "duration_s": 0.5}])
    assert 14 <= len(sent) <= 16
    occl, _ = run_node("default.yaml", 0.1, [{"kind": "occlude", "landmark": "B", "at_s": 0.0,
                                              "duration_s": 5.0}])
    found = {m.marker_id for m in MarkerDetector().detect(decode_image(occl[0]).image)}
    assert found == {0, 2}


def test_camera_rotation_is_roll_free_along_the_axis() -> None:
    r = camera_rotation(math.radians(-30.0), math.radians(120.0))
    axis = r @ [0.0, 0.0, 1.0]
    assert np.allclose(axis, [math.cos(math.radians(30)) * math.cos(math.radians(120)),
                              math.cos(math.radians(30)) * math.sin(math.radians(120)),
                              math.sin(math.radians(30))])
    assert abs(float((r @ [1.0, 0.0, 0.0])[2])) < 1e-12  # image right stays level
    assert np.allclose(axis_rotation(axis), r)


def test_angular_velocity_of_a_yaw_turn() -> None:
    w = angular_velocity(camera_rotation(-0.5, 0.0), camera_rotation(-0.5, 0.01), 0.005)
    assert np.allclose(w, [0.0, 0.0, 2.0], atol=1e-9)


def test_marker_ids_default_to_landmark_order_and_a_bad_map_is_refused() -> None:
    world = load_world(WORLDS / "six.yaml")
    assert render_setup(world).marker_ids == {lid: n for n, lid in enumerate("ABCDEF")}
    bad = load_world(WORLDS / "default.yaml",
                     {"camera": {"render": {"marker_ids": {"A": 1, "B": 1, "C": 2}}}})
    with pytest.raises(ConfigError, match="marker_ids"):
        render_setup(bad)


def test_unknown_render_key_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"camera\.render\.widht"):
        load_world(WORLDS / "default.yaml", {"camera": {"render": {"widht": 320}}})


def test_camera_file_for_the_world_loads_in_homing_detect() -> None:
    world = load_world(WORLDS / "default.yaml")
    raw = camera_file_for(world, source="zenoh:homing/camera/image",
                          mavlink_url="udpin:127.0.0.1:14560", zenoh={"connect": []})
    setup = build_camera(raw, "generated", WORLDS)
    assert setup.marker_ids == {0: "A", 1: "B", 2: "C"}
    assert np.allclose(setup.calibration.camera_matrix, render_setup(world).camera.camera_matrix)
