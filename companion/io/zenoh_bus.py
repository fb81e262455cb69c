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

Zenoh's shared-memory transport is always off (``transport/shared_memory/enabled:
false``). Zenoh 1.x turns it on by default: a peer on the same host then puts every
payload over 3 kB into a 16 MiB shared-memory pool that the receiver maps (+19.5 MB
resident in the receiver at its first such message, one more thread and two more
descriptors; +26 MB in the sender). Bearings and status are 1-2 kB; the copy over
loopback TCP costs nothing that matters, and the companion's memory stays flat.

A bus that subscribes to bearings also caps what Zenoh reassembles for it
(``transport/link/rx/max_message_size``, :data:`BEARINGS_RX_LIMIT_BYTES`, twice the
codec's 64 KiB limit): a message up to the cap reaches the bus; over 64 KiB it is refused
by its length before decoding, counted in ``bearing_msgs_rejected`` and in
``bearing_msgs_oversized``, and logged with its size. A bigger one is dropped inside
Zenoh's transport once its reassembly buffer passes the cap (so the buffer stays
bounded; zenoh-transport's defragmentation, "Defragmentation buffer full", logged at
trace level only) and the link stays up; zenoh-python (1.10) reports that drop to
nothing the application can read (no counter, no callback, no event), so the companion
cannot count it.

Receiving: a subscriber on a Zenoh ``RingChannel`` of capacity 1, so Zenoh's
network thread never blocks and keeps only the newest sample (older ones are
dropped, memory stays flat whatever the publish rate). One daemon reader thread
per subscriber takes samples off the ring, decodes them with the sans-IO codec
and stores the newest value with its receive time and a sequence number; the
app polls :meth:`LatestSubscriber.latest` or blocks in
:meth:`LatestSubscriber.wait_newer` with a timeout. Rejected payloads are
counted and reported in a rate-limited warning (``logging``).
"""

from __future__ import annotations

import atexit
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
from companion.io import zenoh_refusals
from companion.io.zenoh_security import PeerLog, enable_zenoh_log, security_items
from companion.protocol.bearing_codec import (
    MAX_PAYLOAD_BYTES,
    StatusMessage,
    decode_bearings,
    encode_status,
)

log = logging.getLogger(__name__)

T = TypeVar("T")

RING_CAPACITY = 1
"""Samples Zenoh keeps per subscriber before dropping the oldest."""

JOIN_TIMEOUT_S = 2.0
"""How long close() waits for a reader thread."""

BEARINGS_RX_LIMIT_BYTES = 2 * MAX_PAYLOAD_BYTES
"""Largest Zenoh message a bearings-subscribing session reassembles, bytes (128 KiB)."""


def session_config(config: ZenohConfig, max_message_bytes: int | None = None) -> zenoh.Config:
    """A Zenoh config for ``config``: mode, explicit endpoints, multicast scouting off,
    shared memory off, and the ``tls``, ``auth`` and ``access_control`` sections
    (:mod:`companion.io.zenoh_security`).

    ``max_message_bytes``, if given, is the largest message Zenoh reassembles on
    receive (``transport/link/rx/max_message_size``, bytes); bigger ones are dropped
    by Zenoh. None keeps Zenoh's default (1 GiB).

    Raises
    ------
    ConfigError
        An endpoint Zenoh does not accept, or a security section that does not hold together.
    """
    zc = zenoh.Config()
    items: list[tuple[str, Any]] = [
        ("mode", config.mode),
        ("scouting/multicast/enabled", False),
        ("transport/shared_memory/enabled", False),
        ("connect/endpoints", list(config.connect)),
        ("listen/endpoints", list(config.listen)),
        ("connect/retry", {"period_init_ms": 100, "period_max_ms": 1000,
                           "period_increase_factor": 2}),
        *security_items(config),
    ]
    if max_message_bytes is not None:
        items.append(("transport/link/rx/max_message_size", max_message_bytes))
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
    max_bytes
        Payloads longer than this are refused by their length, never decoded, and counted
        in :attr:`rejected` and :attr:`oversized`; None: the decoder alone judges.
    """

    def __init__(
        self,
        session: zenoh.Session,
        key: str,
        decode: Callable[[bytes], T],
        clock: Callable[[], float] = time.time,
        log_interval_s: float = 5.0,
        max_bytes: int | None = None,
    ) -> None:
        self.key = key
        self._decode = decode
        self._clock = clock
        self._log_interval_s = log_interval_s
        self._max_bytes = max_bytes
        self._cond = threading.Condition()
        self._latest: Received[T] | None = None
        self._received = 0
        self._rejected = 0
        self._oversized = 0
        self._rejected_logged = 0
        self._last_log_s = -float("inf")
        self._sub = session.declare_subscriber(key, zenoh.handlers.RingChannel(RING_CAPACITY))
        # Receive through the handler, not the subscriber: undeclare() from another
        # thread would fail while the subscriber object is borrowed by a blocked recv().
        self._handler = self._sub.handler
        self._thread = threading.Thread(target=self._run, name=f"zenoh-sub:{key}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            try:
                sample = self._handler.recv()
            except zenoh.ZError:
                break  # channel closed: the subscriber was undeclared
            payload = sample.payload.to_bytes()
            if self._max_bytes is not None and len(payload) > self._max_bytes:
                self._reject(f"oversized: {len(payload)} bytes, over the limit of "
                             f"{self._max_bytes}", oversized=True)
                continue
            try:
                value = self._decode(payload)
            except RemoteProtocolError as exc:
                self._reject(str(exc))
                continue
            now = self._clock()
            with self._cond:
                self._received += 1
                self._latest = Received(value, now, self._received)
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()  # wake waiters: no more values will come

    def _reject(self, reason: str, oversized: bool = False) -> None:
        with self._cond:
            self._rejected += 1
            self._oversized += oversized
            total, big = self._rejected, self._oversized
        now = time.monotonic()
        if now - self._last_log_s >= self._log_interval_s:
            log.warning(
                "dropped %d malformed payload(s) on %s (total %d, %d of them oversized); "
                "last: %s", total - self._rejected_logged, self.key, total, big, reason[:200],
            )
            self._last_log_s = now
            self._rejected_logged = total

    @property
    def received(self) -> int:
        """Payloads decoded so far (the ring may have dropped others before decoding)."""
        with self._cond:
            return self._received

    @property
    def rejected(self) -> int:
        """Payloads refused so far (by the decoder, or by their length)."""
        with self._cond:
            return self._rejected

    @property
    def oversized(self) -> int:
        """Payloads refused so far for their length (over ``max_bytes``; in :attr:`rejected`
        too)."""
        with self._cond:
            return self._oversized

    def latest(self) -> Received[T] | None:
        """The newest decoded value, or None if none yet; never blocks."""
        with self._cond:
            return self._latest

    def wait_newer(self, after_seq: int, timeout_s: float) -> Received[T] | None:
        """Block until a value with ``seq > after_seq`` arrives, at most ``timeout_s``.

        Returns it (the newest), or None on timeout or when the subscriber is closed.
        """
        with self._cond:
            self._cond.wait_for(
                lambda: (self._latest is not None and self._latest.seq > after_seq)
                or not self._thread.is_alive(),
                timeout=timeout_s,
            )
            latest = self._latest
        return latest if latest is not None and latest.seq > after_seq else None

    def close(self) -> None:
        """Undeclare the subscriber and join the reader thread (idempotent)."""
        with contextlib.suppress(zenoh.ZError):  # session closed first: already undeclared
            self._sub.undeclare()  # type: ignore[no-untyped-call]
        self._thread.join(JOIN_TIMEOUT_S)
        with self._cond:
            self._cond.notify_all()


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
    max_message_bytes
        Largest message Zenoh reassembles for this session, bytes: by default
        :data:`BEARINGS_RX_LIMIT_BYTES` when subscribing to bearings, else Zenoh's
        default (1 GiB; the image path of ``homing detect`` needs big messages).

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
        max_message_bytes: int | None = None,
    ) -> None:
        self.config = config
        self._clock = clock
        self._log_interval_s = log_interval_s
        if max_message_bytes is None and subscribe_bearings:
            max_message_bytes = BEARINGS_RX_LIMIT_BYTES
        zc = session_config(config, max_message_bytes)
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
                                               MAX_PAYLOAD_BYTES)
            except zenoh.ZError as exc:
                self.close()
                raise ConfigError(f"zenoh.bearings_key: {config.bearings_key!r}: "
                                  f"{zenoh_error_text(exc)}") from None

    def subscribe(self, key: str, decode: Callable[[bytes], T],
                  max_bytes: int | None = None) -> LatestSubscriber[T]:
        """A newest-wins subscriber on ``key`` decoded by ``decode`` (payloads over
        ``max_bytes`` refused by their length); closed with the bus."""
        sub = LatestSubscriber(self._session, key, decode, self._clock, self._log_interval_s,
                               max_bytes)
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

    @property
    def bearings_oversized(self) -> int:
        """Of those, the payloads over the codec's 64 KiB that reached the bus (status
        ``bearing_msgs_oversized``; bigger than :data:`BEARINGS_RX_LIMIT_BYTES`, Zenoh drops
        them before the bus, uncounted: module docstring)."""
        return self._bearings().oversized

    @property
    def zenoh_refused(self) -> int:
        """Connections this process's Zenoh refused (status ``zenoh_refused``; counted only
        where ``homing fly`` set up the count: companion.io.zenoh_refusals)."""
        return zenoh_refusals.refused()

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
