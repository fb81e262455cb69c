"""The rendering camera as a ``homing sim`` plugin (``--camera render``): frames on Zenoh.

Called with the :class:`~sim.lockstep.truth.SimTruth` of every physics step, it renders
(:class:`sim.camera.render.MarkerRenderer`) at ``camera.rate_hz`` of simulated time
from the true position, with the attitude of the mock's gimbal (earth-frame pitch and
yaw, roll 0: the same quaternion GIMBAL_DEVICE_ATTITUDE_STATUS reports) and the
vehicle's velocity and the gimbal's angular rate over the exposure (motion blur), and
publishes an image message (:mod:`companion.detect.image_codec`: mono8 or JPEG, the
capture stamp at mid-exposure, the true ``q_ned_camera`` and position for tests) on
``camera.render.image_key``. The frame goes out as soon as it is rendered: its latency
is the real one (render, encode, transport), ``camera.latency_ms`` is not added.

World faults: ``camera_off`` (no frames) and ``occlude`` (that marker not drawn).

:func:`render_setup` builds the camera and the markers from a world;
:func:`camera_file_for` writes the matching ``homing detect`` camera file (the
calibration is the renderer's exact intrinsics).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Protocol

import cv2
import numpy as np

from companion.config import ZenohConfig
from companion.core.types import FloatArray
from companion.detect.geometry import q_ned_camera_from_gimbal
from companion.detect.image_codec import encode_image
from companion.detect.markers import DICTIONARIES
from companion.errors import ConfigError
from companion.protocol.bearing_codec import quaternion_from_matrix, quaternion_matrix
from companion.protocol.mavlink_events import pitch_yaw_to_quaternion
from sim.camera.render import CameraPose, MarkerPlate, MarkerRenderer, PinholeCamera
from sim.lockstep.truth import SimTruth
from sim.lockstep.world import RenderConfig, World


class _Gimbal(Protocol):
    pitch_rad: float
    yaw_rad: float


class _Autopilot(Protocol):
    gimbal: Any


@dataclass(frozen=True, slots=True)
class RenderSetup:
    """What a world's ``camera.render`` implies: the camera, the markers, their ids."""

    config: RenderConfig
    camera: PinholeCamera
    plates: tuple[MarkerPlate, ...]
    marker_ids: dict[str, int]


def render_config(world: World) -> RenderConfig:
    """The world's ``camera.render``, or the defaults when the world has none."""
    return world.camera.render if world.camera.render is not None else RenderConfig()


def render_setup(world: World) -> RenderSetup:
    """Camera and markers of a 3-D world (ConfigError names the key)."""
    if world.dim != 3:
        raise ConfigError(f"{world.source}: home: the rendering camera needs a 3-D world")
    cfg = render_config(world)
    if len(cfg.dist_coeffs) > 5:
        raise ConfigError(f"{world.source}: camera.render.dist_coeffs: at most 5 (k1 k2 p1 p2 k3)")
    if cfg.dictionary not in DICTIONARIES:
        raise ConfigError(f"{world.source}: camera.render.dictionary: {cfg.dictionary!r} unknown")
    ids = cfg.marker_ids if cfg.marker_ids is not None else {
        lid: n for n, lid in enumerate(world.landmark_ids)}
    missing = [lid for lid in world.landmark_ids if lid not in ids]
    if missing or len(set(ids.values())) != len(ids):
        raise ConfigError(f"{world.source}: camera.render.marker_ids: every landmark needs its "
                          f"own marker id (missing: {missing})")
    camera = PinholeCamera.from_fov(cfg.width, cfg.height, world.camera.fov_deg,
                                    cfg.dist_coeffs, cfg.focal_px)
    plates = []
    for lid, pos in zip(world.landmark_ids, world.landmarks_m, strict=True):
        if cfg.facing == "home":
            plates.append(MarkerPlate.facing(ids[lid], pos, cfg.marker_size_m, world.home_m))
        else:
            plates.append(MarkerPlate.facing_up(ids[lid], pos, cfg.marker_size_m))
    return RenderSetup(cfg, camera, tuple(plates), dict(ids))


def camera_rotation(pitch_rad: float, yaw_rad: float) -> FloatArray:
    """R_ned_cam of a roll-free gimbal at earth-frame pitch and yaw."""
    q = q_ned_camera_from_gimbal(np.asarray(pitch_yaw_to_quaternion(pitch_rad, yaw_rad)))
    return quaternion_matrix(q)


def axis_rotation(axis_ned: FloatArray) -> FloatArray:
    """R_ned_cam of a roll-free camera along ``axis_ned`` (pitch and yaw of the axis)."""
    a = np.asarray(axis_ned, dtype=np.float64)
    a = a / np.linalg.norm(a)
    pitch = math.asin(max(-1.0, min(1.0, -float(a[2]))))
    yaw = math.atan2(float(a[1]), float(a[0]))
    return camera_rotation(pitch, yaw)


def angular_velocity(r_prev: FloatArray, r_now: FloatArray, dt_s: float) -> FloatArray:
    """World-frame angular velocity taking ``r_prev`` to ``r_now`` in ``dt_s``."""
    if dt_s <= 0.0:
        return np.zeros(3)
    rvec, _ = cv2.Rodrigues(r_now @ r_prev.T)
    out: FloatArray = np.asarray(rvec, dtype=np.float64).ravel() / dt_s
    return out


class ImageCameraNode:
    """The rendering camera plugin (see the module docstring).

    Parameters
    ----------
    world
        Landmarks, ``camera`` (rate, fov, ``render``), faults, zenoh endpoints.
    rng
        Seeded Generator (image noise, ground texture).
    publish
        Where payloads go; None: a Zenoh session on the world's endpoints.
    """

    def __init__(self, world: World, rng: np.random.Generator, *,
                 publish: Callable[[bytes], None] | None = None) -> None:
        self.setup = render_setup(world)
        cfg = self.setup.config
        self.renderer = MarkerRenderer(self.setup.camera, self.setup.plates, cfg.dictionary, rng,
                                       noise_grey=cfg.noise_grey, background=cfg.background)
        self.exposure_s = cfg.exposure_ms / 1000.0
        self.period_s = 1.0 / world.camera.rate_hz
        self.faults = tuple(f for f in world.file.faults if f.kind in ("camera_off", "occlude"))
        self._index = {lid: n for n, lid in enumerate(world.landmark_ids)}
        self.key = cfg.image_key
        self.captured = 0
        self._seq = 0
        self._next_capture_s: float | None = None
        self._prev: tuple[float, FloatArray] | None = None
        self._gimbal: _Gimbal | None = None
        self._bus: Any = None
        if publish is None:
            from companion.io.zenoh_bus import ZenohBus  # noqa: PLC0415

            wz = world.file.zenoh
            self._bus = ZenohBus(ZenohConfig(mode="peer", connect=list(wz.connect),
                                             listen=list(wz.listen), tls=wz.tls, auth=wz.auth),
                                 subscribe_bearings=False)
            bus, key = self._bus, self.key

            def publish(payload: bytes) -> None:
                bus.put(key, payload)

        self._publish = publish

    def attach(self, autopilot: _Autopilot) -> None:
        """Follow this autopilot's gimbal (pitch, yaw); without it the camera axis is used."""
        self._gimbal = autopilot.gimbal

    def rotation(self, truth: SimTruth) -> FloatArray:
        """The camera attitude at this step."""
        if self._gimbal is not None:
            return camera_rotation(self._gimbal.pitch_rad, self._gimbal.yaw_rad)
        return axis_rotation(truth.camera_axis_ned)

    def _active(self, kind: str, t_s: float) -> list[str | None]:
        return [f.landmark for f in self.faults
                if f.kind == kind and f.at_s <= t_s < f.at_s + f.duration_s]

    def __call__(self, truth: SimTruth) -> None:
        """One physics step: render and publish if a frame is due."""
        t = truth.t_s
        r_now = self.rotation(truth)
        prev, self._prev = self._prev, (t, r_now)
        if self._next_capture_s is None:
            self._next_capture_s = t
        if t + 1e-9 < self._next_capture_s:
            return
        self._next_capture_s += self.period_s
        if self._next_capture_s <= t:
            self._next_capture_s = t + self.period_s
        if self._active("camera_off", t):
            return
        omega = angular_velocity(prev[1], r_now, t - prev[0]) if prev is not None else np.zeros(3)
        pose = CameraPose(truth.position_m, r_now, truth.velocity_m_s, omega)
        hidden = frozenset(self._index[lid] for lid in self._active("occlude", t)
                           if lid is not None and lid in self._index)
        image = self.renderer.render(pose, self.exposure_s, hidden)
        self._seq += 1
        cfg = self.setup.config
        payload = encode_image(image, truth.stamp_s, seq=self._seq, encoding=cfg.encoding,
                               jpeg_quality=cfg.jpeg_quality, q_ned_camera=quaternion_from_matrix(r_now),
                               position_m=truth.position_m)
        self._publish(payload)
        self.captured += 1

    def close(self) -> None:
        """Close the Zenoh session if this node opened it."""
        if self._bus is not None:
            self._bus.close()
            self._bus = None

    def __enter__(self) -> ImageCameraNode:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def camera_file_for(world: World, *, source: str, mavlink_url: str | None,
                    zenoh: dict[str, Any], attitude_source: str = "gimbal",
                    max_age_s: float = 0.2) -> dict[str, Any]:
    """The ``homing detect`` camera file matching a world's rendering camera (a mapping)."""
    setup = render_setup(world)
    cam = setup.camera
    cfg = setup.config
    dist = [float(c) for c in cam.dist_coeffs] if cam.distorted else []
    attitude: dict[str, Any] = {"source": attitude_source, "max_age_s": max_age_s}
    if mavlink_url is not None:
        attitude["mavlink_url"] = mavlink_url
    return {
        "source": source,
        "calibration": {"model": "pinhole", "width": cam.width_px, "height": cam.height_px,
                        "camera_matrix": [[float(x) for x in row] for row in cam.camera_matrix],
                        "dist_coeffs": dist},
        "markers": {"dictionary": cfg.dictionary, "size_m": cfg.marker_size_m,
                    "ids": {int(mid): lid for lid, mid in setup.marker_ids.items()}},
        "attitude": attitude,
        "publish_frame": "camera",
        "zenoh": zenoh,
    }
