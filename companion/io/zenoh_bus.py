"""The Zenoh session: bearings in (newest wins), status and camera frames out.

One session per process, built from the mission's ``zenoh`` section
(:class:`companion.config.ZenohConfig`)::

    mode: peer | client
    connect: [tcp/127.0.0.1:7447]     # explicit endpoints, Zenoh locator grammar proto/host:port
    listen: []
    bearings_key: homing/bearings     # docs/interfaces.md payloads
    status_key: homing/status
    tls: {ca, cert, key, mutual}      # optional: mutual TLS on tls/ endpoints
    auth: {user, password, dictionary_file}   # optional: user-password
    access_control: {bearings_from: [camera], status_from: [companion]}   # optional

Multicast scouting is always off (``scouting/multicast/enabled: false``,
docs/interfaces.md): peers meet only on the endpoints named. A peer whose
``connect`` endpoint is not up yet retries every 0.1-1 s, so the companion and
the simulator may start in either order.

Receiving: every subscriber has a Zenoh callback run directly on Zenoh's network
thread (``handlers.Callback(..., indirect=False)``) that only keeps the newest
undecoded payload(s) with their receive time (older ones are dropped: Zenoh's thread
never waits on a decoder, and memory stays flat whatever the publish rate) and
wakes whoever decodes them with the sans-IO codec:

- by default a daemon reader thread per subscriber, so the decoder runs for every
  payload it gets to (a decoder may keep what it sees: a recorder, a log);
- ``decode_on_read=True`` (the companion's bearings subscriber): no reader thread;
  the reader decodes what came since its last read (at most :data:`PENDING_ON_READ`
  payloads, the newest) in its own thread when it asks
  (:meth:`LatestSubscriber.latest`, or :meth:`LatestSubscriber.wait_newer` with a
  timeout), so a frame wakes one Python thread (the loop), not two.

Either way the reader gets the newest good value with a sequence number (on a Zenoh
whose ``Callback`` has no ``indirect``, the callback runs on a Python thread of
Zenoh's). Rejected payloads are counted and reported in a rate-limited warning
(``logging``).
"""

from __future__ import annotations

import atexit
import collections
import contextlib
import json
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Generic, TypeVar

import zenoh

from companion.config import ZenohConfig
from companion.core.types import BearingFrame
from companion.endpoints import zenoh_error_text
from companion.errors import ConfigError, RemoteProtocolError
from companion.io.zenoh_security import PeerLog, enable_zenoh_log, security_items
from companion.protocol.bearing_codec import StatusMessage, decode_bearings, encode_status

log = logging.getLogger(__name__)

T = TypeVar("T")

JOIN_TIMEOUT_S = 2.0
"""How long close() waits for a reader thread."""

PENDING_ON_READ = 4
"""Undecoded payloads a ``decode_on_read`` subscriber keeps between reads (the newest; older
ones are dropped): a read decodes them all in order, so a good frame followed by garbage
before the read is still decoded, and a flood costs a read at most this many decodes."""


def session_config(config: ZenohConfig) -> zenoh.Config:
    """A Zenoh config for ``config``: mode, explicit endpoints, multicast scouting off, and
    the ``tls``, ``auth`` and ``access_control`` sections (:mod:`companion.io.zenoh_security`).

    Raises
    ------
    ConfigError
        An endpoint Zenoh does not accept, or a security section that does not hold together.
    """
    zc = zenoh.Config()
    items: list[tuple[str, Any]] = [
        ("mode", config.mode),
        ("scouting/multicast/enabled", False),
        ("connect/endpoints", list(config.connect)),
        ("listen/endpoints", list(config.listen)),
        ("connect/retry", {"period_init_ms": 100, "period_max_ms": 1000,
                           "period_increase_factor": 2}),
        *security_items(config),
    ]
    for key, value in items:
        try:
            zc.insert_json5(key, json.dumps(value))
        except zenoh.ZError as exc:
            raise ConfigError(f"zenoh.{key.split('/')[0]}: {value!r} rejected: "
                              f"{zenoh_error_text(exc)}") from None
    return zc


@dataclass(frozen=True, slots=True)
class Received(Generic[T]):
    """A decoded value, its receive time (bus clock, UNIX s) and sequence number (1, 2, ...)."""

    value: T
    received_s: float
    seq: int


def _direct_callback(on_sample: Callable[[zenoh.Sample], None],
                     on_drop: Callable[[], None]) -> Any:
    """A Zenoh callback handler run on Zenoh's own network thread (``indirect=False``: no
    Python thread between Zenoh and the loop); a Zenoh whose ``Callback`` has no ``indirect``
    runs it on a thread of its own, as before."""
    try:
        return zenoh.handlers.Callback(on_sample, on_drop, indirect=False)
    except TypeError:
        return zenoh.handlers.Callback(on_sample, on_drop)


class LatestSubscriber(Generic[T]):
    """Newest decoded value on one key (see module docstring).

    Parameters
    ----------
    session
        An open Zenoh session.
    key
        The key expression.
    decode
        bytes -> T, raising :class:`RemoteProtocolError` on garbage (a sans-IO codec).
    clock
        Receive-time clock, s.
    log_interval_s
        At most one rejection warning per this many seconds.
    decode_on_read
        Decode in the reader's thread when it asks, with no reader thread (what came since
        the last read, at most :data:`PENDING_ON_READ` payloads); False: a reader thread
        decodes each payload it gets to (newest wins when it lags).
    """

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        decode: Callable[[bytes], T],
        clock: Callable[[], float] = time.time,
        log_interval_s: float = 5.0,
        *,
        decode_on_read: bool = False,
    ) -> None:
        self.key = key
        self._decode = decode
        self._clock = clock
        self._log_interval_s = log_interval_s
        self._cond = threading.Condition()
        self._latest: Received[T] | None = None
        self._received = 0
        self._rejected = 0
        self._rejected_logged = 0
        self._last_log_s = -float("inf")
        self._closed = False
        # Undecoded (payload, receive time, arrival number), oldest first; the newest kept.
        self._pending: collections.deque[tuple[bytes, float, int]] = collections.deque(
            maxlen=PENDING_ON_READ if decode_on_read else 1)
        self._arrivals = 0
        self._installed = 0  # the arrival number of ``_latest``
        self._sub = session.declare_subscriber(key, _direct_callback(self._on_sample, self._on_drop))
        self._thread: threading.Thread | None = None
        if not decode_on_read:
            self._thread = threading.Thread(target=self._run, name=f"zenoh-sub:{key}",
                                            daemon=True)
            self._thread.start()

    def _run(self) -> None:
        """The reader thread: decode every payload it finds pending, until closed."""
        while True:
            with self._cond:
                self._cond.wait_for(lambda: bool(self._pending) or self._closed)
                if not self._pending:
                    return  # closed, nothing left
            self._take()

    def _on_sample(self, sample: zenoh.Sample) -> None:
        """Zenoh's callback (its network thread): keep the payload (the oldest pending one
        drops out when full), wake the reader."""
        payload = sample.payload.to_bytes()
        now = self._clock()
        with self._cond:
            self._arrivals += 1
            self._pending.append((payload, now, self._arrivals))
            self._cond.notify_all()

    def _on_drop(self) -> None:
        """Zenoh's drop callback (the subscriber is undeclared): wake waiters, no more values."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def _take(self) -> None:
        """Decode the pending payloads, oldest first, in the caller's thread (not holding the
        lock, so Zenoh's callback never waits on a decoder); the newest good one is latest."""
        with self._cond:
            if not self._pending:
                return
            pending = list(self._pending)
            self._pending.clear()
        for payload, now, arrival in pending:
            try:
                value = self._decode(payload)
            except RemoteProtocolError as exc:
                self._reject(str(exc))
                continue
            with self._cond:
                if arrival > self._installed:  # another reader may have installed a newer one
                    self._installed = arrival
                    self._received += 1
                    self._latest = Received(value, now, self._received)
                    self._cond.notify_all()

    def _take_on_read(self) -> None:
        if self._thread is None:
            self._take()

    def _reject(self, reason: str) -> None:
        with self._cond:
            self._rejected += 1
            total = self._rejected
        now = time.monotonic()
        if now - self._last_log_s >= self._log_interval_s:
            log.warning(
                "dropped %d malformed payload(s) on %s (total %d); last: %s",
                total - self._rejected_logged, self.key, total, reason[:200],
            )
            self._last_log_s = now
            self._rejected_logged = total

    @property
    def received(self) -> int:
        """Payloads decoded so far (newer ones may have replaced others before decoding)."""
        self._take_on_read()
        with self._cond:
            return self._received

    @property
    def rejected(self) -> int:
        """Payloads the codec rejected so far."""
        self._take_on_read()
        with self._cond:
            return self._rejected

    def latest(self) -> Received[T] | None:
        """The newest decoded value, or None if none yet; never blocks (but for the decode
        with ``decode_on_read``)."""
        self._take_on_read()
        with self._cond:
            return self._latest

    def wait_newer(self, after_seq: int, timeout_s: float) -> Received[T] | None:
        """Block until a value with ``seq > after_seq`` arrives, at most ``timeout_s``.

        Returns it (the newest), or None on timeout or when the subscriber is closed.
        """
        deadline = time.monotonic() + timeout_s
        while True:
            self._take_on_read()
            with self._cond:
                latest = self._latest
                if latest is not None and latest.seq > after_seq:
                    return latest
                remaining = deadline - time.monotonic()
                if self._closed or remaining <= 0.0:
                    return None
                # A payload pending while the reader thread decodes it: wait for its value.
                if self._thread is not None or not self._pending:
                    self._cond.wait(remaining)

    def close(self) -> None:
        """Undeclare the subscriber, join the reader thread if any; waiters wake and get None
        from then on (idempotent)."""
        with contextlib.suppress(zenoh.ZError):  # session closed first: already undeclared
            self._sub.undeclare()  # type: ignore[no-untyped-call]
        self._on_drop()
        if self._thread is not None:
            self._thread.join(JOIN_TIMEOUT_S)


class ZenohBus:
    """One Zenoh session with the bearings subscriber and the publishers.

    Parameters
    ----------
    config
        The mission's ``zenoh`` section (endpoints, keys).
    subscribe_bearings
        Declare the bearings subscriber (the companion); the camera node only publishes.
    clock
        Receive-time clock, UNIX s (the camera's stamps share it).
    log_interval_s
        Rate limit of the rejected-payload warning, s.

    Raises
    ------
    ConfigError
        An endpoint Zenoh does not accept.
    ConnectionError
        The session could not open (e.g. a client with no router to reach, a listen
        port in use).
    """

    def __init__(
        self,
        config: ZenohConfig,
        *,
        subscribe_bearings: bool = True,
        clock: Callable[[], float] = time.time,
        log_interval_s: float = 5.0,
    ) -> None:
        self.config = config
        self._clock = clock
        self._log_interval_s = log_interval_s
        zc = session_config(config)
        enable_zenoh_log()
        try:
            self._session = zenoh.open(zc)
        except zenoh.ZError as exc:
            raise ConnectionError(
                f"zenoh session ({config.mode}, connect {config.connect}, listen "
                f"{config.listen}) failed to open: {zenoh_error_text(exc)}"
            ) from None
        self._lock = threading.Lock()
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._subscribers: list[LatestSubscriber[Any]] = []
        self._closed = False
        self.peers = PeerLog(self._session)
        """Zenoh links opened and closed, with the peers' authenticated names."""
        self.bearings: LatestSubscriber[BearingFrame] | None = None
        atexit.register(self.close)
        if subscribe_bearings:
            try:
                self.bearings = self.subscribe(config.bearings_key, decode_bearings,
                                               decode_on_read=True)
            except zenoh.ZError as exc:
                self.close()
                raise ConfigError(f"zenoh.bearings_key: {config.bearings_key!r}: "
                                  f"{zenoh_error_text(exc)}") from None

    def subscribe(self, key: str, decode: Callable[[bytes], T], *,
                  decode_on_read: bool = False) -> LatestSubscriber[T]:
        """A newest-wins subscriber on ``key`` decoded by ``decode``; closed with the bus.
        ``decode_on_read``: see :class:`LatestSubscriber` (the bearings subscriber's mode)."""
        sub = LatestSubscriber(self._session, key, decode, self._clock, self._log_interval_s,
                               decode_on_read=decode_on_read)
        with self._lock:
            self._subscribers.append(sub)
        return sub

    def _bearings(self) -> LatestSubscriber[BearingFrame]:
        if self.bearings is None:
            raise RuntimeError("this bus was opened with subscribe_bearings=False")
        return self.bearings

    def latest_bearings(self) -> Received[BearingFrame] | None:
        """The newest good bearings frame with its receive time; never blocks."""
        return self._bearings().latest()

    def wait_bearings(self, after_seq: int, timeout_s: float) -> Received[BearingFrame] | None:
        """Wait up to ``timeout_s`` for a frame newer than ``after_seq``; None on timeout."""
        return self._bearings().wait_newer(after_seq, timeout_s)

    @property
    def bearings_rejected(self) -> int:
        """Bearings payloads dropped as malformed (metrics ``bearing_msgs_rejected``)."""
        return self._bearings().rejected

    def put(self, key: str, payload: bytes) -> None:
        """Publish ``payload`` on ``key`` (express, congestion drop: never blocks long)."""
        self.peers.poll()
        with self._lock:
            if self._closed:
                return
            pub = self._publishers.get(key)
            if pub is None:
                pub = self._session.declare_publisher(
                    key, congestion_control=zenoh.CongestionControl.DROP, express=True
                )
                self._publishers[key] = pub
            pub.put(payload)

    def publish_status(self, status: StatusMessage) -> None:
        """Publish the companion's status (docs/interfaces.md) on ``status_key``."""
        self.put(self.config.status_key, encode_status(status))

    def close(self) -> None:
        """Undeclare everything, join the reader threads, close the session (idempotent)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            subs, self._subscribers = self._subscribers, []
            pubs, self._publishers = list(self._publishers.values()), {}
        for sub in subs:
            sub.close()
        for pub in pubs:
            pub.undeclare()  # type: ignore[no-untyped-call]
        self.peers.close()
        self._session.close()  # type: ignore[no-untyped-call]
        atexit.unregister(self.close)

    def __enter__(self) -> ZenohBus:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
