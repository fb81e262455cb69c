"""``homing detect CAMERA.yaml``: frames in, docs/interfaces.md bearings out, on Zenoh.

Per frame: read (:mod:`companion.detect.sources`), detect and measure
(:class:`~companion.detect.pipeline.BearingPipeline`), take the camera attitude at the
capture stamp (:class:`~companion.detect.attitude.AttitudeEstimator`, fed by the MAVLink
thread), and publish ``{"stamp": capture, "frame": "camera", "q_ned_camera": ...,
"detections": [{"id", "bearing", "sigma_deg"}]}`` on ``zenoh.bearings_key`` (``frame:
ned`` with ``publish_frame: ned``). A frame with no marker is published with no
detections: the companion learns the camera is alive and sees nothing.

Bad input is one line, counted, and never fatal: a camera that does not open
(retried), a frame that does not decode, a frame of another size than the
calibration's, no attitude for the capture time (nothing published for that frame),
a marker id not in the map, a landmark seen twice, a degenerate quadrilateral (that
marker dropped, the frame's others kept). The first line of each reason is printed at
once, then at most one summary line per reason every 5 s.

Status on ``zenoh.status_key`` (default ``homing/detect/status``) at ``status_hz``::

    {"stamp": ..., "frames": 812, "published": 809, "fps": 30.0,
     "detections": {"A": 806, "B": 809}, "rejected": {"unknown_id": 3, "size": 0, ...},
     "latency_ms": {"p50": 4.1, "p99": 7.9, "max": 9.3}, "attitude": "gimbal",
     "frames_skipped": 0, "zenoh_refused": 0}

``latency_ms`` is capture stamp -> publish, over the last 200 frames.
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from companion.core.types import BearingFrame, Detection
from companion.detect.attitude import AttitudeEstimator
from companion.detect.camera_file import CameraSetup
from companion.detect.markers import MarkerDetector
from companion.detect.pipeline import BearingPipeline, FrameError
from companion.detect.sources import FrameSource, SourceError, VideoSource, ZenohImageSource
from companion.io import zenoh_refusals
from companion.protocol.bearing_codec import encode_bearings, quaternion_matrix

log = logging.getLogger("homing.detect")

LOG_INTERVAL_S = 5.0
LATENCY_WINDOW = 200


class BadInputLog:
    """Counts bad input by reason; one line at once per reason, then a summary per 5 s."""

    def __init__(self, clock: Callable[[], float] = time.monotonic,
                 interval_s: float = LOG_INTERVAL_S) -> None:
        self.counts: Counter[str] = Counter()
        self._clock = clock
        self._interval_s = interval_s
        self._next: dict[str, float] = {}
        self._logged: Counter[str] = Counter()

    def add(self, reason: str, message: str) -> None:
        self.counts[reason] += 1
        now = self._clock()
        if now >= self._next.get(reason, -math.inf):
            new = self.counts[reason] - self._logged[reason]
            extra = f" ({new} since the last line, {self.counts[reason]} in all)" if \
                self.counts[reason] > 1 else ""
            log.warning("%s: %s%s", reason, message, extra)
            self._logged[reason] = self.counts[reason]
            self._next[reason] = now + self._interval_s


@dataclass
class DetectStats:
    """What the node did (the status message and ``--json``)."""

    frames: int = 0
    published: int = 0
    detections: Counter[str] = field(default_factory=Counter)
    latency_s: deque[float] = field(default_factory=lambda: deque(maxlen=LATENCY_WINDOW))
    attitude: str = "none"
    started_s: float = field(default_factory=time.monotonic)

    def latency_ms(self) -> dict[str, float | None]:
        if not self.latency_s:
            return {"p50": None, "p99": None, "max": None}
        arr = np.asarray(self.latency_s) * 1000.0
        return {"p50": round(float(np.percentile(arr, 50)), 3),
                "p99": round(float(np.percentile(arr, 99)), 3),
                "max": round(float(arr.max()), 3)}


class DetectNode:
    """The loop of ``homing detect`` (see the module docstring).

    Parameters
    ----------
    setup
        The validated camera file.
    source
        Where frames come from.
    publish
        (key, payload) -> None; the Zenoh bus's ``put``.
    estimator, lock
        The attitude estimator and the lock its MAVLink feeder holds.
    clock
        UNIX s (latency, status stamps).
    """

    def __init__(self, setup: CameraSetup, source: FrameSource,
                 publish: Callable[[str, bytes], None], estimator: AttitudeEstimator,
                 lock: threading.Lock, clock: Callable[[], float] = time.time) -> None:
        cf = setup.file
        self.setup = setup
        self.source = source
        self.pipeline = BearingPipeline(setup.calibration, setup.marker_ids,
                                        MarkerDetector(cf.markers.dictionary, cf.markers.refine),
                                        cf.markers.min_corner_sigma_px)
        self.publish = publish
        self.estimator = estimator
        self.lock = lock
        self.clock = clock
        self.bad = BadInputLog()
        self.stats = DetectStats()
        self.attitude_sigma_rad = math.radians(cf.attitude.sigma_deg)
        self._status_period_s = 1.0 / cf.zenoh.status_hz
        self._next_status_s = 0.0
        self._decode_rejected = 0

    def step(self, timeout_s: float = 0.5) -> bool:
        """Read and handle one frame; False once the source has ended."""
        try:
            frame = self.source.read(timeout_s)
        except SourceError as exc:
            self.bad.add(exc.reason, str(exc))
            self._status()
            return True
        self._count_decode_failures()
        if frame is None:
            self._status()
            return not self.source.ended
        self.stats.frames += 1
        self.handle(frame.image, frame.stamp_s, frame.q_truth)
        self._status()
        return True

    def _count_decode_failures(self) -> None:
        rejected = int(getattr(self.source, "rejected", 0))
        for _ in range(rejected - self._decode_rejected):
            self.bad.add("decode", f"{self.source.url}: a frame did not decode; dropped")
        self._decode_rejected = rejected

    def handle(self, image: np.ndarray, stamp_s: float, q_truth: np.ndarray | None = None
               ) -> bytes | None:
        """One frame -> the published payload, or None when nothing could be published."""
        try:
            found = self.pipeline.process(image)
        except FrameError as exc:
            self.bad.add(exc.reason, str(exc))
            return None
        for reason, marker_id in found.rejected:
            what = {"unknown_id": "is not in markers.ids; ignored",
                    "duplicate": "seen twice in one frame; both dropped",
                    "degenerate": "has a degenerate outline; dropped"}[reason]
            self.bad.add(reason, f"marker {marker_id} {what}")
        with self.lock:
            att = self.estimator.q_ned_camera(stamp_s, q_truth)
        if att is None:
            self.bad.add("no_attitude", f"no camera attitude within "
                         f"{self.setup.attitude.max_age_s:g} s of the capture time; frame dropped")
            return None
        q, origin = att
        self.stats.attitude = origin
        r = quaternion_matrix(q)
        dets = tuple(
            Detection(landmark_id=ray.landmark_id, bearing_ned=r @ ray.ray_cam,
                      sigma_rad=math.hypot(ray.sigma_rad, self.attitude_sigma_rad))
            for ray in found.rays)
        payload = encode_bearings(BearingFrame(stamp_s=stamp_s, detections=dets),
                                  self.setup.file.publish_frame, q)
        self.publish(self.setup.file.zenoh.bearings_key, payload)
        self.stats.published += 1
        self.stats.latency_s.append(self.clock() - stamp_s)
        for d in dets:
            self.stats.detections[d.landmark_id] += 1
        return payload

    def status(self) -> dict[str, Any]:
        """The status message as a mapping."""
        s = self.stats
        elapsed = max(1e-9, time.monotonic() - s.started_s)
        return {"stamp": self.clock(), "frames": s.frames, "published": s.published,
                "fps": round(s.frames / elapsed, 2), "detections": dict(s.detections),
                "rejected": dict(self.bad.counts), "latency_ms": s.latency_ms(),
                "attitude": s.attitude,
                "frames_skipped": int(getattr(self.source, "skipped", 0)),
                "zenoh_refused": zenoh_refusals.refused()}

    def _status(self) -> None:
        now = time.monotonic()
        if now < self._next_status_s:
            return
        self._next_status_s = now + self._status_period_s
        self.publish(self.setup.file.zenoh.status_key, json.dumps(self.status()).encode())


def open_source(setup: CameraSetup, url: str, subscribe: Callable[..., Any],
                realtime: bool, open_timeout_s: float | None = None) -> FrameSource:
    """The frame source a URL names (``open_timeout_s``: VideoSource's)."""
    if url.startswith("zenoh:"):
        return ZenohImageSource(url, subscribe)
    return VideoSource(url, realtime=realtime, latency_s=setup.file.source_latency_ms / 1000.0,
                       open_timeout_s=open_timeout_s)


def attitude_signing_key(setup: CameraSetup) -> bytes | None:
    """The attitude link's signing key (camera file ``attitude.signing_key_file``), or None;
    ConfigError naming the file and the key when it cannot be read."""
    from companion.io.mavlink_link import load_signing_key  # noqa: PLC0415

    path = setup.file.attitude.signing_key_file
    return load_signing_key(path, "attitude.signing_key_file") if path else None


def run_detect(setup: CameraSetup, *, source_url: str | None = None, realtime: bool | None = None,
               stop: threading.Event | None = None, max_frames: int | None = None,
               duration_s: float | None = None,
               source_timeout_s: float | None = None) -> dict[str, Any]:
    """Run the node until ``stop``, the end of a video file, ``max_frames`` or ``duration_s``.

    Returns the final status mapping.

    Raises
    ------
    ConfigError
        A bad Zenoh or MAVLink endpoint.
    ConnectionError
        The Zenoh session could not open.
    SourceNeverOpened
        The camera did not open once within ``source_timeout_s``.
    """
    from companion.detect.mavlink_attitude import MavlinkAttitudeLink  # noqa: PLC0415
    from companion.io.zenoh_bus import ZenohBus  # noqa: PLC0415

    stop = stop if stop is not None else threading.Event()
    url = source_url if source_url is not None else setup.file.source
    lock = threading.Lock()
    estimator = AttitudeEstimator(setup.attitude)
    a = setup.file.attitude
    needs_link = a.mavlink_url is not None and a.source != "frame"
    key = attitude_signing_key(setup)  # a bad key file: one line before anything opens
    with ZenohBus(setup.zenoh, subscribe_bearings=False) as bus:
        link = MavlinkAttitudeLink(a.mavlink_url, estimator, lock, a.request_hz,
                                   signing_key=key) \
            if needs_link and a.mavlink_url is not None else None
        source = open_source(setup, url, bus.subscribe,
                             setup.file.realtime if realtime is None else realtime,
                             source_timeout_s)
        node = DetectNode(setup, source, bus.put, estimator, lock)
        log.info("reading %s; bearings on %s, status on %s; attitude from %s", url,
                 setup.file.zenoh.bearings_key, setup.file.zenoh.status_key, a.source)
        t_end = time.monotonic() + duration_s if duration_s is not None else math.inf
        try:
            while not stop.is_set() and time.monotonic() < t_end:
                if not node.step(0.2):
                    break
                if max_frames is not None and node.stats.frames >= max_frames:
                    break
        finally:
            source.close()
            if link is not None:
                link.close()
            final = node.status()
            bus.put(setup.file.zenoh.status_key, json.dumps(final).encode())
    return final
