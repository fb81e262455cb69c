"""MAVLink transports on real loopback sockets: UDP both ways, TCP reconnect, URL errors."""

from __future__ import annotations

import socket
import time

import pytest

from companion.errors import ConfigError
from companion.io.mavlink_link import load_signing_key
from companion.io.mavlink_transport import TcpTransport, UdpTransport, open_transport
from tests.conftest import free_port


def recv_for(tr: UdpTransport | TcpTransport, seconds: float = 1.0) -> list[bytes]:
    end = time.monotonic() + seconds
    got: list[bytes] = []
    while time.monotonic() < end and not got:
        got = tr.recv(time.monotonic())
        time.sleep(0.005)
    return got


def test_transport_udpout_binds_loopback_and_udpin_replies_to_it() -> None:
    port = free_port()
    server = open_transport(f"udpin:127.0.0.1:{port}")
    client = open_transport(f"udpout:127.0.0.1:{port}")
    assert isinstance(server, UdpTransport) and isinstance(client, UdpTransport)
    try:
        client.send(b"hello", 0.0)
        first = recv_for(server)
        server.send(b"world", 0.0)
        reply = recv_for(client)

        assert first == [b"hello"] and reply == [b"world"]
        assert client.sock.getsockname()[0] == "127.0.0.1"
        assert server.sock.getsockname() == ("127.0.0.1", port)
    finally:
        server.close()
        client.close()


def test_transport_udpout_without_a_listener_does_not_raise() -> None:
    client = open_transport(f"udpout:127.0.0.1:{free_port()}")
    try:
        client.send(b"x", 0.0)
        time.sleep(0.02)
        got = client.recv(0.0)
        client.send(b"y", 0.0)
    finally:
        client.close()

    assert got == []


def test_transport_tcp_client_reconnects_after_the_server_restarts() -> None:
    port = free_port(socket.SOCK_STREAM)
    client = open_transport(f"tcp:127.0.0.1:{port}")
    assert isinstance(client, TcpTransport)
    server = open_transport(f"tcpin:127.0.0.1:{port}")
    try:
        for _ in range(20):  # let the non-blocking connect finish
            client.recv(0.0)
            server.recv(0.0)
            time.sleep(0.005)
        client.send(b"one", 0.0)
        assert recv_for(server) == [b"one"]
        server.close()
        time.sleep(0.05)
        client.recv(1.0)  # sees the drop
        server = open_transport(f"tcpin:127.0.0.1:{port}")

        t = 10.0
        for _ in range(50):
            t += 0.1
            client.send(b"two", t)
            time.sleep(0.01)
            if server.recv(t):
                break
        else:
            pytest.fail("client did not reconnect")
    finally:
        client.close()
        server.close()

    assert client.errors >= 1


@pytest.mark.parametrize("url", ["udpout:127.0.0.1", "udpin:127.0.0.1:notaport", "bogus:1:2",
                                 "udpbcast:127.0.0.1:14550", "/dev/ttyS0,fast"])
def test_transport_bad_url_is_config_error(url: str) -> None:
    with pytest.raises(ConfigError):
        open_transport(url)


def test_transport_port_in_use_is_config_error() -> None:
    port = free_port()
    first = open_transport(f"udpin:127.0.0.1:{port}")
    try:
        with pytest.raises(ConfigError):
            open_transport(f"udpin:127.0.0.1:{port}")
    finally:
        first.close()


def test_signing_key_file_raw_hex_and_bad(tmp_path: pytest.TempPathFactory) -> None:
    raw = tmp_path / "raw.key"  # type: ignore[operator]
    raw.write_bytes(bytes(range(32)))
    hexed = tmp_path / "hex.key"  # type: ignore[operator]
    hexed.write_text(bytes(range(32)).hex() + "\n")
    bad = tmp_path / "bad.key"  # type: ignore[operator]
    bad.write_bytes(b"short")

    assert load_signing_key(raw) == bytes(range(32))
    assert load_signing_key(hexed) == bytes(range(32))
    with pytest.raises(ConfigError):
        load_signing_key(bad)
