"""Frame sources with fake captures and clocks: stamps, pacing, failures, reopening."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from companion.detect.image_codec import decode_image, encode_image
from companion.detect.sources import SourceError, VideoSource, ZenohImageSource, classify, v4l2_stamp
from companion.io.zenoh_bus import Received


class FakeClock:
    def __init__(self) -> None:
        self.unix = 1_765_540_000.0
        self.mono = 500.0
        self.slept: list[float] = []

    def sleep(self, s: float) -> None:
        self.slept.append(s)
        self.unix += s
        self.mono += s


class FakeCapture:
    def __init__(self, frames: list[tuple[bool, float]], opened: bool = True) -> None:
        self.frames = list(frames)
        self.opened = opened
        self.pos_ms = 0.0
        self.released = False

    def isOpened(self) -> bool:
        return self.opened

    def read(self) -> tuple[bool, Any]:
        if not self.frames:
            return False, None
        ok, pos = self.frames.pop(0)
        self.pos_ms = pos
        return ok, np.zeros((4, 4, 3), np.uint8) if ok else None

    def get(self, prop: int) -> float:
        assert prop == cv2.CAP_PROP_POS_MSEC
        return self.pos_ms

    def release(self) -> None:
        self.released = True


def source(url: str, caps: list[FakeCapture], clock: FakeClock, **kw: Any) -> VideoSource:
    calls: list[tuple[Any, ...]] = []

    def opener(*args: Any) -> FakeCapture:
        calls.append(args)
        return caps.pop(0)

    src = VideoSource(url, clock=lambda: clock.unix, monotonic=lambda: clock.mono,
                      sleep=clock.sleep, opener=opener, **kw)
    src.calls = calls  # type: ignore[attr-defined]
    return src


@pytest.mark.parametrize(("url", "kind"), [
    ("0", "device"), ("/dev/video2", "device"), ("rtsp://10.0.0.5/live", "stream"),
    ("v4l2src ! videoconvert ! appsink", "gstreamer"), ("clip.mp4", "file"),
    ("zenoh:homing/camera/image", "zenoh")])
def test_classify(url: str, kind: str) -> None:
    assert classify(url) == kind


def test_v4l2_stamp_moves_monotonic_to_unix_and_refuses_other_clocks() -> None:
    assert v4l2_stamp(499_990.0, 1000.0, 500.0) == pytest.approx(999.99)
    assert v4l2_stamp(0.0, 1000.0, 500.0) is None
    assert v4l2_stamp(33.3, 1000.0, 500.0) is None  # media time, not CLOCK_MONOTONIC
    assert v4l2_stamp(math.nan, 1000.0, 500.0) is None


def test_file_frames_are_stamped_and_paced_by_media_time(tmp_path: Path) -> None:
    clip = tmp_path / "clip.avi"
    clip.write_bytes(b"x")
    clock = FakeClock()
    cap = FakeCapture([(True, 0.0), (True, 33.3), (True, 66.7)])
    src = source(str(clip), [cap], clock)
    start = clock.unix
    stamps = [src.read(0.1).stamp_s for _ in range(3)]  # type: ignore[union-attr]
    assert stamps == pytest.approx([start, start + 0.0333, start + 0.0667])
    assert sum(clock.slept) == pytest.approx(0.0667)
    assert src.read(0.1) is None and src.ended


def test_file_without_realtime_is_not_paced(tmp_path: Path) -> None:
    clip = tmp_path / "clip.avi"
    clip.write_bytes(b"x")
    clock = FakeClock()
    src = source(str(clip), [FakeCapture([(True, 0.0), (True, 500.0)])], clock, realtime=False)
    src.read(0.1)
    src.read(0.1)
    assert clock.slept == []


def test_camera_that_does_not_open_is_retried_after_reopen_s() -> None:
    clock = FakeClock()
    caps = [FakeCapture([], opened=False), FakeCapture([(True, 499_999.0)])]
    src = source("/dev/video0", caps, clock, reopen_s=2.0)
    with pytest.raises(SourceError) as err:
        src.read(0.1)
    assert err.value.reason == "open" and "retrying" in str(err.value)
    assert src.read(0.1) is None  # too early to retry: waits a little, no new open
    assert len(src.calls) == 1  # type: ignore[attr-defined]
    clock.sleep(2.0)
    got = src.read(0.1)
    assert got is not None and src.calls[-1] == ("/dev/video0", cv2.CAP_V4L2)  # type: ignore[attr-defined]
    # the driver stamp (CLOCK_MONOTONIC ms) is used: 0.001 s before the read
    assert got.stamp_s == pytest.approx(clock.unix - (clock.mono - 499.999))


def test_live_camera_that_stops_raises_read_and_reopens() -> None:
    clock = FakeClock()
    first = FakeCapture([(True, 0.0), (False, 0.0)])
    src = source("rtsp://127.0.0.1/x", [first, FakeCapture([(True, 0.0)])], clock,
                 latency_s=0.05, reopen_s=0.0)
    got = src.read(0.1)
    assert got is not None and got.stamp_s == pytest.approx(clock.unix - 0.05)
    with pytest.raises(SourceError) as err:
        src.read(0.1)
    assert err.value.reason == "read" and first.released
    assert src.read(0.1) is not None


def test_missing_video_file_is_an_open_error(tmp_path: Path) -> None:
    src = VideoSource(str(tmp_path / "none.mp4"))
    with pytest.raises(SourceError, match="no such video file"):
        src.read(0.1)


class FakeSub:
    def __init__(self, items: list[Any]) -> None:
        self.items = items
        self.rejected = 2

    def wait_newer(self, after: int, timeout_s: float) -> Any:
        return self.items.pop(0) if self.items else None


def test_zenoh_source_counts_frames_the_sender_numbered_but_we_never_got() -> None:
    msgs = [Received(decode_image(encode_image(np.zeros((4, 4), np.uint8), 1.0 + n, seq=s)),
                     0.0, n + 1) for n, s in enumerate([1, 2, 5])]
    sub = FakeSub(msgs)
    src = ZenohImageSource("zenoh:cam", lambda key, dec: sub)
    assert src.key == "cam"
    assert [src.read(0.1).seq for _ in range(3)] == [1, 2, 5]  # type: ignore[union-attr]
    assert src.skipped == 2 and src.rejected == 2
    assert src.read(0.1) is None
