"""Bearing and status codec (CONTRACT section 5): every rejection kind, rotation, fuzzing."""

from __future__ import annotations

import contextlib
import json
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.core.types import BearingFrame, Detection
from companion.errors import LocalProtocolError, RemoteProtocolError
from companion.protocol.bearing_codec import (
    MAX_PAYLOAD_BYTES,
    StatusMessage,
    decode_bearings,
    decode_status,
    encode_bearings,
    encode_status,
    quaternion_matrix,
)


def good_message(**over: Any) -> dict[str, Any]:
    msg: dict[str, Any] = {
        "stamp": 1765540000.123,
        "frame": "ned",
        "detections": [
            {"id": "A", "bearing": [0.0, 0.6, 0.8]},
            {"id": "B", "bearing": [1.0, 0.0, 0.0], "sigma_deg": 0.3},
        ],
    }
    msg.update(over)
    return msg


def raw(msg: Any) -> bytes:
    return json.dumps(msg).encode()


def test_decode_bearings_good_ned_frame() -> None:
    frame = decode_bearings(raw(good_message()))

    assert frame.stamp_s == 1765540000.123
    assert [d.landmark_id for d in frame.detections] == ["A", "B"]
    np.testing.assert_allclose(frame.detections[0].bearing_ned, [0.0, 0.6, 0.8])
    assert frame.detections[0].sigma_rad is None
    assert frame.detections[1].sigma_rad == pytest.approx(math.radians(0.3))


def test_decode_bearings_normalises_within_tolerance() -> None:
    msg = good_message(detections=[{"id": "A", "bearing": [0.0, 0.0, 1.04]}])

    frame = decode_bearings(raw(msg))

    np.testing.assert_allclose(frame.detections[0].bearing_ned, [0.0, 0.0, 1.0])


def test_decode_bearings_empty_detections_accepted() -> None:
    frame = decode_bearings(raw(good_message(detections=[])))

    assert frame.detections == ()


def test_decode_bearings_ignores_unlisted_keys() -> None:
    frame = decode_bearings(raw(good_message(seq=12)))

    assert len(frame.detections) == 2


def test_decode_bearings_camera_frame_rotated_into_ned() -> None:
    # A level camera looking north: optical z (forward) is north, x (right) is
    # east, y (down in the image) is down. R = [[0,0,1],[1,0,0],[0,1,0]], whose
    # quaternion is [0.5, 0.5, 0.5, 0.5].
    msg = good_message(
        frame="camera",
        q_ned_camera=[0.5, 0.5, 0.5, 0.5],
        detections=[
            {"id": "fwd", "bearing": [0.0, 0.0, 1.0]},
            {"id": "right", "bearing": [1.0, 0.0, 0.0]},
            {"id": "down", "bearing": [0.0, 1.0, 0.0]},
        ],
    )

    frame = decode_bearings(raw(msg))

    got = {d.landmark_id: d.bearing_ned for d in frame.detections}
    np.testing.assert_allclose(got["fwd"], [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(got["right"], [0.0, 1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(got["down"], [0.0, 0.0, 1.0], atol=1e-12)


def test_quaternion_matrix_yaw_90_maps_north_to_east() -> None:
    q = np.array([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)])

    r = quaternion_matrix(q)

    np.testing.assert_allclose(r @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)


def test_encode_bearings_camera_round_trip_returns_ned() -> None:
    rng = np.random.default_rng(3)
    rows = rng.normal(size=(5, 3))
    rows /= np.linalg.norm(rows, axis=1, keepdims=True)
    frame = BearingFrame(10.0, tuple(Detection(f"L{i}", r) for i, r in enumerate(rows)))
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)

    payload = encode_bearings(frame, "camera", q)
    back = decode_bearings(payload)

    assert json.loads(payload)["frame"] == "camera"
    on_wire = np.array([d["bearing"] for d in json.loads(payload)["detections"]])
    assert not np.allclose(on_wire, rows)
    np.testing.assert_allclose(np.array([d.bearing_ned for d in back.detections]), rows, atol=1e-12)


BAD_MESSAGES: dict[str, Any] = {
    "not_object": [1, 2, 3],
    "missing_stamp": {k: v for k, v in good_message().items() if k != "stamp"},
    "stamp_string": good_message(stamp="now"),
    "stamp_null": good_message(stamp=None),
    "stamp_bool": good_message(stamp=True),
    "unknown_frame": good_message(frame="enu"),
    "frame_missing": {k: v for k, v in good_message().items() if k != "frame"},
    "detections_not_list": good_message(detections={"id": "A"}),
    "id_not_string": good_message(detections=[{"id": 7, "bearing": [1, 0, 0]}]),
    "id_empty": good_message(detections=[{"id": "", "bearing": [1, 0, 0]}]),
    "bearing_two_numbers": good_message(detections=[{"id": "A", "bearing": [1, 0]}]),
    "bearing_four_numbers": good_message(detections=[{"id": "A", "bearing": [1, 0, 0, 0]}]),
    "bearing_string": good_message(detections=[{"id": "A", "bearing": ["1", 0, 0]}]),
    "bearing_too_long": good_message(detections=[{"id": "A", "bearing": [1.2, 0, 0]}]),
    "bearing_too_short": good_message(detections=[{"id": "A", "bearing": [0.9, 0, 0]}]),
    "bearing_zero": good_message(detections=[{"id": "A", "bearing": [0, 0, 0]}]),
    "bearing_missing": good_message(detections=[{"id": "A"}]),
    "sigma_negative": good_message(detections=[{"id": "A", "bearing": [1, 0, 0], "sigma_deg": -1}]),
    "duplicate_id": good_message(
        detections=[{"id": "A", "bearing": [1, 0, 0]}, {"id": "A", "bearing": [0, 1, 0]}]
    ),
    "too_many": good_message(
        detections=[{"id": f"L{i}", "bearing": [1, 0, 0]} for i in range(65)]
    ),
    "camera_without_q": good_message(frame="camera"),
    "camera_q_not_unit": good_message(frame="camera", q_ned_camera=[0.5, 0, 0, 0]),
    "camera_q_three": good_message(frame="camera", q_ned_camera=[1, 0, 0]),
}


@pytest.mark.parametrize("kind", sorted(BAD_MESSAGES))
def test_decode_bearings_rejects_bad_message(kind: str) -> None:
    payload = raw(BAD_MESSAGES[kind])

    with pytest.raises(RemoteProtocolError):
        decode_bearings(payload)


RAW_BAD: dict[str, bytes] = {
    "not_json": b"hello",
    "empty": b"",
    "truncated": raw(good_message())[:-5],
    "non_utf8": raw(good_message()).replace(b'"A"', b'"\xff\xfe"'),
    "nan_literal": raw(good_message()).replace(b"1765540000.123", b"NaN"),
    "infinite_stamp": raw(good_message()).replace(b"1765540000.123", b"1e999"),
    "infinite_component": raw(good_message()).replace(b"0.6", b"-1e999"),
    "oversized": raw(good_message(pad="x" * MAX_PAYLOAD_BYTES)),
}


@pytest.mark.parametrize("kind", sorted(RAW_BAD))
def test_decode_bearings_rejects_bad_bytes(kind: str) -> None:
    with pytest.raises(RemoteProtocolError):
        decode_bearings(RAW_BAD[kind])


def test_decode_bearings_rejects_non_bytes() -> None:
    with pytest.raises(RemoteProtocolError):
        decode_bearings("{}")  # type: ignore[arg-type]


def test_decode_bearings_accepts_64_detections() -> None:
    msg = good_message(detections=[{"id": f"L{i}", "bearing": [0, 0, 1]} for i in range(64)])

    assert len(decode_bearings(raw(msg)).detections) == 64


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=512))
def test_decode_bearings_random_bytes_only_remote_error(data: bytes) -> None:
    with contextlib.suppress(RemoteProtocolError):
        decode_bearings(data)


JSON = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=5),
    lambda kids: st.lists(kids, max_size=4)
    | st.dictionaries(st.text(max_size=5), kids, max_size=4),
    max_leaves=20,
)


def detection_like() -> st.SearchStrategy[dict[str, Any]]:
    number = st.floats(allow_nan=False, allow_infinity=False) | st.integers(-3, 3)
    return st.fixed_dictionaries(
        {"id": st.text(max_size=3) | st.integers(), "bearing": st.lists(number, max_size=4)},
        optional={"sigma_deg": JSON},
    )


@settings(max_examples=300, deadline=None)
@given(
    st.fixed_dictionaries(
        {"stamp": JSON, "frame": st.sampled_from(["ned", "camera", "x"]) | JSON,
         "detections": st.lists(detection_like(), max_size=4) | JSON},
        optional={"q_ned_camera": st.lists(st.floats(-1.1, 1.1), max_size=5) | JSON},
    )
    | JSON
)
def test_decode_bearings_random_json_only_remote_error(msg: Any) -> None:
    payload = json.dumps(msg).encode()  # Python writes NaN / Infinity: also garbage.
    try:
        frame = decode_bearings(payload)
    except RemoteProtocolError:
        return
    for det in frame.detections:
        assert abs(float(np.linalg.norm(det.bearing_ned)) - 1.0) < 1e-9


@pytest.mark.parametrize(
    "frame",
    [
        BearingFrame(math.nan, ()),
        BearingFrame(1.0, (Detection("A", np.array([1.0, 0, 0])),) * 2),
        BearingFrame(1.0, (Detection("A", np.array([2.0, 0, 0])),)),
        BearingFrame(1.0, (Detection("A", np.array([1.0, 0])),)),
        BearingFrame(1.0, (Detection("A", np.array([math.inf, 0, 0])),)),
    ],
)
def test_encode_bearings_rejects_invalid_frame(frame: BearingFrame) -> None:
    with pytest.raises(LocalProtocolError):
        encode_bearings(frame)


def test_encode_bearings_rejects_unknown_kind_and_missing_q() -> None:
    frame = BearingFrame(1.0, ())

    with pytest.raises(LocalProtocolError):
        encode_bearings(frame, "enu")  # type: ignore[arg-type]
    with pytest.raises(LocalProtocolError):
        encode_bearings(frame, "camera")


def sample_status(**extra: Any) -> StatusMessage:
    return StatusMessage(
        stamp_s=12.5,
        state="HOMING",
        visible=("A", "C"),
        angle_to_home_deg=3.25,
        delta_min=-0.01,
        accel_cmd_ned_m_s2=(0.5, -1.0, 0.0),
        fov_margin_deg=None,
        extra=extra,
    )


def test_status_round_trip_keeps_extra_keys() -> None:
    status = sample_status(loop_jitter_ms=0.8)

    back = decode_status(encode_status(status))

    assert back == status
    assert json.loads(encode_status(status))["accel_cmd"] == [0.5, -1.0, 0.0]


def test_encode_status_writes_nan_as_null() -> None:
    status = StatusMessage(1.0, "WAIT", (), math.nan, None, (0.0, 0.0, 0.0), math.inf)

    msg = json.loads(encode_status(status))

    assert msg["angle_to_home_deg"] is None and msg["fov_margin_deg"] is None


def test_encode_status_rejects_extra_key_clash() -> None:
    with pytest.raises(LocalProtocolError):
        encode_status(sample_status(stamp=3))


@pytest.mark.parametrize(
    "payload",
    [b"[]", b"nope", b'{"stamp": 1}', raw({**json.loads(encode_status(sample_status())),
                                          "accel_cmd": [1, 2]})],
)
def test_decode_status_rejects_bad_message(payload: bytes) -> None:
    with pytest.raises(RemoteProtocolError):
        decode_status(payload)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=256) | JSON.map(lambda v: json.dumps(v).encode()))
def test_decode_status_random_input_only_remote_error(data: bytes) -> None:
    with contextlib.suppress(RemoteProtocolError):
        decode_status(data)


# --- Rules the mutation run (tests/mutation) found unguarded: each rejection names its rule,
# the limits are inclusive, and the encoder's defaults and optional fields are written.


@pytest.mark.parametrize("kind", [bytearray, memoryview])
def test_decode_accepts_bytearray_and_memoryview(kind: type) -> None:
    payload = kind(raw(good_message()))

    frame = decode_bearings(payload)
    status = decode_status(kind(encode_status(sample_status())))

    assert [d.landmark_id for d in frame.detections] == ["A", "B"]
    assert status == sample_status()


REASONS: dict[str, tuple[Any, str]] = {
    # The message of the rule that must reject it (a message rejected by another rule, or for
    # no stated reason, is a different program).
    "duplicate_id": (BAD_MESSAGES["duplicate_id"], r"^duplicate detection id 'A'$"),
    "bearing_too_long": (good_message(detections=[{"id": "A", "bearing": [0.9, 0.9, 0.0]}]),
                         r"^bearing of 'A' has norm 1\.273, outside 1 \+- 0\.05$"),
    "camera_without_q": (BAD_MESSAGES["camera_without_q"],
                         r"^frame 'camera' needs q_ned_camera \[w, x, y, z\]$"),
    "camera_q_not_unit": (BAD_MESSAGES["camera_q_not_unit"],
                          r"^q_ned_camera must be a unit quaternion \(norm within 1 \+- 0\.05\), "
                          r"norm 0\.500$"),
    "id_empty": (BAD_MESSAGES["id_empty"], r"^bad bearings message: .*\$\.detections\[0\]\.id"),
}


@pytest.mark.parametrize("kind", sorted(REASONS))
def test_decode_bearings_rejection_names_its_rule(kind: str) -> None:
    msg, reason = REASONS[kind]

    with pytest.raises(RemoteProtocolError, match=reason):
        decode_bearings(raw(msg))


def test_decode_rejections_of_size_and_type_name_their_rule() -> None:
    big = raw(good_message(pad="x" * MAX_PAYLOAD_BYTES))

    with pytest.raises(RemoteProtocolError, match=rf"^payload of {len(big)} bytes exceeds 65536$"):
        decode_bearings(big)
    with pytest.raises(RemoteProtocolError, match=rf"^payload of {len(big)} bytes exceeds 65536$"):
        decode_status(big)
    with pytest.raises(RemoteProtocolError, match=r"^payload must be bytes, got str$"):
        decode_bearings("{}")  # type: ignore[arg-type]
    with pytest.raises(RemoteProtocolError, match=r"^status must be a JSON object$"):
        decode_status(b"[1]")
    with pytest.raises(RemoteProtocolError, match=r"^bad status message: .*stamp"):
        decode_status(b'{"stamp": "x"}')


def padded(msg: dict[str, Any], size: int) -> bytes:
    """``msg`` with an ignored key padded so the payload is exactly ``size`` bytes."""
    base = len(raw({**msg, "pad": ""}))
    out = raw({**msg, "pad": "x" * (size - base)})
    assert len(out) == size
    return out


def test_payload_of_exactly_64_kib_is_accepted_and_one_byte_more_is_not() -> None:
    at_limit = padded(good_message(), MAX_PAYLOAD_BYTES)
    status = json.loads(encode_status(sample_status()))

    assert len(decode_bearings(at_limit).detections) == 2
    assert decode_status(padded(status, MAX_PAYLOAD_BYTES)).extra["pad"].startswith("x")
    with pytest.raises(RemoteProtocolError):
        decode_bearings(padded(good_message(), MAX_PAYLOAD_BYTES + 1))
    with pytest.raises(RemoteProtocolError):
        decode_status(padded(status, MAX_PAYLOAD_BYTES + 1))


def test_decode_bearings_normalises_every_component() -> None:
    msg = good_message(detections=[{"id": "A", "bearing": [0.48 * 1.04, 0.6 * 1.04, 0.64 * 1.04]}])

    frame = decode_bearings(raw(msg))

    np.testing.assert_allclose(frame.detections[0].bearing_ned, [0.48, 0.6, 0.64], atol=1e-12)


def test_decode_bearings_camera_frame_normalises_the_quaternion() -> None:
    # The level north-looking camera of the test above, its quaternion 4 % too long: still
    # a rotation (forward is north, exactly unit), not a rotation scaled by 1.04^2.
    msg = good_message(frame="camera", q_ned_camera=[0.52, 0.52, 0.52, 0.52],
                       detections=[{"id": "fwd", "bearing": [0.0, 0.0, 1.0]},
                                   {"id": "right", "bearing": [1.0, 0.0, 0.0]}])

    frame = decode_bearings(raw(msg))

    np.testing.assert_allclose(frame.detections[0].bearing_ned, [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(frame.detections[1].bearing_ned, [0.0, 1.0, 0.0], atol=1e-12)


def test_decoded_bearings_are_read_only() -> None:
    frame = decode_bearings(raw(good_message()))

    with pytest.raises(ValueError, match="read-only"):
        frame.detections[0].bearing_ned[0] = 1.0


def test_encode_bearings_default_is_the_ned_frame_with_sigma_in_degrees() -> None:
    frame = BearingFrame(5.5, (Detection("A", np.array([0.0, 0.6, 0.8])),
                               Detection("B", np.array([1.0, 0.0, 0.0]), math.radians(0.3))))

    msg = json.loads(encode_bearings(frame))

    assert msg["stamp"] == 5.5 and msg["frame"] == "ned" and "q_ned_camera" not in msg
    assert msg["detections"] == [{"id": "A", "bearing": [0.0, 0.6, 0.8]},
                                 {"id": "B", "bearing": [1.0, 0.0, 0.0],
                                  "sigma_deg": pytest.approx(0.3)}]


@pytest.mark.parametrize("kind", ["ned", "camera"])
def test_encode_bearings_of_an_empty_frame(kind: str) -> None:
    q = np.array([0.5, 0.5, 0.5, 0.5])

    msg = json.loads(encode_bearings(BearingFrame(1.0, ()), kind, q))  # type: ignore[arg-type]

    assert msg["detections"] == [] and msg["frame"] == kind


def test_encode_bearings_takes_64_detections_and_an_int_quaternion() -> None:
    frame = BearingFrame(1.0, tuple(Detection(f"L{i}", np.array([0.0, 0.0, 1.0]))
                                    for i in range(64)))

    msg = json.loads(encode_bearings(frame, "camera", np.array([1, 0, 0, 0])))

    assert len(msg["detections"]) == 64 and msg["q_ned_camera"] == [1.0, 0.0, 0.0, 0.0]


def encoded_size(id_len: int) -> int:
    dets = tuple(Detection(f"{i:02d}" + "x" * (id_len - 2 if i == 0 else 0),
                           np.array([0.0, 0.0, 1.0])) for i in range(64))
    return len(encode_bearings(BearingFrame(1.0, dets)))


def test_encoded_frame_of_exactly_64_kib_is_accepted() -> None:
    # 64 detections; the first id is padded until the payload is 65536 bytes.
    id_len = 2 + MAX_PAYLOAD_BYTES - encoded_size(2)
    assert encoded_size(id_len) == MAX_PAYLOAD_BYTES
    with pytest.raises(LocalProtocolError, match=r"^encoded frame is 65537 bytes, over 65536$"):
        encoded_size(id_len + 1)


ENCODE_REASONS: list[tuple[BearingFrame, str, Any, str]] = [
    (BearingFrame(math.inf, ()), "ned", None, r"^stamp must be finite$"),
    (BearingFrame(1.0, (Detection("L", np.array([1.0, 0, 0])),) * 65), "ned", None,
     r"^at most 64 detections per frame$"),
    (BearingFrame(1.0, (Detection("", np.array([1.0, 0, 0])),)), "ned", None,
     r"^detection ids must be distinct non-empty strings$"),
    (BearingFrame(1.0, (Detection(7, np.array([1.0, 0, 0])),)), "ned", None,  # type: ignore[arg-type]
     r"^detection ids must be distinct non-empty strings$"),
    (BearingFrame(1.0, (Detection("A", np.array([1.0, 0])),)), "ned", None,
     r"^bearings must be 3-vectors$"),
    (BearingFrame(1.0, (Detection("A", np.array([math.nan, 0, 0])),)), "ned", None,
     r"^bearings must be finite$"),
    (BearingFrame(1.0, (Detection("A", np.array([0.9, 0, 0])),)), "ned", None,
     r"^bearings must be unit vectors \(norm within 1 \+- 0\.05\)$"),
    (BearingFrame(1.0, ()), "camera", None, r"^frame 'camera' needs q_ned_camera$"),
    (BearingFrame(1.0, ()), "camera", np.array([1.0, 0.0, 0.0]),
     r"^q_ned_camera must be 4 finite numbers \[w, x, y, z\]$"),
    (BearingFrame(1.0, ()), "camera", np.array([math.nan, 0.0, 0.0, 0.0]),
     r"^q_ned_camera must be 4 finite numbers \[w, x, y, z\]$"),
    (BearingFrame(1.0, ()), "camera", np.array([0.5, 0.0, 0.0, 0.0]),
     r"^q_ned_camera must be a unit quaternion"),
    (BearingFrame(1.0, ()), "enu", None, r"^unknown frame kind 'enu'; use 'ned' or 'camera'$"),
]


@pytest.mark.parametrize(("frame", "kind", "q", "reason"), ENCODE_REASONS)
def test_encode_bearings_rejection_names_its_rule(frame: BearingFrame, kind: str, q: Any,
                                                  reason: str) -> None:
    with pytest.raises(LocalProtocolError, match=reason):
        encode_bearings(frame, kind, q)  # type: ignore[arg-type]


def test_status_round_trip_with_every_optional_number_set() -> None:
    status = StatusMessage(7.0, "HOMING", ("A",), 1.5, 0.02, (0.0, 1.0, -1.0), 12.25)

    back = decode_status(encode_status(status))

    assert back.fov_margin_deg == 12.25 and back == status


def test_encode_status_writes_a_non_finite_acceleration_as_zero() -> None:
    status = StatusMessage(1.0, "HOLD", (), None, None, (math.nan, math.inf, 1.5), None)

    assert json.loads(encode_status(status))["accel_cmd"] == [0.0, 0.0, 1.5]


def test_encode_status_rejections_name_their_rule() -> None:
    with pytest.raises(LocalProtocolError,
                       match=r"^status extra keys collide with contract keys: \['stamp'\]$"):
        encode_status(sample_status(stamp=3))
    with pytest.raises(LocalProtocolError, match=r"^status not encodable: "):
        encode_status(sample_status(blob=object()))
