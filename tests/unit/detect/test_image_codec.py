"""The image message codec: round trips, validation, and nothing but RemoteProtocolError on garbage."""

from __future__ import annotations

import contextlib
import json
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.detect.image_codec import decode_image, encode_image
from companion.errors import LocalProtocolError, RemoteProtocolError


def test_mono_round_trip_with_truth() -> None:
    img = np.random.default_rng(0).integers(0, 256, (48, 64), dtype=np.uint8)
    q = np.array([0.5, 0.5, 0.5, 0.5])
    msg = decode_image(encode_image(img, 12.5, seq=7, q_ned_camera=q, position_m=[1, 2, -3]))
    assert msg.stamp_s == 12.5 and msg.seq == 7 and msg.encoding == "mono8"
    assert np.array_equal(msg.image, img)
    assert msg.q_ned_camera is not None and np.allclose(msg.q_ned_camera, q)
    assert msg.position_m is not None and np.allclose(msg.position_m, [1, 2, -3])


def test_bgr_and_jpeg_round_trip() -> None:
    img = np.zeros((40, 60, 3), np.uint8)
    img[10:30, 20:40] = (200, 100, 50)
    assert np.array_equal(decode_image(encode_image(img, 1.0, encoding="bgr8")).image, img)
    grey = np.full((40, 60), 90, np.uint8)
    grey[10:30, 20:40] = 220
    back = decode_image(encode_image(grey, 1.0, encoding="jpeg", jpeg_quality=95)).image
    assert back.shape == (40, 60) and np.abs(back.astype(int) - grey).mean() < 3


def header(**kw: object) -> bytes:
    h = {"stamp": 1.0, "encoding": "mono8", "width": 4, "height": 2, **kw}
    b = json.dumps(h).encode()
    return struct.pack(">I", len(b)) + b


@pytest.mark.parametrize(("payload", "needle"), [
    (b"\x00\x01", "shorter"),
    (struct.pack(">I", 9000) + b"{}", "header length"),
    (header() + bytes(7), "needs 8 bytes"),
    (header(encoding="rgb16") + bytes(8), "bad image header"),
    (header(width=0) + b"", "bad image header"),
    (header(encoding="jpeg") + b"not a jpeg", "does not decode"),
    (header(truth={"q_ned_camera": [2, 0, 0, 0]}) + bytes(8), "not unit"),
    (header(stamp=float("nan")).replace(b"NaN", b"1e999") + bytes(8), "bad image header"),
])
def test_bad_payloads_are_refused(payload: bytes, needle: str) -> None:
    with pytest.raises(RemoteProtocolError, match=needle):
        decode_image(payload)


def test_jpeg_of_another_size_than_the_header_is_refused() -> None:
    good = encode_image(np.zeros((20, 30), np.uint8), 1.0, encoding="jpeg")
    n = struct.unpack(">I", good[:4])[0]
    h = json.loads(good[4:4 + n])
    h["width"] = 31
    b = json.dumps(h).encode()
    with pytest.raises(RemoteProtocolError, match="header says"):
        decode_image(struct.pack(">I", len(b)) + b + good[4 + n:])


def test_encoder_refuses_what_it_cannot_send() -> None:
    with pytest.raises(LocalProtocolError):
        encode_image(np.zeros((4, 4), np.float32), 1.0)
    with pytest.raises(LocalProtocolError):
        encode_image(np.zeros((4, 4, 3), np.uint8), 1.0, encoding="mono8")
    with pytest.raises(LocalProtocolError):
        encode_image(np.zeros((4, 4), np.uint8), float("inf"))


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_random_bytes_raise_only_remote_protocol_error(data: bytes) -> None:
    with contextlib.suppress(RemoteProtocolError):
        decode_image(data)
