"""Camera simulator node: a ``homing sim`` plugin publishing camera frames over Zenoh.

Called with the :class:`sim.lockstep.truth.SimTruth` of every physics step, it captures
with :class:`sim.camera.bearing_camera.Camera` (cone, noise, dropouts, false detections as the
world's ``camera`` section says) at ``camera.rate_hz`` of simulated time, from
the true position along the gimbal's optical axis. Each frame carries its
capture stamp (``truth.stamp_s``, UNIX s) and is published on the mission's
``zenoh.bearings_key`` ``camera.latency_ms`` later in simulated time: payloads
wait in a small queue and go out on the first physics step at or after their
due time, so the delivery delay is quantised to the physics step (5 ms at 200
Hz) and the caller never blocks.

The Zenoh session listens / connects on the world's ``zenoh`` endpoints
(default listen ``tcp/127.0.0.1:7447``), multicast scouting off, with the world's
``zenoh.tls`` / ``zenoh.auth`` when given (docs/security.md).

World faults handled here (``faults`` in the world file, times in simulated s):
``camera_off`` (no frame captured during the window), ``occlude``
(``landmark`` never detected during the window) and ``zenoh_restart`` (the node's Zenoh
session closed at ``at_s`` and a new one opened on the same endpoints ``duration_s`` later,
as when the camera pipeline restarts; frames captured meanwhile are dropped: there is no
session to publish them).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from types import TracebackType

import numpy as np

from companion.config import ZenohConfig
from companion.core.types import FloatArray
from companion.errors import ConfigError
from companion.io.zenoh_bus import ZenohBus
from companion.protocol.bearing_codec import FrameKind, encode_bearings, quaternion_from_matrix
from sim.camera.bearing_camera import Camera, CameraParams
from sim.lockstep.truth import SimTruth
from sim.lockstep.world import World

MAX_PENDING = 256
"""Frames in flight at most (latency x rate); older ones are dropped if exceeded."""


def camera_params(world: World) -> CameraParams:
    """The world's ``camera`` section in radians and seconds."""
    cfg = world.camera
    return CameraParams(
        fov_rad=math.radians(cfg.fov_deg),
        rate_hz=cfg.rate_hz,
        noise_rad=math.radians(cfg.noise_deg),
        dropout=cfg.dropout,
        latency_s=cfg.latency_ms / 1000.0,
        false_rate=cfg.false_rate,
    )


def q_ned_camera(axis_ned: FloatArray) -> FloatArray:
    """[w, x, y, z] of a roll-free camera looking along ``axis_ned`` (unit, NED).

    Optical frame: z forward (the axis), x right (horizontal), y down in the image.
    Looking straight down, "right" is taken as east.
    """
    f = np.asarray(axis_ned, dtype=np.float64)
    f = f / np.linalg.norm(f)
    right = np.cross([0.0, 0.0, 1.0], f)
    n = float(np.linalg.norm(right))
    right = right / n if n > 1e-9 else np.array([0.0, 1.0, 0.0])
    down = np.cross(f, right)
    return quaternion_from_matrix(np.column_stack([right, down, f]))


class CameraNode:
    """The camera simulator as a ``homing sim`` plugin (see module docstring).

    Parameters
    ----------
    world
        Truth (landmarks), ``camera`` section, ``faults``, ``zenoh`` endpoints and
        the mission's ``zenoh.bearings_key``.
    rng
        The seeded Generator all camera randomness comes from.
    publish
        Where payloads go; None: a Zenoh session on the world's endpoints (closed
        by :meth:`close`). Tests pass a list's ``append``.
    frame_kind
        ``ned`` (default) or ``camera`` (optical-frame bearings with ``q_ned_camera``
        of the roll-free gimbal attitude, exercising the companion's rotation).

    Raises
    ------
    ConfigError
        A planar world (bearings on Zenoh are 3-D), or a bad Zenoh endpoint.
    ConnectionError
        The Zenoh session could not open (e.g. the listen port is taken).
    """

    def __init__(
        self,
        world: World,
        rng: np.random.Generator,
        *,
        publish: Callable[[bytes], None] | None = None,
        frame_kind: FrameKind = "ned",
    ) -> None:
        if world.dim != 3:
            raise ConfigError(f"{world.source}: home: the camera node needs a 3-D world")
        self.camera = Camera(camera_params(world), world.landmark_ids, world.landmarks_m, rng)
        self.period_s = 1.0 / self.camera.params.rate_hz
        self.latency_s = self.camera.params.latency_s
        self.frame_kind: FrameKind = frame_kind
        self.faults = tuple(f for f in world.file.faults
                            if f.kind in ("camera_off", "occlude", "zenoh_restart"))
        self.bearings_key = world.mission.zenoh.bearings_key
        self.captured = 0
        """Frames captured so far."""
        self.published = 0
        """Payloads handed to the publisher so far."""
        self._pending: deque[tuple[float, bytes]] = deque(maxlen=MAX_PENDING)
        self._next_capture_s: float | None = None
        self._bus: ZenohBus | None = None
        self._config: ZenohConfig | None = None
        self.restarts = tuple(f for f in world.file.faults if f.kind == "zenoh_restart")
        self.sessions_opened = 0
        """Zenoh sessions this node opened (1, plus one per ``zenoh_restart``)."""
        self.dropped_closed = 0
        """Payloads dropped while the session was closed by a ``zenoh_restart``."""
        if publish is None:
            cfg = ZenohConfig(
                mode="peer",
                connect=list(world.file.zenoh.connect),
                listen=list(world.file.zenoh.listen),
                bearings_key=self.bearings_key,
                status_key=world.mission.zenoh.status_key,
                tls=world.file.zenoh.tls,
                auth=world.file.zenoh.auth,
            )
            self._config = cfg
            self._bus = ZenohBus(cfg, subscribe_bearings=False)
            self.sessions_opened = 1
            key = self.bearings_key

            def publish(payload: bytes) -> None:
                if self._bus is None:
                    self.dropped_closed += 1
                    return
                self._bus.put(key, payload)

        self._publish = publish

    def _active(self, kind: str, t_s: float) -> list[str | None]:
        return [
            f.landmark for f in self.faults
            if f.kind == kind and f.at_s <= t_s < f.at_s + f.duration_s
        ]

    def __call__(self, truth: SimTruth) -> None:
        """One physics step: deliver the frames now due, capture if a frame is due."""
        t = truth.t_s
        self._restart(t)
        while self._pending and self._pending[0][0] <= t + 1e-9:
            self._publish(self._pending.popleft()[1])
            self.published += 1
        if self._next_capture_s is None:
            self._next_capture_s = t
        if t + 1e-9 < self._next_capture_s:
            return
        self._next_capture_s += self.period_s
        if self._next_capture_s <= t:  # the caller stalled: resynchronise, no burst
            self._next_capture_s = t + self.period_s
        if self._active("camera_off", t):
            return
        occluded = [lid for lid in self._active("occlude", t) if lid is not None]
        frame = self.camera.capture(truth.stamp_s, truth.position_m, truth.camera_axis_ned,
                                    occluded)
        self.captured += 1
        q = q_ned_camera(truth.camera_axis_ned) if self.frame_kind == "camera" else None
        payload = encode_bearings(frame, self.frame_kind, q)
        if self.latency_s <= 0.0:
            self._publish(payload)
            self.published += 1
        else:
            self._pending.append((t + self.latency_s, payload))

    def _restart(self, t_s: float) -> None:
        """``zenoh_restart``: the session closed during the window, a new one after it."""
        if self._config is None or not self.restarts:
            return
        down = bool(self._active("zenoh_restart", t_s))
        if down and self._bus is not None:
            self._bus.close()
            self._bus = None
        elif not down and self._bus is None:
            self._bus = ZenohBus(self._config, subscribe_bearings=False)
            self.sessions_opened += 1

    def close(self) -> None:
        """Drop frames in flight and close the Zenoh session if this node opened it."""
        self._pending.clear()
        if self._bus is not None:
            self._bus.close()
            self._bus = None

    def __enter__(self) -> CameraNode:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
