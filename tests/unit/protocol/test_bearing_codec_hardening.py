"""Regressions from the fuzzing of the Zenoh decoders (tests/fuzz/test_bearing_codec.py, the
10,000-example profile, 2026-12-24)."""

from __future__ import annotations

import math

import pytest

from companion.errors import RemoteProtocolError
from companion.protocol.bearing_codec import decode_bearings, decode_status

DEEP = b"[" * 3000 + b"]" * 3000  # 6 kB, far under the 64 KiB limit


def test_deep_nesting_under_an_unknown_key_is_a_protocol_error_not_a_recursion_error() -> None:
    # Unknown keys are ignored, but msgspec recursed into the value to skip it.
    payload = b'{"stamp": 1.0, "frame": "ned", "future_key": ' + DEEP + b', "detections": []}'
    with pytest.raises(RemoteProtocolError, match="nested too deeply"):
        decode_bearings(payload)


@pytest.mark.parametrize("payload", [DEEP, b'{"stamp": 1, "x": ' + DEEP + b"}"])
def test_a_deeply_nested_status_is_a_protocol_error_not_a_recursion_error(payload: bytes) -> None:
    with pytest.raises(RemoteProtocolError, match="nested too deeply"):
        decode_status(payload)


def test_a_denormal_sigma_does_not_underflow_to_a_zero_variance() -> None:
    # sigma_deg 1e-322 is positive (valid) but became sigma_rad 0.0: a measurement of zero
    # variance for the tracker.
    frame = decode_bearings(b'{"stamp": 1.0, "frame": "ned", "detections": '
                            b'[{"id": "A", "bearing": [0, 0, 1], "sigma_deg": 1e-322}]}')
    sigma = frame.detections[0].sigma_rad
    assert sigma is not None and sigma > 0.0 and (sigma * sigma) > 0.0
    assert sigma == pytest.approx(math.radians(1e-6))
