"""A bare Foxglove WebSocket client on a plain socket (RFC 6455 framing by hand), for the unit
tests of the live view: it can subscribe and then stop reading, as a stuck viewer does. The
independent client is @foxglove/ws-protocol's (tests/integration/test_live_ws_client.py)."""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
from typing import Any


class RawClient:
    def __init__(self, port: int, rcvbuf: int | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        if rcvbuf is not None:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        self.sock.settimeout(10.0)
        self.sock.connect(("127.0.0.1", port))
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                           "Sec-WebSocket-Version: 13\r\n"
                           "Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n").encode())
        self._buf = b""
        while b"\r\n\r\n" not in self._buf:
            self._buf += self._recv()
        head, self._buf = self._buf.split(b"\r\n\r\n", 1)
        assert head.startswith(b"HTTP/1.1 101"), head
        self.channels: dict[str, int] = {}  # topic -> channel id
        self.subs: dict[int, str] = {}  # subscription id -> topic

    def _recv(self) -> bytes:
        data = self.sock.recv(65536)
        if not data:
            raise ConnectionError("closed")
        return data

    def _need(self, n: int) -> None:
        while len(self._buf) < n:
            self._buf += self._recv()

    def frame(self) -> tuple[int, bytes]:
        """The next frame: (opcode, payload)."""
        self._need(2)
        op, ln = self._buf[0] & 0x0F, self._buf[1] & 0x7F
        at = 2
        if ln == 126:
            self._need(4)
            ln, at = struct.unpack(">H", self._buf[2:4])[0], 4
        elif ln == 127:
            self._need(10)
            ln, at = struct.unpack(">Q", self._buf[2:10])[0], 10
        self._need(at + ln)
        payload, self._buf = self._buf[at:at + ln], self._buf[at + ln:]
        return op, payload

    def send_json(self, obj: dict[str, Any]) -> None:
        data = json.dumps(obj).encode()
        mask = os.urandom(4)
        n = len(data)
        head = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else
                                bytes([0x80 | 126]) + struct.pack(">H", n))
        self.sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def subscribe_all(self, expected: int) -> None:
        """Read until ``expected`` channels are advertised, then subscribe to each."""
        while len(self.channels) < expected:
            op, payload = self.frame()
            if op == 1:
                msg = json.loads(payload)
                if msg.get("op") == "advertise":
                    self.channels.update({c["topic"]: c["id"] for c in msg["channels"]})
        subs = [{"id": i, "channelId": cid} for i, cid in enumerate(self.channels.values())]
        self.subs = dict(zip(range(len(subs)), self.channels, strict=True))
        self.send_json({"op": "subscribe", "subscriptions": subs})

    def message(self) -> tuple[str, int, bytes]:
        """The next message data: (topic, log time ns, payload)."""
        while True:
            op, payload = self.frame()
            if op == 2 and payload[:1] == b"\x01":
                sub, ns = struct.unpack("<IQ", payload[1:13])
                return self.subs[sub], ns, payload[13:]
            if op == 8:
                raise ConnectionError("closed by the server")

    def close(self) -> None:
        self.sock.close()
