"""``--foxglove [HOST:]PORT``: the flight live over the Foxglove WebSocket protocol.

A :class:`LiveSink` serves the channels of the MCAP flight log (the same topics, schemas
and messages: :class:`companion.logs.channels.ChannelSink` builds both) to any Foxglove
WebSocket client: Foxglove or Lichtblick (Open connection -> Foxglove WebSocket ->
``ws://127.0.0.1:PORT``). The simulator serves its truth the same way
(:mod:`companion.logs.truth`). The server is the ``foxglove-sdk`` package's (``homing[live]``).

Never in the control loop's way: a tick hands each due message to the SDK, which queues it
for every subscribed client (at most :data:`BACKLOG` messages a client; when a slow or
stuck client's queue is full its oldest message is dropped) and returns; the sockets are
served by the SDK's own threads, which never take the Python interpreter's lock. With no
client subscribed to a channel its messages are not even built. A server that fails ends
the live view with one warning; the flight goes on.

Exposure: the server listens on 127.0.0.1 unless a HOST is named. It has no
authentication: anyone who can reach HOST:PORT sees the whole flight (state, bearings,
commands, velocity) and nothing else (clients cannot publish, call services or set
parameters: no such capability is advertised).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from companion.endpoints import is_loopback
from companion.errors import ConfigError
from companion.logs.channels import TOPICS, ChannelSink
from companion.logs.schemas import schema_bytes

log = logging.getLogger("homing.fly")

DEFAULT_HOST = "127.0.0.1"
BACKLOG = 256
"""Messages queued per client before its oldest is dropped (the SDK's default is 1024):
about 10 s of the flight's channels at their default rates."""

LIVE_PERIODS_S = {"/homing/bearings/home": 2.0, "/homing/scene/home": 2.0}
"""The live view sends the static home channels more often than the log (a viewer that
connects late sees them within 2 s); every other channel at the log's rate."""

EXPOSES = ("the whole flight, read-only (state, bearings, field, commands, velocity); "
           "no authentication: anyone who reaches the port sees it")


def add_flag(p: argparse.ArgumentParser, what: str, where: str = "127.0.0.1:PORT") -> None:
    """``--foxglove [HOST:]PORT`` on a command's parser (``homing fly``, ``sim``, ``demo``)."""
    p.add_argument("--foxglove", metavar="[HOST:]PORT", default=None,
                   help=f"serve {what} live over the Foxglove WebSocket protocol on {where} "
                   "(in Foxglove or Lichtblick: Open connection -> Foxglove WebSocket -> "
                   "ws://127.0.0.1:PORT). No authentication: anyone who reaches the port sees "
                   "the whole flight, read-only; a HOST other than loopback (0.0.0.0: every "
                   "interface) exposes it to that network. Needs homing[live]")


def parse_endpoint(text: str, flag: str = "--foxglove") -> tuple[str, int]:
    """``PORT`` (on 127.0.0.1), ``HOST:PORT`` or ``[IPv6]:PORT`` as (host, port); port 0 picks
    a free one. ConfigError naming ``flag`` otherwise."""
    host, sep, port = text.rpartition(":")
    if not sep:
        host = DEFAULT_HOST
    elif host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    if not port.isdigit() or not 0 <= int(port) < 65536 or (sep and not host):
        raise ConfigError(f"{flag} {text}: expected PORT or HOST:PORT (port 0-65535)")
    return ("127.0.0.1" if host == "localhost" else host), int(port)


class LiveServer:
    """A Foxglove WebSocket server with one JSON channel per topic (``topics``: topic ->
    schema name of :mod:`companion.logs.schemas`)."""

    def __init__(self, host: str, port: int, topics: dict[str, str], name: str,
                 flag: str = "--foxglove") -> None:
        from companion.extras import require  # noqa: PLC0415

        require("foxglove", flag)
        import foxglove  # noqa: PLC0415

        # The SDK logs "Started server on ..." at INFO: serve() says it, with the URL to open.
        logging.getLogger("foxglove").setLevel(logging.WARNING)
        self.context = foxglove.Context()
        self.channels = {
            topic: foxglove.Channel(topic, message_encoding="json", context=self.context,
                                    schema=foxglove.Schema(name=schema, encoding="jsonschema",
                                                           data=schema_bytes(schema)))
            for topic, schema in topics.items()}
        try:
            self.server = foxglove.start_server(name=name, host=host, port=port,
                                                context=self.context, capabilities=[],
                                                message_backlog_size=BACKLOG)
        except RuntimeError as exc:  # FoxgloveError: Failed to bind port: ...
            raise ConfigError(f"{flag} {host}:{port}: cannot serve the live view: "
                              f"{str(exc).removeprefix('FoxgloveError: ')}") from exc
        self.host = host
        self.port: int = self.server.port
        self._bases = {topic: ch.base for topic, ch in self.channels.items()}

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def wanted(self, topic: str) -> bool:
        """Whether a client is subscribed to ``topic``."""
        return bool(self._bases[topic].has_sinks())

    def send(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Queue ``data`` (JSON) for the subscribers of ``topic``; never waits for them."""
        self._bases[topic].log(data, log_time_ns)

    def stop(self) -> None:
        self.server.stop()


class LiveSink(ChannelSink):
    """The flight's channels served live (see the module docstring)."""

    def __init__(self, server: LiveServer, periods_s: dict[str, float] | None = None,
                 topics: dict[str, str] | None = None) -> None:
        super().__init__(Path(server.url), {**LIVE_PERIODS_S, **(periods_s or {})}, topics)
        self.server = server

    def _wanted(self, topic: str) -> bool:
        return self.server.wanted(topic)

    def _write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        self.server.send(topic, log_time_ns, data)

    def _finish(self) -> None:
        self.server.stop()

    def _abandon(self) -> None:
        self.server.stop()


def serve(endpoint: str, name: str, topics: dict[str, str] = TOPICS,
          periods_s: dict[str, float] | None = None, flag: str = "--foxglove") -> LiveSink:
    """Start the live view on ``endpoint`` (``[HOST:]PORT``) and say where, on the
    ``homing.fly`` logger (a warning if HOST is not loopback)."""
    host, port = parse_endpoint(endpoint, flag)
    server = LiveServer(host, port, topics, name, flag)
    if is_loopback(host):
        log.info("live view on %s (Foxglove: Open connection -> Foxglove WebSocket)", server.url)
    else:
        log.warning("live view on %s, not loopback: %s", server.url, EXPOSES)
    return LiveSink(server, periods_s, topics)

