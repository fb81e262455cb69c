"""Frame sources for ``homing detect``, named by URL (the camera file's ``source``).

- ``0``, ``/dev/video0``: VideoCapture with V4L2. Stamp: the driver's buffer time
  (CLOCK_MONOTONIC, moved to UNIX time) when it has one, else read time -
  ``source_latency_ms``.
- ``rtsp://...``, ``http://...``: VideoCapture (FFmpeg). Stamp: read time -
  ``source_latency_ms``.
- a GStreamer pipeline (``... ! appsink``): VideoCapture with GStreamer, which needs an
  OpenCV built with it (e.g. Debian's ``python3-opencv``; the PyPI wheel has none).
  Stamp: read time - ``source_latency_ms``.
- a file path: VideoCapture (FFmpeg). Stamp: the opening time plus the frame's media
  time; ``realtime`` paces reading to it.
- ``zenoh:KEY``: the image message (:mod:`companion.detect.image_codec`), its stamp.

A source's :meth:`read` returns a :class:`Frame`, None (nothing yet, or a file at its
end: then :attr:`ended` is set), or raises :class:`SourceError` with a short reason
(``open``: the camera does not open; ``read``: a live camera stopped delivering). A
camera that does not open is retried every ``reopen_s``; the caller logs, counts and
carries on. A source that has never opened for ``open_timeout_s`` raises
:class:`SourceNeverOpened` instead (``homing detect --source-timeout``): a camera that
is not there must end the command with an error, not retry unseen for ever; one that has
opened once and dropped out is reopened for as long as it takes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Protocol

import cv2
import numpy as np

from companion.core.types import FloatArray
from companion.detect.image_codec import ImageMessage, decode_image

SourceKind = Literal["device", "stream", "gstreamer", "file", "zenoh"]
REOPEN_S = 2.0
MONOTONIC_PLAUSIBLE_S = 10.0


@dataclass(frozen=True, slots=True)
class Frame:
    """One captured image: pixels, capture stamp (UNIX s), sequence, optional true attitude."""

    image: np.ndarray
    stamp_s: float
    seq: int
    q_truth: FloatArray | None = None


class SourceError(Exception):
    """The source failed; ``reason`` is ``open`` or ``read``."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


class SourceNeverOpened(Exception):  # noqa: N818 (a condition, like StopIteration)
    """The source did not open once within its ``open_timeout_s``."""


class FrameSource(Protocol):
    """What the detect loop needs from a source."""

    url: str
    ended: bool

    def read(self, timeout_s: float) -> Frame | None: ...

    def close(self) -> None: ...


def classify(url: str) -> SourceKind:
    """Which kind of source a URL names (see the module docstring)."""
    if url.startswith("zenoh:"):
        return "zenoh"
    if url.isdigit() or url.startswith("/dev/video"):
        return "device"
    if "!" in url:
        return "gstreamer"
    if "://" in url:
        return "stream"
    return "file"


def v4l2_stamp(pos_msec: float, now_unix_s: float, now_mono_s: float) -> float | None:
    """A V4L2 buffer time (ms of CLOCK_MONOTONIC, as OpenCV's CAP_PROP_POS_MSEC gives it) in
    UNIX seconds, or None if it does not look like the monotonic clock of this machine."""
    age = now_mono_s - pos_msec / 1000.0
    if not (math.isfinite(pos_msec) and pos_msec > 0.0 and -0.01 <= age <= MONOTONIC_PLAUSIBLE_S):
        return None
    return now_unix_s - age


class VideoSource:
    """A VideoCapture source: device, file, network stream or GStreamer pipeline.

    Parameters
    ----------
    url
        See the module docstring.
    realtime
        Files: deliver frames at their media time (False: as fast as they decode).
    latency_s
        Live sources without a driver timestamp: capture = read time - this.
    clock, monotonic, sleep
        Injected for tests.
    opener
        ``cv2.VideoCapture`` (tests pass a fake).
    """

    def __init__(self, url: str, *, realtime: bool = True, latency_s: float = 0.0,
                 clock: Callable[[], float] = time.time,
                 monotonic: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep,
                 opener: Callable[..., Any] | None = None,
                 reopen_s: float = REOPEN_S, open_timeout_s: float | None = None) -> None:
        self.url = url
        self.open_timeout_s = open_timeout_s
        self.opened_once = False
        self._first_try_s: float | None = None
        self.kind = classify(url)
        self.realtime = realtime
        self.latency_s = latency_s
        self.ended = False
        self._clock = clock
        self._mono = monotonic
        self._sleep = sleep
        self._opener = opener if opener is not None else cv2.VideoCapture
        self._reopen_s = reopen_s
        self._cap: Any = None
        self._next_open_s = -math.inf
        self._start_unix_s = 0.0
        self._start_mono_s = 0.0
        self._seq = 0

    def _open(self) -> None:
        try:
            self._try_open()
        except SourceError as exc:
            now = self._mono()
            if self._first_try_s is None:
                self._first_try_s = now
            limit = self.open_timeout_s
            if not self.opened_once and limit is not None and now - self._first_try_s >= limit:
                reason = str(exc).split("; retrying")[0]
                raise SourceNeverOpened(f"{reason}; gave up after {limit:g} s "
                                        "(--source-timeout)") from None
            raise

    def _try_open(self) -> None:
        now = self._mono()
        if self._first_try_s is None:
            self._first_try_s = now
        if now < self._next_open_s:
            self._sleep(min(0.1, self._next_open_s - now))
            return
        self._next_open_s = now + self._reopen_s
        if self.kind == "file" and not Path(self.url).is_file():
            raise SourceError("open", f"{self.url}: no such video file")
        if self.kind == "device":
            target: Any = int(self.url) if self.url.isdigit() else self.url
            cap = self._opener(target, cv2.CAP_V4L2)
        elif self.kind == "gstreamer":
            cap = self._opener(self.url, cv2.CAP_GSTREAMER)
        else:
            cap = self._opener(self.url)
        if not cap.isOpened():
            cap.release()
            hint = (" (this OpenCV has no GStreamer; see docs/detect.md)"
                    if self.kind == "gstreamer" else "")
            raise SourceError("open", f"{self.url}: camera or video does not open{hint}; "
                              f"retrying every {self._reopen_s:g} s")
        self._cap = cap
        self.opened_once = True
        self._start_unix_s = self._clock()
        self._start_mono_s = self._mono()

    def read(self, timeout_s: float) -> Frame | None:
        """The next frame (see the module docstring). ``timeout_s`` is not used: reads block."""
        if self.ended:
            return None
        if self._cap is None:
            self._open()
            if self._cap is None:
                return None
        ok, image = self._cap.read()
        read_unix, read_mono = self._clock(), self._mono()
        if not ok or image is None:
            if self.kind == "file":
                self.ended = True
                return None
            self._cap.release()
            self._cap = None
            raise SourceError("read", f"{self.url}: the camera stopped delivering frames; "
                              "reopening")
        pos_ms = float(self._cap.get(cv2.CAP_PROP_POS_MSEC))
        if self.kind == "file":
            media_s = max(0.0, pos_ms / 1000.0) if math.isfinite(pos_ms) else 0.0
            if self.realtime:
                wait = self._start_mono_s + media_s - self._mono()
                if wait > 0:
                    self._sleep(wait)
            stamp = self._start_unix_s + media_s
        else:
            driver = v4l2_stamp(pos_ms, read_unix, read_mono) if self.kind == "device" else None
            stamp = driver if driver is not None else read_unix - self.latency_s
        self._seq += 1
        return Frame(image=image, stamp_s=stamp, seq=self._seq)

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None


class _Subscriber(Protocol):
    rejected: int

    def wait_newer(self, after_seq: int, timeout_s: float) -> Any: ...


class ZenohImageSource:
    """Frames from the image key (the rendering simulator); newest wins.

    Parameters
    ----------
    url
        ``zenoh:KEY``.
    subscribe
        ``ZenohBus.subscribe`` (key, decoder) -> subscriber; injected so tests need no bus.
    """

    def __init__(self, url: str, subscribe: Callable[[str, Callable[[bytes], ImageMessage]],
                                                     Any]) -> None:
        self.url = url
        self.key = url.split(":", 1)[1]
        self.ended = False
        self._sub = subscribe(self.key, decode_image)
        self._seq = 0
        self._last_sender_seq: int | None = None
        self.skipped = 0
        """Frames the sender numbered that never reached us (ring overwrites, losses)."""

    @property
    def rejected(self) -> int:
        """Payloads that did not decode (counted by the subscriber)."""
        return int(self._sub.rejected)

    def read(self, timeout_s: float) -> Frame | None:
        got = self._sub.wait_newer(self._seq, timeout_s)
        if got is None:
            return None
        self._seq = got.seq
        msg: ImageMessage = got.value
        if self._last_sender_seq is not None and msg.seq > self._last_sender_seq + 1:
            self.skipped += msg.seq - self._last_sender_seq - 1
        self._last_sender_seq = msg.seq
        return Frame(image=msg.image, stamp_s=msg.stamp_s, seq=msg.seq, q_truth=msg.q_ned_camera)

    def close(self) -> None:
        """The subscriber closes with its bus."""
