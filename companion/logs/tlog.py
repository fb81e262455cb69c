"""``homing fly --tlog FILE.tlog``: every MAVLink frame of the autopilot link, as MAVProxy logs.

The telemetry-log format MAVProxy, QGroundControl and Mission Planner write and replay:
for every frame, an 8-byte big-endian unsigned count of UNIX microseconds (when the frame
was sent or received), then the frame's bytes as on the wire (MAVLink 1 or 2, signed or
not). ``pymavlink.mavutil.mavlink_connection("FILE.tlog")`` reads it back.

:class:`TlogTransport` wraps the link's transport: a frame the link sends is one record;
received bytes are cut into frames with the link's own framing rules (start marker, length,
CRC with the message's extra byte: what :class:`companion.protocol.mavlink_codec.MavlinkCodec`
counts in ``stats.frames``), so the tlog holds every frame the link accepted as a frame,
and no garbage. The file is flushed after every poll (a SIGKILL loses at most the frames of
one control tick); a write error (a full disk) ends the tlog with one warning, never the link.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO

from companion.io.mavlink_transport import Transport
from companion.logs.guard import WriteGuard
from companion.protocol.mavlink_codec import MavlinkCodec

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Appends ``(UNIX µs, frame)`` records to ``path``."""

    def __init__(self, path: Path, wall: Callable[[], float] = time.time) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self.wall = wall
        self._file: IO[bytes] | None = path.open("wb")
        self._guard = WriteGuard(path)
        self.frames = 0

    def write(self, frame: bytes) -> None:
        if self._file is None:
            return
        try:
            self._file.write(_STAMP.pack(int(self.wall() * 1e6)) + frame)
            self.frames += 1
        except OSError as exc:
            self._fail(exc)

    def flush(self) -> None:
        if self._file is None:
            return
        try:
            self._file.flush()
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        f, self._file = self._file, None
        self._guard.abandon(exc, f)

    def close(self) -> None:
        f, self._file = self._file, None
        self._guard.close(f)


class TlogTransport:
    """A :class:`~companion.io.mavlink_transport.Transport` that records what passes through."""

    def __init__(self, inner: Transport, writer: TlogWriter) -> None:
        self.inner = inner
        self.writer = writer
        self.url = inner.url
        self.datagram = inner.datagram
        # Only its framing is used (no decoding): the same rules as the link's codec.
        self._framer = MavlinkCodec(255, 0)
        self.frames_sent = 0
        self.frames_received = 0

    @property
    def errors(self) -> int:
        return self.inner.errors

    @errors.setter
    def errors(self, value: int) -> None:
        self.inner.errors = value

    def recv(self, now_s: float) -> list[bytes]:
        chunks = self.inner.recv(now_s)
        for data in chunks:
            self._framer.receive_data(data, frame_boundary=self.datagram)
            while (frame := self._framer._next_frame()) is not None:
                self.writer.write(frame)
                self.frames_received += 1
        self.writer.flush()
        return chunks

    def discard(self, now_s: float) -> int:
        """The inner transport's backlog, dropped unread (not recorded: nobody read it)."""
        return self.inner.discard(now_s)

    def send(self, data: bytes, now_s: float) -> None:
        self.inner.send(data, now_s)
        self.writer.write(data)
        self.frames_sent += 1

    def close(self) -> None:
        try:
            self.inner.close()
        finally:
            self.writer.close()


def open_tlog_transport(url: str, tlog_path: Path | None) -> Transport | None:
    """The transport for ``url`` recording to ``tlog_path``; None without a tlog (the link
    then opens its own transport). ConfigError if the tlog cannot be created."""
    if tlog_path is None:
        return None
    from companion.errors import ConfigError  # noqa: PLC0415
    from companion.io.mavlink_transport import open_transport  # noqa: PLC0415

    try:
        writer = TlogWriter(tlog_path)
    except OSError as exc:
        raise ConfigError(f"--tlog {tlog_path}: cannot create the tlog: "
                          f"{exc.strerror or exc}") from exc
    try:
        return TlogTransport(open_transport(url), writer)
    except BaseException:
        writer.close()
        raise
