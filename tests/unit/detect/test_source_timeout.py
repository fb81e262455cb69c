"""A camera that never opens ends `homing detect` (issue 20: `--source /dev/video9` retried
unseen and exited 0); one that opened once and dropped out is reopened for as long as it
takes (a loose cable in flight must not end the detector)."""

from __future__ import annotations

import pytest

from companion.detect.sources import SourceError, SourceNeverOpened
from tests.unit.detect.test_sources import FakeCapture, FakeClock, source


def _read_until_raise(src, clock: FakeClock, seconds: float) -> list[Exception]:  # type: ignore[no-untyped-def]
    raised: list[Exception] = []
    end = clock.mono + seconds
    while clock.mono < end:
        try:
            src.read(0.1)
        except SourceError as exc:
            raised.append(exc)
        clock.sleep(0.1)
    return raised


def test_a_camera_that_never_opens_gives_up_after_the_timeout() -> None:
    clock = FakeClock()
    src = source("/dev/video9", [FakeCapture([], opened=False) for _ in range(20)], clock,
                 reopen_s=2.0, open_timeout_s=5.0)
    start = clock.mono
    with pytest.raises(SourceNeverOpened, match=r"/dev/video9: .*gave up after 5 s"):
        _read_until_raise(src, clock, 30.0)
    assert 5.0 <= clock.mono - start <= 7.0  # the first retry at or after the timeout
    assert len(src.calls) == 4  # t = 0, 2, 4, 6 s: bounded retries


def test_without_a_timeout_it_retries_for_ever() -> None:
    clock = FakeClock()
    src = source("/dev/video9", [FakeCapture([], opened=False) for _ in range(40)], clock,
                 reopen_s=2.0)
    raised = _read_until_raise(src, clock, 60.0)
    assert len(raised) >= 29 and all(e.reason == "open" for e in raised)  # type: ignore[attr-defined]


def test_a_camera_that_opened_once_is_reopened_past_the_timeout() -> None:
    clock = FakeClock()
    caps = [FakeCapture([(True, 0.0)])] + [FakeCapture([], opened=False) for _ in range(20)]
    src = source("/dev/video0", caps, clock, reopen_s=2.0, open_timeout_s=1.0)
    assert src.read(0.1) is not None
    raised = _read_until_raise(src, clock, 20.0)  # read fails, then opens fail: no give-up
    assert raised[0].reason == "read"  # type: ignore[attr-defined]
    assert len(raised) > 5 and all(isinstance(e, SourceError) for e in raised)
