"""``homing demo --foxglove 127.0.0.1:PORT`` read by @foxglove/ws-protocol's FoxgloveClient (a
client nobody here wrote): the companion's server at PORT advertises exactly the flight log's
channels with their schema names, the simulator's at PORT+1 the truth's, and messages arrive
on every one of them (counts, not rates). Every process is ended by the test."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from companion.logs import truth
from companion.logs.mcap_sink import TOPICS
from tests.conftest import REPO
from tests.integration.ws_client import installed_client, result, start_subscriber, wait_listening

pytestmark = [pytest.mark.slow, pytest.mark.timeout(120)]


def _two_free_ports() -> int:
    """A TCP port P on 127.0.0.1 with P + 1 free too (right now)."""
    for _ in range(50):
        with socket.socket() as a:
            a.bind(("127.0.0.1", 0))
            port: int = a.getsockname()[1]
            with socket.socket() as b:
                try:
                    b.bind(("127.0.0.1", port + 1))
                except OSError:
                    continue
            return port
    raise RuntimeError("no two adjacent free ports")


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """SIGINT: the demo stops the companion and the simulator itself; if it does not end,
    its whole process group (it was started in a session of its own) is killed."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(40)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)


def test_ws_protocol_client_reads_every_channel_of_a_live_demo(tmp_path: Path) -> None:
    client = installed_client()
    port = _two_free_ports()
    err = (tmp_path / "demo.err").open("wb")
    demo = subprocess.Popen([sys.executable, "-m", "companion.cli", "demo", "--out", str(tmp_path),
                             "--set", "start=[2.0,1.5,-20.0]", "--foxglove", f"127.0.0.1:{port}"],
                            cwd=REPO, stdout=subprocess.DEVNULL, stderr=err,
                            stdin=subprocess.DEVNULL, start_new_session=True)
    subscribers: list[subprocess.Popen[str]] = []
    try:
        assert wait_listening(port, 60, lambda: demo.poll() is None), \
            (tmp_path / "fly.stderr.txt").read_text()
        subscribers.append(start_subscriber(client, port, 40, 1))
        assert wait_listening(port + 1, 60, lambda: demo.poll() is None), \
            (tmp_path / "sim.stderr.txt").read_text()
        subscribers.append(start_subscriber(client, port + 1, 30, 1))
        flight, sim = (result(p, 45) for p in subscribers)
    finally:
        for p in subscribers:
            if p.poll() is None:
                p.kill()
                p.wait(5)
        _stop(demo)
        err.close()
    assert not flight["errors"] and not sim["errors"], (flight["errors"], sim["errors"])
    assert flight["server"]["name"] == "homing fly"
    assert flight["subprotocol"] == sim["subprotocol"] == "foxglove.sdk.v1"
    assert {t: c["schema"] for t, c in flight["channels"].items()} == TOPICS
    assert {t: c["schema"] for t, c in sim["channels"].items()} == truth.TOPICS
    for report in (flight, sim):
        assert report["why"] == "enough", report  # every channel had a message
        for topic, c in report["channels"].items():
            assert c["encoding"] == "json" and c["schemaEncoding"] == "jsonschema", topic
            assert c["n"] >= 1 and c["json"] == c["n"], (topic, c)
