"""Lockstep through pixels: render -> detect -> tracker -> homing law, simulated time, no sockets.

The loop of :func:`sim.lockstep.engine.run_episode` with its bearing camera replaced by
the rendering camera and ``homing detect``'s own pipeline: at each camera instant the
world is rendered (:class:`sim.camera.render.MarkerRenderer`, motion blur from the
vehicle's velocity and the gimbal's turn rate over the exposure), the image goes through
:class:`companion.detect.pipeline.BearingPipeline` with the renderer's calibration, and
the rays are rotated into NED with the gimbal's true attitude (the ideal gimbal of the
lockstep engine: roll-free, along the axis the companion commands). The bearing frame
reaches the tracker ``camera.latency_ms`` later, standing for render + detect time.

Besides the CONTRACT section 8 metrics it counts, per frame, markers that left the image
(a landmark whose centre projects outside the picture or behind the camera: the pixel
counterpart of ``fov_violations``), detections against markers in the picture, and the
angle between each published bearing and the truth.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from companion.config import homing_params
from companion.core.control import gimbal_axis
from companion.core.homing import ArrivalMonitor
from companion.core.measurement import in_cone
from companion.core.types import BearingFrame, Detection
from companion.detect.geometry import Calibration
from companion.detect.markers import MarkerDetector
from companion.detect.pipeline import BearingPipeline
from sim.camera.image_node import angular_velocity, axis_rotation, render_setup
from sim.camera.render import CameraPose, MarkerRenderer, project_points
from sim.lockstep.engine import (
    DECLARATION_GRACE_S,
    FALSE_DECLARATION_GIVE_UP_S,
    PHYSICS_SUBSTEPS,
    STILL_SPEED_M_S,
    EpisodeSpec,
    make_bearing_source,
)
from sim.lockstep.laws import resolve_law
from sim.lockstep.metrics import EpisodeRecorder, fov_margin_deg
from sim.lockstep.vehicle import (
    VehicleParams,
    VehicleState,
    gust_step,
    reported_velocity,
    step,
    velocity_hold_accel,
)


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


@dataclass
class PixelResult:
    metrics: dict[str, Any]
    pixels: PixelStats
    sim_time_s: float


def run_pixel_episode(spec: EpisodeSpec) -> PixelResult:
    """Fly one lockstep episode through rendered pixels (see the module docstring)."""
    world = spec.world
    mission = world.mission
    rng = np.random.default_rng(spec.seed)
    setup = render_setup(world)
    cam = setup.camera
    renderer = MarkerRenderer(cam, setup.plates, setup.config.dictionary, rng,
                              noise_grey=setup.config.noise_grey,
                              background=setup.config.background)
    calib = Calibration("pinhole", cam.width_px, cam.height_px, cam.camera_matrix,
                        cam.dist_coeffs if cam.distorted else np.zeros(0), "renderer")
    ids = {mid: lid for lid, mid in setup.marker_ids.items()}
    pipeline = BearingPipeline(calib, ids, MarkerDetector(setup.config.dictionary))
    exposure_s = setup.config.exposure_ms / 1000.0
    veh = world.vehicle
    vparams = VehicleParams(accel_tau_s=veh.accel_tau_s, max_accel_m_s2=veh.max_accel,
                            drag_per_s=veh.drag,
                            velocity_noise_m_s=veh.velocity_noise if spec.velocity_noise_m_s
                            is None else spec.velocity_noise_m_s, ground=True)
    params = homing_params(mission)
    law = resolve_law(spec.law)(params)
    source = make_bearing_source(spec)
    monitor = ArrivalMonitor(params.arrival, mission.arrival.smoothing)
    rec = EpisodeRecorder(world.home_m, world.file.arrival_radius_m, keep_trace=spec.keep_trace)
    stats = PixelStats()
    start = world.start_m if spec.start_m is None else np.asarray(spec.start_m, float)
    v0 = world.start_velocity_m_s if spec.start_velocity_m_s is None else spec.start_velocity_m_s
    state = VehicleState.at_rest(start, v0)
    lms = world.landmarks_m
    axis = gimbal_axis((lms - start) / np.linalg.norm(lms - start, axis=1, keepdims=True))
    axis = axis if axis is not None else np.array([0.0, 0.0, 1.0])
    fov = math.radians(world.camera.fov_deg)
    wind = world.wind_m_s
    gust = np.zeros(3)
    dt_ctrl = 1.0 / mission.control.rate_hz
    dt_phys = dt_ctrl / PHYSICS_SUBSTEPS
    dt_cam = 1.0 / world.camera.rate_hz
    latency_s = world.camera.latency_ms / 1000.0
    max_time = world.file.max_time_s if spec.max_time_s is None else spec.max_time_s
    pending: deque[tuple[float, BearingFrame]] = deque()
    next_capture = 0.0
    prev_rot: tuple[float, np.ndarray] | None = None
    declared = False
    still_since: float | None = None
    t = 0.0
    n_tick = 0
    while t <= max_time:
        while pending and pending[0][0] <= t + 1e-9:
            source.update(pending.popleft()[1])
        tracked = source.estimate(t)
        vel_report = reported_velocity(state, vparams, rng)
        hs = law.step(tracked, vel_report)
        speed_report = math.sqrt(float(vel_report @ vel_report))
        if not declared and monitor.update(t, hs, speed_report):
            declared = True
            rec.declare(t, state.position_m)
        if hs.gimbal_axis_ned is not None:
            axis = hs.gimbal_axis_ned
        cmd = None if declared or hs.accel_ned_m_s2 is None else hs.accel_ned_m_s2
        rec.sample(t, state.position_m, state.velocity_m_s, cmd)
        if rec.arrived and (declared or t - (rec.arrival_time_s or t) > DECLARATION_GRACE_S):
            break
        if declared and not rec.arrived:
            speed = math.sqrt(float(state.velocity_m_s @ state.velocity_m_s))
            still_since = (still_since if still_since is not None else t) \
                if speed < STILL_SPEED_M_S else None
            if still_since is not None and t - still_since > FALSE_DECLARATION_GIVE_UP_S:
                break
        for _ in range(PHYSICS_SUBSTEPS):
            accel = cmd if cmd is not None else velocity_hold_accel(state.velocity_m_s,
                                                                    vparams.max_accel_m_s2)
            gust = gust_step(gust, veh.gust, dt_phys, rng)
            state = step(state, accel, dt_phys, vparams, wind + gust)
            n_tick += 1
            t = n_tick * dt_phys
            rot = axis_rotation(axis)
            omega = angular_velocity(prev_rot[1], rot, t - prev_rot[0]) if prev_rot else np.zeros(3)
            prev_rot = (t, rot)
            if t + 1e-9 < next_capture:
                continue
            next_capture += dt_cam
            truth = (lms - state.position_m)
            truth /= np.linalg.norm(truth, axis=1, keepdims=True)
            rec.frame(t, fov_margin_deg(truth, fov), not bool(in_cone(truth, axis, fov).all()))
            frame = _capture(t, state, rot, omega, exposure_s, renderer, pipeline, truth,
                             world.landmark_ids, setup.marker_ids, stats)
            pending.append((t + latency_s, frame))
    return PixelResult(metrics=rec.finish(), pixels=stats, sim_time_s=t)


def _capture(t: float, state: VehicleState, rot: np.ndarray, omega: np.ndarray,
             exposure_s: float, renderer: MarkerRenderer, pipeline: BearingPipeline,
             truth: np.ndarray, landmark_ids: tuple[str, ...], marker_ids: dict[str, int],
             stats: PixelStats) -> BearingFrame:
    cam = renderer.camera
    pose = CameraPose(state.position_m, rot, state.velocity_m_s, omega)
    t0 = time.perf_counter()
    image = renderer.render(pose, exposure_s)
    t1 = time.perf_counter()
    found = pipeline.process(image)
    stats.detect_s += time.perf_counter() - t1
    stats.render_s += t1 - t0
    stats.frames += 1
    centres = np.vstack([p.centre_ned for p in renderer.plates])
    pix, depth = project_points(centres, state.position_m, rot, cam)
    inside = (depth > 0) & (pix[:, 0] >= 0) & (pix[:, 0] <= cam.width_px - 1) & (
        pix[:, 1] >= 0) & (pix[:, 1] <= cam.height_px - 1)
    if not bool(inside.all()):
        stats.frames_marker_outside += 1
    stats.markers_in_image += int(inside.sum())
    row = {lid: n for n, lid in enumerate(landmark_ids)}
    dets = []
    for ray in found.rays:
        b = rot @ ray.ray_cam
        n = row[ray.landmark_id]
        if inside[n]:
            stats.markers_detected += 1
        stats.bearing_error_deg.append(math.degrees(math.acos(min(1.0, float(b @ truth[n])))))
        dets.append(Detection(landmark_id=ray.landmark_id, bearing_ned=b, sigma_rad=ray.sigma_rad))
    del marker_ids
    return BearingFrame(stamp_s=t, detections=tuple(dets))
