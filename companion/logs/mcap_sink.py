"""``--log FILE.mcap``: the flight as an MCAP file (JSON messages with JSON schemas).

Channels (schema in brackets; :mod:`companion.logs.schemas`; built by
:class:`companion.logs.channels.ChannelSink`, the live view's too), at the default rates
of :data:`~companion.logs.channels.PERIODS_S` (5 Hz for the control quantities, 2 Hz for the
scene; the JSONL log keeps every tick, 50 Hz with the default mission)::

    /homing/state               [homing.State]       state, action, landmarks used, loop time
    /homing/transitions         [homing.Transition]  every change of state, with its reason
    /homing/events              [foxglove.Log]       every event of the log (state changes too)
    /homing/bearings/measured   [homing.Bearings]    each camera frame's detections
    /homing/bearings/tracked    [homing.Bearings]    the tracker's bearings, rate sigma
    /homing/bearings/home       [homing.Bearings]    the mission's home bearings
    /homing/field               [homing.Field]       v.v*, delta_min, delta_range, g_t, s, f
    /homing/accel               [homing.Accel]       nominal, filtered, sent
    /homing/safety              [homing.Safety]      margin, barrier, whether it acted
    /homing/velocity            [homing.Velocity]    the reported velocity
    /homing/gimbal              [homing.Gimbal]      the gimbal commands sent (at most 5 Hz)
    /homing/arrival             [homing.Arrival]     the arrival test's quantities
    /homing/scene               [foxglove.SceneUpdate] the camera cone, the tracked rays
    /homing/scene/home          [foxglove.SceneUpdate] the home rays
    /tf                         [foxglove.FrameTransform] world (ENU) -> vehicle_ned

Flight-recorder rules: log times are the ticks' UNIX times; a chunk (zstd) is closed and
handed to the operating system every :data:`CHUNK_SPAN_S` of log time (or at
:data:`CHUNK_BYTES` uncompressed, whichever first), so a process killed with SIGKILL leaves a
file that a reader reads sequentially up to its last complete chunk: at most
:data:`CHUNK_SPAN_S` plus one tick is lost. The summary and index come at :meth:`close`.
A write error (a full disk) or any other error in the writer ends the log with one warning
on the ``homing.fly`` logger; the flight goes on.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import IO, Any

from mcap.writer import CompressionType, IndexType, Writer

from companion.logs.channels import PERIODS_S, TOPICS, ChannelSink
from companion.logs.schemas import schema_bytes

__all__ = ["CHUNK_BYTES", "CHUNK_SPAN_S", "PERIODS_S", "TOPICS", "McapSink"]

PROFILE = ""
CHUNK_SPAN_S = 3.0
"""A chunk is closed after this much log time (s): the most a SIGKILL loses."""
CHUNK_BYTES = 512 * 1024


class McapSink(ChannelSink):
    """The MCAP flight log at ``path`` (or on an open binary stream, for tests)."""

    def __init__(self, path: Path, stream: IO[bytes] | None = None,
                 periods_s: dict[str, float] | None = None,
                 topics: dict[str, str] | None = None) -> None:
        super().__init__(path, periods_s, topics)
        if stream is None:
            path.parent.mkdir(parents=True, exist_ok=True)
            stream = path.open("wb")
        self._stream: IO[bytes] = stream
        # Every index, message indexes included (16 uncompressed bytes a message): the
        # indexed reader of @mcap/core, which Foxglove uses, refuses a chunk index without them.
        self._writer = Writer(stream, chunk_size=CHUNK_BYTES, compression=CompressionType.ZSTD,
                              index_types=IndexType.ALL)
        self._channels: dict[str, int] = {}
        self._seq = 0
        self._chunk_start: float | None = None
        self._run(self._start)

    def header(self, info: dict[str, Any]) -> None:
        super().header(info)
        self._run(lambda: self._writer.add_metadata("homing", {
            k: json.dumps(v) if not isinstance(v, str) else v for k, v in self._info.items()}))

    def _start(self) -> None:
        self._writer.start(profile=PROFILE, library="homing (mcap python)")
        schema_ids: dict[str, int] = {}
        for topic, name in self.topics.items():
            if name not in schema_ids:
                schema_ids[name] = self._writer.register_schema(name, "jsonschema",
                                                                schema_bytes(name))
            self._channels[topic] = self._writer.register_channel(topic, "json", schema_ids[name])
        self._stream.flush()

    def _write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        self._seq += 1
        self._writer.add_message(self._channels[topic], log_time=log_time_ns,
                                 publish_time=log_time_ns, data=data, sequence=self._seq)

    def _maybe_flush(self, t: float) -> None:
        if self._chunk_start is None:
            self._chunk_start = t
        elif t - self._chunk_start >= CHUNK_SPAN_S:
            self._writer.flush()  # type: ignore[no-untyped-call]  # closes the chunk, to the OS
            self._chunk_start = t

    def _finish(self) -> None:
        self._writer.finish()  # type: ignore[no-untyped-call]
        self._stream.close()

    def _abandon(self) -> None:
        self._stream.close()
