"""Lockstep through pixels: render -> detect -> tracker -> homing law, simulated time, no sockets.

:func:`sim.lockstep.engine.run_episode` with its bearing camera replaced
(``EpisodeSpec.camera``) by :class:`PixelCamera`: at each camera instant the world is
rendered (:class:`sim.camera.render.MarkerRenderer`, motion blur from the vehicle's
velocity and the gimbal's turn rate since the last frame over the exposure), the image
goes through :class:`companion.detect.pipeline.BearingPipeline` with the renderer's
calibration, and the rays are rotated into NED with the gimbal's true attitude (the
engine's ideal gimbal: roll-free, along the axis the companion commands). The frame
reaches the tracker ``camera.latency_ms`` later, standing for render + detect time.

Besides the docs/interfaces.md metrics it counts, per frame, markers that left the image
(a landmark whose centre projects outside the picture or behind the camera: the pixel
counterpart of ``fov_violations``), detections against markers in the picture, and the
angle between each published bearing and the truth.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from companion.core.types import BearingFrame, Detection, FloatArray
from companion.detect.geometry import Calibration
from companion.detect.markers import MarkerDetector
from companion.detect.pipeline import BearingPipeline
from sim.camera.image_node import angular_velocity, axis_rotation, render_setup
from sim.camera.render import CameraPose, MarkerRenderer, project_points
from sim.lockstep.engine import EpisodeSpec, run_episode
from sim.lockstep.vehicle import VehicleState
from sim.lockstep.world import World


@dataclass
class PixelStats:
    """What the pixel camera measured over one episode."""

    frames: int = 0
    markers_in_image: int = 0
    markers_detected: int = 0
    frames_marker_outside: int = 0
    bearing_error_deg: list[float] = field(default_factory=list)
    render_s: float = 0.0
    detect_s: float = 0.0

    @property
    def detection_rate(self) -> float:
        return self.markers_detected / self.markers_in_image if self.markers_in_image else 0.0

    def summary(self) -> dict[str, Any]:
        err = np.asarray(self.bearing_error_deg) if self.bearing_error_deg else np.zeros(1)
        return {"frames": self.frames, "detection_rate": round(self.detection_rate, 4),
                "frames_marker_outside": self.frames_marker_outside,
                "bearing_err_p50_deg": round(float(np.percentile(err, 50)), 4),
                "bearing_err_p99_deg": round(float(np.percentile(err, 99)), 4),
                "render_ms": round(1000 * self.render_s / max(1, self.frames), 2),
                "detect_ms": round(1000 * self.detect_s / max(1, self.frames), 2)}


class PixelCamera:
    """The engine's capture (``EpisodeSpec.camera``): render, detect, rotate into NED."""

    def __init__(self, world: World, rng: np.random.Generator) -> None:
        setup = render_setup(world)
        cam = setup.camera
        self.renderer = MarkerRenderer(cam, setup.plates, setup.config.dictionary, rng,
                                       noise_grey=setup.config.noise_grey,
                                       background=setup.config.background)
        calib = Calibration("pinhole", cam.width_px, cam.height_px, cam.camera_matrix,
                            cam.dist_coeffs if cam.distorted else np.zeros(0), "renderer")
        ids = {mid: lid for lid, mid in setup.marker_ids.items()}
        self.pipeline = BearingPipeline(calib, ids, MarkerDetector(setup.config.dictionary))
        self.exposure_s = setup.config.exposure_ms / 1000.0
        self.row = {lid: n for n, lid in enumerate(world.landmark_ids)}
        self.centres = np.vstack([p.centre_ned for p in setup.plates])
        self.stats = PixelStats()
        self._prev: tuple[float, FloatArray] | None = None

    def __call__(self, t_s: float, state: VehicleState, axis_ned: FloatArray,
                 truth: FloatArray) -> BearingFrame:
        rot = axis_rotation(axis_ned)
        omega = (angular_velocity(self._prev[1], rot, t_s - self._prev[0])
                 if self._prev is not None else np.zeros(3))
        self._prev = (t_s, rot)
        stats, cam = self.stats, self.renderer.camera
        pose = CameraPose(state.position_m, rot, state.velocity_m_s, omega)
        t0 = time.perf_counter()
        image = self.renderer.render(pose, self.exposure_s)
        t1 = time.perf_counter()
        found = self.pipeline.process(image)
        stats.detect_s += time.perf_counter() - t1
        stats.render_s += t1 - t0
        stats.frames += 1
        pix, depth = project_points(self.centres, state.position_m, rot, cam)
        inside = (depth > 0) & (pix[:, 0] >= 0) & (pix[:, 0] <= cam.width_px - 1) & (
            pix[:, 1] >= 0) & (pix[:, 1] <= cam.height_px - 1)
        if not bool(inside.all()):
            stats.frames_marker_outside += 1
        stats.markers_in_image += int(inside.sum())
        dets = []
        for ray in found.rays:
            b = rot @ ray.ray_cam
            n = self.row[ray.landmark_id]
            if inside[n]:
                stats.markers_detected += 1
            stats.bearing_error_deg.append(
                math.degrees(math.acos(min(1.0, float(b @ truth[n])))))
            dets.append(Detection(landmark_id=ray.landmark_id, bearing_ned=b,
                                  sigma_rad=ray.sigma_rad))
        return BearingFrame(stamp_s=t_s, detections=tuple(dets))


@dataclass
class PixelResult:
    metrics: dict[str, Any]
    pixels: PixelStats
    sim_time_s: float


def run_pixel_episode(spec: EpisodeSpec) -> PixelResult:
    """Fly one lockstep episode through rendered pixels (see the module docstring)."""
    cams: list[PixelCamera] = []

    def factory(world: World, rng: np.random.Generator) -> PixelCamera:
        cams.append(PixelCamera(world, rng))
        return cams[-1]

    result = run_episode(replace(spec, camera=factory))
    return PixelResult(metrics=result.metrics, pixels=cams[0].stats, sim_time_s=result.sim_time_s)
