"""The live view (``--foxglove``): the same messages as the MCAP log on every channel, nothing
built for nobody, and a stuck viewer loses messages, never a tick (the publishing call
returns while the viewer's socket is full)."""

from __future__ import annotations

import io
import json
import socket
import time
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from companion.errors import ConfigError
from companion.logs.channels import PERIODS_S, TOPICS
from companion.logs.live import LiveServer, LiveSink, parse_endpoint
from companion.logs.mcap_sink import McapSink
from tests.unit.logs.ws_raw import RawClient
from tests.unit.test_app import FakeLink, _companion, _fly

pytest.importorskip("foxglove")


class Recorder:
    """A sink that keeps every call, to replay one flight into several sinks."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, Any]] = []

    def header(self, info: dict[str, Any]) -> None:
        self.calls.append(("header", info))

    def tick(self, record: dict[str, Any]) -> None:
        self.calls.append(("tick", record))

    def event(self, event: str, **details: Any) -> None:
        self.calls.append(("event", (event, details)))

    def close(self) -> None:
        return None

    def replay(self, sink: Any) -> None:
        for kind, arg in self.calls:
            if kind == "event":
                sink.event(arg[0], **arg[1])
            else:
                getattr(sink, kind)(arg)


def _flight(seconds: float = 2.0) -> Recorder:
    rec = Recorder()
    app, clock, bearings, ids = _companion(FakeLink())
    app.log = rec
    rec.header(app._log_header())
    rec.event("start", t=clock.t, mission="test")
    _fly(app, clock, bearings, ids, seconds)
    rec.event("stop", t=clock.t, state=app.supervisor.state.value)
    return rec


def _serve(periods_s: dict[str, float] | None = None) -> LiveSink:
    return LiveSink(LiveServer("127.0.0.1", 0, TOPICS, "test"), periods_s)


def _subscribed(sink: LiveSink, client: RawClient) -> None:
    client.subscribe_all(len(TOPICS))
    end = time.monotonic() + 10
    while not all(sink.server.wanted(t) for t in TOPICS):
        assert time.monotonic() < end, "the server never saw the subscriptions"
        time.sleep(0.01)


def test_endpoints_default_to_loopback_and_bad_ones_are_refused() -> None:
    assert parse_endpoint("8765") == ("127.0.0.1", 8765)
    assert parse_endpoint("localhost:9") == ("127.0.0.1", 9)
    assert parse_endpoint("0.0.0.0:8765") == ("0.0.0.0", 8765)
    assert parse_endpoint("[::1]:8765") == ("::1", 8765)
    for bad in ("", "x", ":8765", "host:", "1.2.3.4:65536", "-1"):
        with pytest.raises(ConfigError, match="--foxglove"):
            parse_endpoint(bad)


def test_a_busy_port_is_one_config_error() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        with pytest.raises(ConfigError, match="cannot serve the live view"):
            LiveServer("127.0.0.1", s.getsockname()[1], TOPICS, "test")


def test_every_channel_carries_the_mcap_logs_messages() -> None:
    rec = _flight(2.5)  # past 2 s: the live view's own home rate would send a second home
    buf = io.BytesIO()
    mcap = McapSink(Path("x.mcap"), stream=buf)
    buf.close = lambda: None  # type: ignore[method-assign]  # read it after the sink closes
    rec.replay(mcap)
    mcap.close()
    want: dict[str, list[tuple[int, Any]]] = {t: [] for t in TOPICS}
    for _s, ch, m in make_reader(io.BytesIO(buf.getvalue())).iter_messages():
        want[ch.topic].append((m.log_time, json.loads(m.data)))
    # The home channels at the log's rate too, so that the two outputs must match exactly.
    sink = _serve({t: PERIODS_S[t] for t in ("/homing/bearings/home", "/homing/scene/home")})
    client = RawClient(sink.server.port)
    try:
        _subscribed(sink, client)
        rec.replay(sink)
        got: dict[str, list[tuple[int, Any]]] = {t: [] for t in TOPICS}
        for _ in range(sink.messages):
            topic, ns, data = client.message()
            got[topic].append((ns, json.loads(data)))
    finally:
        client.close()
        sink.close()
    assert sink.messages == mcap.messages
    assert all(want[t] for t in TOPICS), [t for t in TOPICS if not want[t]]
    assert got == want


def test_with_no_subscriber_nothing_is_built() -> None:
    sink = _serve()
    try:
        _flight(0.5).replay(sink)
        assert sink.messages == 0 and sink.failed is None
    finally:
        sink.close()


def test_a_stuck_viewer_loses_messages_not_ticks() -> None:
    rec = _flight(1.0)
    ticks = [arg for kind, arg in rec.calls if kind == "tick"]
    sink = _serve({t: 0.0 for t in TOPICS})  # every channel on every tick: ~20 kB a tick
    stuck = RawClient(sink.server.port, rcvbuf=4096)
    try:
        _subscribed(sink, stuck)
        sink.header(rec.calls[0][1])
        t0 = float(ticks[0]["t"])
        for k in range(2000):  # far past the socket buffers and the 256-message queue
            sink.tick({**ticks[k % len(ticks)], "t": t0 + 0.02 * k})
        assert sink.failed is None and sink.messages >= 2000 * 10
        # The server still serves a viewer that reads (once it has seen its subscription).
        fresh = RawClient(sink.server.port)
        try:
            fresh.subscribe_all(len(TOPICS))
            fresh.sock.settimeout(0.1)
            topic = None
            for k in range(100):
                sink.tick({**ticks[0], "t": t0 + 100.0 + k})
                try:
                    topic = fresh.message()[0]
                    break
                except TimeoutError:
                    continue
            assert topic in TOPICS
        finally:
            fresh.close()
        # What the stuck viewer gets when it reads at last: fewer than were sent (the
        # oldest were dropped from its full queue, or it was disconnected).
        stuck.sock.settimeout(0.3)
        received = 0
        try:
            while True:
                stuck.message()
                received += 1
        except (TimeoutError, ConnectionError, OSError):
            pass
        assert received < sink.messages
    finally:
        stuck.close()
        sink.close()


def test_a_host_that_is_not_loopback_is_warned_about(monkeypatch: pytest.MonkeyPatch,
                                                     caplog: pytest.LogCaptureFixture) -> None:
    from companion.logs import live  # noqa: PLC0415

    class Fake:  # never binds: tests keep to 127.0.0.1
        def __init__(self, host: str, port: int, topics: Any, name: str, flag: str) -> None:
            self.url = f"ws://{host}:{port}"

        def stop(self) -> None:
            return None

    monkeypatch.setattr(live, "LiveServer", Fake)
    caplog.set_level("INFO", logger="homing.fly")
    live.serve("8765", "t").close()
    live.serve("192.0.2.7:8765", "t").close()
    said = [(r.levelname, r.getMessage()) for r in caplog.records]
    assert said[0][0] == "INFO" and "ws://127.0.0.1:8765" in said[0][1]
    assert said[1][0] == "WARNING" and "not loopback" in said[1][1]
    assert "anyone who reaches the port sees it" in said[1][1]
