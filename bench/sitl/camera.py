"""Virtual landmarks: bearings from the SITL's truth, through the project's camera, on Zenoh.

At ``--rate-hz`` from the truth (extrapolated with the true velocity to the capture instant),
through :class:`sim.camera.bearing_camera.Camera` (cone, ``--noise-deg``, ``--dropout``, seeded
by ``--seed``; its parameters from the world's ``camera`` section by
:func:`sim.camera.node.camera_params`), stamped with the capture time and published
``--latency-ms`` later exactly as docs/interfaces.md says (the codec's ``encode_bearings``, frame
``ned``). SITL has no gimbal, so the camera is an ideal one aimed at the mean TRUE bearing
(the companion's gimbal commands are refused with MAV_RESULT_FAILED and change nothing).

Not :class:`sim.camera.node.CameraNode`: that node is stepped by the simulator with a truth at
every physics step, while here the truth comes at 25-50 Hz from another process and may
stop; a frame is due on the wall clock, and a truth older than 0.5 s gives none.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bench.sitl.truth import TruthStore
from companion.core.control import gimbal_axis
from companion.core.measurement import in_cone
from companion.protocol.bearing_codec import encode_bearings
from sim.camera.bearing_camera import Camera
from sim.camera.node import camera_params
from sim.lockstep.metrics import fov_margin_deg
from sim.lockstep.world import World

log = logging.getLogger("sitl_flight")


def world_camera(world: World, seed: int) -> Camera:
    """The world's camera over its landmarks, its randomness seeded by ``seed``."""
    return Camera(camera_params(world), world.landmark_ids, world.landmarks_m,
                  np.random.default_rng(seed))


@dataclass
class FrameRecord:
    """One captured frame: capture time (UNIX s), true FOV margin, cone violation, detections."""

    t_s: float
    fov_margin_deg: float
    violation: bool
    detected: int


class CameraFeed:
    """Bearings from the truth at ``rate_hz`` through the project's camera model, on Zenoh.

    The camera is ideal and aimed at the mean true bearing (SITL has no gimbal); the
    truth is extrapolated with its velocity to the capture instant (samples come at
    25-50 Hz); frames are stamped with the capture time and put ``latency_s`` later.
    A truth older than 0.5 s gives no frame (the companion then holds on its bearing
    time-out, as it would with a dead camera).
    """

    def __init__(self, camera: Camera, truth: TruthStore, put: Callable[[bytes], None],
                 latency_s: float) -> None:
        self.camera = camera
        self.truth = truth
        self.put = put
        self.period_s = 1.0 / camera.params.rate_hz
        self.latency_s = latency_s
        self.frames: list[FrameRecord] = []
        self.stale = 0
        self.published = 0
        self.errors = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="camera", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        pending: deque[tuple[float, bytes]] = deque()
        next_t = time.time()
        fov = self.camera.params.fov_rad
        while not self._stop.is_set():
            now = time.time()
            if now >= next_t:
                next_t = max(next_t + self.period_s, now)
                truth = self.truth.latest()
                if truth is None or now - truth.t_s > 0.5:
                    self.stale += 1
                else:
                    pos = truth.position_m + truth.velocity_m_s * min(now - truth.t_s, 0.1)
                    true_b = self.camera.truth(pos)
                    axis = gimbal_axis(true_b)
                    if axis is not None:
                        frame = self.camera.capture(now, pos, axis, truth=true_b)
                        pending.append((now + self.latency_s, encode_bearings(frame)))
                        rec = FrameRecord(now, fov_margin_deg(true_b, fov),
                                          not bool(in_cone(true_b, axis, fov).all()),
                                          len(frame.detections))
                        with self._lock:
                            self.frames.append(rec)
            while pending and pending[0][0] <= time.time():
                payload = pending.popleft()[1]
                try:
                    self.put(payload)
                    self.published += 1
                except Exception as exc:  # a Zenoh hiccup costs one frame, not the run
                    self.errors += 1
                    if self.errors == 1:
                        log.warning("bearings put failed: %s", exc)
            wake = min([next_t] + [p[0] for p in list(pending)[:1]])
            time.sleep(min(0.005, max(0.0, wake - time.time())))

    def frame_records(self) -> list[FrameRecord]:
        """Every frame captured so far."""
        with self._lock:
            return list(self.frames)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
