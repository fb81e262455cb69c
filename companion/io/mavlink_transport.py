"""Byte transports for MAVLink, chosen by pymavlink-style URL (no protocol logic here).

URL grammar (as ``mavutil.mavlink_connection`` reads it):

| URL | transport |
| --- | --- |
| ``udpin:HOST:PORT`` (or ``udp:``) | bind HOST:PORT; reply to every peer that has sent to us |
| ``udpout:HOST:PORT`` | send to HOST:PORT from an ephemeral port; receive its replies |
| ``tcp:HOST:PORT`` | TCP client, reconnects every second after a drop |
| ``tcpin:HOST:PORT`` | TCP server, one client at a time (a new one replaces it) |
| ``/dev/ttyX,BAUD`` or ``/dev/ttyX`` (``COMn`` too) | serial port via ``pymavlink.mavutil`` |

Loopback rule (docs/interfaces.md): for a loopback HOST every socket, even one
that only sends, is bound to 127.0.0.1 before use; pymavlink's own
``udpout`` would let the OS bind the wildcard address on its first send, so
UDP and TCP are plain sockets here. Every call is non-blocking; ``recv``
returns what has arrived (datagrams or stream chunks), possibly nothing; ``discard`` reads and
drops what has queued unread (after a stall of the loop it is old news) and returns its bytes.
Transient socket errors (peer not up yet, connection refused, reset) are
counted in ``errors`` and never raised.
"""

from __future__ import annotations

import contextlib
import errno
import logging
import select
import socket
from collections.abc import Callable
from typing import Any, Protocol

from pymavlink import mavutil

from companion.endpoints import is_loopback
from companion.errors import ConfigError

log = logging.getLogger(__name__)

MAX_DATAGRAM = 65535
MAX_READS_PER_POLL = 256
MAX_UDP_PEERS = 8
RECONNECT_S = 1.0
MAX_DISCARD_READS = 4096
"""``discard`` reads at most this many datagrams or chunks (a flood cannot hold it)."""


class Transport(Protocol):
    """What the link needs from an endpoint."""

    url: str
    errors: int
    datagram: bool  # True: every recv() item holds whole frames (UDP)

    def recv(self, now_s: float) -> list[bytes]: ...

    def discard(self, now_s: float) -> int: ...

    def send(self, data: bytes, now_s: float) -> None: ...

    def close(self) -> None: ...


def _host_port(url: str, rest: str) -> tuple[str, int]:
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"{url}: expected HOST:PORT after the scheme")
    return ("127.0.0.1" if host == "localhost" else host), int(port)


class UdpTransport:
    """UDP endpoint: ``udpin`` (bound, replies to peers) or ``udpout`` (connected to one peer)."""

    datagram = True

    def __init__(self, url: str, host: str, port: int, listen: bool) -> None:
        self.url = url
        self.errors = 0
        self.listen = listen
        self.peers: list[tuple[str, int]] = []
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        try:
            if listen:
                self.sock.bind((host, port))
            else:
                if is_loopback(host):
                    self.sock.bind(("127.0.0.1", 0))
                self.sock.connect((host, port))
        except OSError as exc:
            self.sock.close()
            raise ConfigError(f"{url}: cannot open UDP socket: {exc}") from exc

    @property
    def local_port(self) -> int:
        port: int = self.sock.getsockname()[1]
        return port

    def recv(self, now_s: float) -> list[bytes]:
        return self._read(MAX_READS_PER_POLL)

    def discard(self, now_s: float) -> int:
        # The senders are still learnt: udpin replies to every peer that has sent to us.
        return sum(len(d) for d in self._read(MAX_DISCARD_READS))

    def _read(self, limit: int) -> list[bytes]:
        out: list[bytes] = []
        for _ in range(limit):
            try:
                data, addr = self.sock.recvfrom(MAX_DATAGRAM)
            except BlockingIOError:
                break
            except OSError:
                self.errors += 1
                break
            if self.listen and addr not in self.peers:
                self.peers = [*self.peers, addr][-MAX_UDP_PEERS:]
            out.append(data)
        return out

    def send(self, data: bytes, now_s: float) -> None:
        try:
            if not self.listen:
                self.sock.send(data)
            for peer in self.peers if self.listen else ():
                self.sock.sendto(data, peer)
        except OSError:
            self.errors += 1

    def close(self) -> None:
        self.sock.close()


class TcpTransport:
    """TCP client (``tcp:``) or single-client server (``tcpin:``); reconnects after a drop."""

    datagram = False

    def __init__(self, url: str, host: str, port: int, listen: bool) -> None:
        self.url = url
        self.errors = 0
        self.addr = (host, port)
        self.listen = listen
        self.conn: socket.socket | None = None
        self.server: socket.socket | None = None
        self._pending = False
        self._retry_at_s = float("-inf")
        if listen:
            self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                self.server.bind(self.addr)
                self.server.listen(1)
            except OSError as exc:
                self.server.close()
                raise ConfigError(f"{url}: cannot listen: {exc}") from exc
            self.server.setblocking(False)

    def _connect(self, now_s: float) -> None:
        if self.server is not None:
            try:
                conn, _ = self.server.accept()
            except OSError:
                return
            if self.conn is not None:
                self.conn.close()
            conn.setblocking(False)
            self.conn = conn
            return
        if self.conn is not None and self._pending:
            self._finish_connect()
            return
        if self.conn is not None or now_s < self._retry_at_s:
            return
        self._retry_at_s = now_s + RECONNECT_S
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setblocking(False)
        if is_loopback(self.addr[0]):
            sock.bind(("127.0.0.1", 0))
        code = sock.connect_ex(self.addr)
        if code not in (0, errno.EINPROGRESS):
            sock.close()
            self.errors += 1
            return
        self.conn = sock
        self._pending = code == errno.EINPROGRESS

    def _finish_connect(self) -> None:
        assert self.conn is not None
        _, writable, _ = select.select([], [self.conn], [], 0.0)
        if not writable:
            return
        if self.conn.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR):
            self._drop()
        else:
            self._pending = False

    def _drop(self) -> None:
        if self.conn is not None:
            self.conn.close()
        self.conn = None
        self._pending = False
        self.errors += 1

    def recv(self, now_s: float) -> list[bytes]:
        return self._read(now_s, MAX_READS_PER_POLL)

    def discard(self, now_s: float) -> int:
        return sum(len(c) for c in self._read(now_s, MAX_DISCARD_READS))

    def _read(self, now_s: float, limit: int) -> list[bytes]:
        self._connect(now_s)
        out: list[bytes] = []
        while self.conn is not None and not self._pending and len(out) < limit:
            try:
                chunk = self.conn.recv(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self._drop()
                break
            if not chunk:
                self._drop()
                break
            out.append(chunk)
        return out

    def send(self, data: bytes, now_s: float) -> None:
        self._connect(now_s)
        if self.conn is None or self._pending:
            return
        try:
            self.conn.sendall(data)
        except (BlockingIOError, InterruptedError):
            self.errors += 1  # a full send buffer drops this frame, like a radio would
        except OSError:
            self._drop()

    def close(self) -> None:
        if self.conn is not None:
            self.conn.close()
        if self.server is not None:
            self.server.close()


class SerialTransport:
    """Serial port through ``pymavlink.mavutil`` (its one use here); reopens after an error."""

    datagram = False

    def __init__(self, url: str, device: str, baud: int,
                 opener: Callable[[str, int], Any] | None = None) -> None:
        self.url = url
        self.errors = 0
        self.device, self.baud = device, baud
        self._opener = opener or _mavutil_serial
        self._port: Any = None
        self._retry_at_s = float("-inf")
        self.last_error = ""

    def _open(self, now_s: float) -> None:
        if self._port is not None or now_s < self._retry_at_s:
            return
        self._retry_at_s = now_s + RECONNECT_S
        try:
            self._port = self._opener(self.device, self.baud)
        except (OSError, ImportError, ValueError) as exc:
            self.errors += 1
            if str(exc) != self.last_error:
                # Said once per new reason (retried every second): a missing device or a
                # missing pyserial must not look like a silent autopilot.
                log.warning("%s: cannot open the serial port: %s: %s (retrying every %.0f s)",
                            self.url, type(exc).__name__, exc, RECONNECT_S)
            self.last_error = str(exc)
            return
        if self.last_error:
            log.info("%s: serial port open", self.url)
            self.last_error = ""

    def recv(self, now_s: float) -> list[bytes]:
        self._open(now_s)
        if self._port is None:
            return []
        try:
            data = self._port.recv(MAX_DATAGRAM)
        except OSError:
            self.close()
            self.errors += 1
            return []
        return [bytes(data, "latin-1") if isinstance(data, str) else bytes(data)] if data else []

    def discard(self, now_s: float) -> int:
        dropped = 0
        for _ in range(MAX_DISCARD_READS):
            chunk = self.recv(now_s)
            if not chunk:
                break
            dropped += len(chunk[0])
        return dropped

    def send(self, data: bytes, now_s: float) -> None:
        self._open(now_s)
        if self._port is None:
            return
        try:
            self._port.write(data)
        except OSError:
            self.close()
            self.errors += 1

    def close(self) -> None:
        if self._port is not None:
            with contextlib.suppress(OSError):
                self._port.close()
        self._port = None


def _mavutil_serial(device: str, baud: int) -> Any:
    return mavutil.mavserial(device, baud=baud, autoreconnect=False)


def open_transport(url: str) -> Transport:
    """Open the endpoint ``url`` names (grammar in the module docstring).

    Raises
    ------
    ConfigError
        A URL this project does not understand, or a socket that cannot be opened.
    """
    scheme, sep, rest = url.partition(":")
    if sep and scheme in ("udpin", "udp", "udpout"):
        host, port = _host_port(url, rest)
        return UdpTransport(url, host, port, listen=scheme != "udpout")
    if sep and scheme in ("tcp", "tcpin"):
        host, port = _host_port(url, rest)
        return TcpTransport(url, host, port, listen=scheme == "tcpin")
    if url.startswith("/dev/") or url.upper().startswith("COM"):
        device, _, baud = url.partition(",")
        if baud and not baud.isdigit():
            raise ConfigError(f"{url}: baud rate must be a number")
        return SerialTransport(url, device, int(baud) if baud else 115200)
    raise ConfigError(f"{url}: unsupported MAVLink URL (udpin:, udpout:, tcp:, tcpin:, "
                      "/dev/ttyX,BAUD)")
