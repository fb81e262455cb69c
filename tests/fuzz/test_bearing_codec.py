"""Fuzzing the Zenoh decoders (companion.protocol.bearing_codec): bearings and status.

Inputs: random bytes; JSON documents built on the wire schema (module docstring of the codec)
with random and awkward values; valid encoded messages mutated as documents (tests.fuzz.mutate)
and as bytes. Allowed outcomes: a BearingFrame (finite stamp, unit finite bearings, distinct ids,
at most 64, sigma in (0, pi]) or StatusMessage, or a one-line RemoteProtocolError.
"""

from __future__ import annotations

import math
from typing import Any

import msgspec
import numpy as np
from hypothesis import event, given
from hypothesis import strategies as st

from companion.core.types import BearingFrame, Detection
from companion.errors import RemoteProtocolError
from companion.protocol.bearing_codec import (
    MAX_DETECTIONS,
    StatusMessage,
    decode_bearings,
    decode_status,
    encode_bearings,
    encode_status,
)
from tests.fuzz.mutate import JUNK, mutated
from tests.fuzz.profile import fuzz

_UNIT = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).filter(
    lambda v: sum(c * c for c in v) > 1e-6).map(
    lambda v: [c / math.sqrt(sum(x * x for x in v)) for c in v])
_NUMBER = st.one_of(st.floats(), st.integers(), st.sampled_from([1e308, -1e308, 2**64, 10**30]))
_DETECTION = st.fixed_dictionaries(
    {"id": st.one_of(st.sampled_from(["A", "B", "C", ""]), st.text(max_size=5)),
     "bearing": st.one_of(_UNIT, st.lists(_NUMBER, max_size=4))},
    optional={"sigma_deg": st.one_of(st.floats(), st.none(), st.sampled_from([0.3, 180.0, 0.0])),
              "extra": JUNK})
WIRE_FRAME = st.fixed_dictionaries(
    {"stamp": st.one_of(st.floats(1.7e9, 1.8e9), _NUMBER),
     "frame": st.sampled_from(["ned", "camera", "NED", "body", ""]),
     "detections": st.lists(_DETECTION, max_size=6)},
    optional={"q_ned_camera": st.one_of(st.just([1.0, 0.0, 0.0, 0.0]),
                                        st.lists(_NUMBER, max_size=5)),
              "future_key": JUNK})
"""Documents of the bearings schema, valid and not."""

VALID = msgspec.json.decode(encode_bearings(BearingFrame(1.765e9, tuple(
    Detection(i, np.array(b) / np.linalg.norm(b), 0.005)
    for i, b in zip("ABC", ([0.3, -0.5, 0.8], [0.2, 0.5, 0.8], [-0.5, 0.05, 0.8]), strict=True))),
    "camera", np.array([0.7, 0.1, -0.1, 0.7]) / np.linalg.norm([0.7, 0.1, -0.1, 0.7])))
STATUS = msgspec.json.decode(encode_status(StatusMessage(
    1.765e9, "HOMING", ("A", "B"), 3.5, 0.02, (0.1, -0.2, 0.0), 12.0, {"loop_jitter_ms": 0.4})))


def _json(doc: Any) -> bytes:
    try:
        return msgspec.json.encode(doc)
    except (TypeError, ValueError, OverflowError, RecursionError, msgspec.EncodeError):
        return b"{"


@st.composite
def _byte_mutation(draw: st.DrawFn, base: bytes) -> bytes:
    data = bytearray(base)
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, max(0, len(data) - 1)))
        op = draw(st.sampled_from(["flip", "cut", "insert", "repeat"]))
        if op == "flip" and data:
            data[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "cut":
            del data[i:]
        elif op == "insert":
            data[i:i] = draw(st.one_of(st.binary(max_size=6), st.sampled_from(
                [b"NaN", b"Infinity", b"1e999", b"-", b"\xff\xfe", b'"\\ud800"', b"[" * 2000])))
        elif op == "repeat":
            data[i:i] = data[i:]
    return bytes(data)


def _payloads(valid: Any, schema: st.SearchStrategy[Any] | None) -> st.SearchStrategy[bytes]:
    options = [st.binary(max_size=400), mutated(valid).map(_json),
               _byte_mutation(msgspec.json.encode(valid)),
               st.builds(lambda n: b"[" * n + b"]" * n, st.sampled_from([10, 1000, 100_000])),
               st.builds(lambda n: b'{"stamp": 1, "frame": "ned", "detections": ['
                         + b",".join([b'{"id": "A", "bearing": [1, 0, 0]}'] * n) + b"]}",
                         st.sampled_from([64, 65, 2000]))]
    if schema is not None:
        options.append(schema.map(_json))
    return st.one_of(*options)


def _reject(exc: RemoteProtocolError) -> None:
    assert "\n" not in str(exc), str(exc)
    event("RemoteProtocolError")


@fuzz(300)
@given(_payloads(VALID, WIRE_FRAME))
def test_bearings_decoder_returns_a_valid_frame_or_a_remote_protocol_error(data: bytes) -> None:
    try:
        frame = decode_bearings(data)
    except RemoteProtocolError as exc:
        _reject(exc)
        return
    event("decoded")
    assert isinstance(frame, BearingFrame) and math.isfinite(frame.stamp_s)
    ids = [d.landmark_id for d in frame.detections]
    assert len(ids) == len(set(ids)) <= MAX_DETECTIONS and all(isinstance(i, str) and i
                                                              for i in ids)
    for d in frame.detections:
        assert d.bearing_ned.shape == (3,) and np.all(np.isfinite(d.bearing_ned))
        assert abs(float(np.linalg.norm(d.bearing_ned)) - 1.0) < 1e-9
        assert d.sigma_rad is None or 0.0 < d.sigma_rad <= math.pi + 1e-12


@fuzz(200)
@given(st.one_of(_payloads(STATUS, None), mutated(STATUS, max_mutations=4).map(_json)))
def test_status_decoder_returns_a_status_or_a_remote_protocol_error(data: bytes) -> None:
    try:
        status = decode_status(data)
    except RemoteProtocolError as exc:
        _reject(exc)
        return
    event("decoded")
    assert isinstance(status, StatusMessage) and isinstance(status.state, str)
    assert math.isfinite(status.stamp_s) and len(status.accel_cmd_ned_m_s2) == 3
    assert all(isinstance(v, str) for v in status.visible)
