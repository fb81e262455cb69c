"""The subscribers' hand-over from Zenoh's callback (companion.io.zenoh_bus.LatestSubscriber),
on a fake session that plays Zenoh's network thread. The bearings subscriber
(``decode_on_read``): the callback only keeps the newest payload and wakes the reader, the
reader decodes in its own thread, newest wins, garbage is counted, and closing wakes a waiter.
The default subscriber: a reader thread of its own decodes every payload it gets to (a
decoder that records what it sees sees them), never Zenoh's thread nor the caller's."""

from __future__ import annotations

import threading
from typing import Any

import numpy as np

from companion.core.types import BearingFrame, Detection
from companion.io.zenoh_bus import PENDING_ON_READ, LatestSubscriber
from companion.protocol.bearing_codec import decode_bearings, encode_bearings


class Payload:
    def __init__(self, data: bytes) -> None:
        self._data = data

    def to_bytes(self) -> bytes:
        return self._data


class Sample:
    def __init__(self, data: bytes) -> None:
        self.payload = Payload(data)


class FakeSub:
    def __init__(self, handler: Any) -> None:
        self.handler = handler

    def undeclare(self) -> None:
        self.handler.drop()


class FakeSession:
    """Keeps the handler ``declare_subscriber`` got; ``deliver`` is Zenoh's network thread."""

    def __init__(self) -> None:
        self.sub: FakeSub | None = None

    def declare_subscriber(self, key: str, handler: Any) -> FakeSub:
        self.sub = FakeSub(handler)
        return self.sub

    def deliver(self, data: bytes) -> None:
        assert self.sub is not None
        self.sub.handler.callback(Sample(data))


def frame(stamp: float) -> bytes:
    u = np.array([0.6, 0.0, 0.8])
    return encode_bearings(BearingFrame(stamp, (Detection("L0", u),)))


class CountingDecoder:
    def __init__(self) -> None:
        self.calls: list[tuple[float | None, int]] = []  # (stamp or None for garbage, thread)

    def __call__(self, payload: bytes) -> BearingFrame:
        try:
            value = decode_bearings(payload)
        except Exception:
            self.calls.append((None, threading.get_ident()))
            raise
        self.calls.append((value.stamp_s, threading.get_ident()))
        return value


def make() -> tuple[FakeSession, LatestSubscriber[BearingFrame], CountingDecoder]:
    session, decoder = FakeSession(), CountingDecoder()
    sub = LatestSubscriber(session, "k", decoder, clock=lambda: 123.0,  # type: ignore[arg-type]
                           decode_on_read=True)
    return session, sub, decoder


def test_callback_decodes_nothing_and_a_read_decodes_what_came_in_order() -> None:
    session, sub, decoder = make()
    t = threading.Thread(target=lambda: [session.deliver(frame(s)) for s in (1.0, 2.0, 3.0)])
    t.start()
    t.join()
    assert decoder.calls == []  # Zenoh's thread never ran the decoder
    got = sub.latest()
    assert got is not None and got.value.stamp_s == 3.0 and got.seq == 3
    assert got.received_s == 123.0
    assert [s for s, _ in decoder.calls] == [1.0, 2.0, 3.0]  # each one, in order ...
    assert {tid for _, tid in decoder.calls} == {threading.get_ident()}  # ... in the reader's
    assert sub.latest() is got and sub.received == 3  # nothing new: no second decode
    assert len(decoder.calls) == 3


def test_a_flood_between_reads_keeps_the_newest_few_only() -> None:
    session, sub, decoder = make()
    for s in range(1, 11):
        session.deliver(frame(float(s)))
    got = sub.latest()
    assert got is not None and got.value.stamp_s == 10.0
    assert [s for s, _ in decoder.calls] == [7.0, 8.0, 9.0, 10.0]  # PENDING_ON_READ = 4
    assert PENDING_ON_READ == 4


def test_a_good_frame_then_garbage_before_the_read_both_count() -> None:
    session, sub, _ = make()
    session.deliver(frame(4.0))
    session.deliver(b"\x00garbage")
    got = sub.latest()
    assert got is not None and got.value.stamp_s == 4.0  # not lost behind the garbage
    assert sub.rejected == 1 and sub.received == 1


def test_garbage_after_a_good_frame_is_counted_and_keeps_the_good_one() -> None:
    session, sub, _ = make()
    session.deliver(frame(1.0))
    first = sub.latest()
    session.deliver(b"\x00garbage")
    assert sub.rejected == 1
    assert sub.latest() is first
    session.deliver(frame(2.0))
    got = sub.latest()
    assert got is not None and got.value.stamp_s == 2.0 and got.seq == 2


def test_wait_newer_wakes_on_a_frame_from_another_thread_and_returns_the_newest() -> None:
    session, sub, _ = make()
    timer = threading.Timer(0.05, session.deliver, args=(frame(7.0),))
    timer.start()
    got = sub.wait_newer(0, timeout_s=30.0)
    timer.join()
    assert got is not None and got.value.stamp_s == 7.0 and got.seq == 1
    assert sub.wait_newer(1, timeout_s=0.01) is None  # nothing newer: times out


def test_wait_newer_skips_garbage_and_keeps_waiting() -> None:
    session, sub, _ = make()

    def publish() -> None:
        session.deliver(b"\xffnot a frame")
        session.deliver(frame(5.0))

    timer = threading.Timer(0.05, publish)
    timer.start()
    got = sub.wait_newer(0, timeout_s=30.0)
    timer.join()
    assert got is not None and got.value.stamp_s == 5.0


def test_close_wakes_a_waiter_with_none() -> None:
    _, sub, _ = make()
    result: list[object] = []
    waiter = threading.Thread(target=lambda: result.append(sub.wait_newer(0, timeout_s=30.0)))
    waiter.start()
    threading.Timer(0.05, sub.close).start()
    waiter.join(10.0)
    assert not waiter.is_alive() and result == [None]
    assert sub.wait_newer(0, timeout_s=30.0) is None  # closed: returns at once


def test_an_older_frame_decoded_late_never_replaces_a_newer_one() -> None:
    session, decoder = FakeSession(), CountingDecoder()
    release, entered = threading.Event(), threading.Event()

    def slow_first(payload: bytes) -> BearingFrame:
        value = decoder(payload)
        if value.stamp_s == 1.0:
            entered.set()
            release.wait(10.0)
        return value

    sub = LatestSubscriber(session, "k", slow_first, decode_on_read=True)  # type: ignore[arg-type]
    session.deliver(frame(1.0))
    reader = threading.Thread(target=sub.latest)
    reader.start()  # takes frame 1 and blocks in its decode
    assert entered.wait(10.0)
    session.deliver(frame(2.0))
    newer = sub.latest()  # another reader decodes frame 2
    release.set()
    reader.join(10.0)
    assert newer is not None and newer.value.stamp_s == 2.0
    got = sub.latest()
    assert got is newer and sub.received == 1


def threaded() -> tuple[FakeSession, LatestSubscriber[BearingFrame], CountingDecoder]:
    session, decoder = FakeSession(), CountingDecoder()
    sub = LatestSubscriber(session, "k", decoder)  # type: ignore[arg-type]
    return session, sub, decoder


def test_the_reader_thread_decodes_every_payload_it_is_given_time_for() -> None:
    session, sub, decoder = threaded()
    zenoh_thread: list[int] = []
    seq = 0
    for stamp in (1.0, 2.0, 3.0):
        t = threading.Thread(target=lambda s=stamp: (zenoh_thread.append(threading.get_ident()),
                                                     session.deliver(frame(s))))
        t.start()
        t.join()
        got = sub.wait_newer(seq, timeout_s=30.0)  # nobody reads: the thread decodes
        assert got is not None and got.value.stamp_s == stamp
        seq = got.seq
    assert [s for s, _ in decoder.calls] == [1.0, 2.0, 3.0]  # every one, in order
    threads = {tid for _, tid in decoder.calls}
    assert len(threads) == 1 and threading.get_ident() not in threads
    assert not threads & set(zenoh_thread)
    session.deliver(b"\x00garbage")
    deadline = threading.Event()
    for _ in range(3000):
        if len(decoder.calls) == 4:
            break
        deadline.wait(0.01)
    assert decoder.calls[-1][0] is None and sub.rejected == 1
    assert sub.received == 3
    sub.close()
    assert sub.wait_newer(seq, timeout_s=30.0) is None


def test_the_reader_thread_ends_on_close_and_wakes_a_waiter() -> None:
    _, sub, _ = threaded()
    assert sub._thread is not None and sub._thread.is_alive()
    result: list[object] = []
    waiter = threading.Thread(target=lambda: result.append(sub.wait_newer(0, timeout_s=30.0)))
    waiter.start()
    closer = threading.Timer(0.05, sub.close)
    closer.start()
    waiter.join(10.0)
    closer.join(10.0)  # close() has returned: it joined the reader thread
    assert not waiter.is_alive() and result == [None]
    assert not sub._thread.is_alive()
