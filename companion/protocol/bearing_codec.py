"""Bearings and status on Zenoh (docs/interfaces.md): bytes <-> core types, sans-IO.

Wire format of the bearings key (``zenoh.bearings_key``, UTF-8 JSON)::

    {"stamp": 1765540000.123, "frame": "ned",
     "detections": [{"id": "A", "bearing": [0.35, -0.52, 0.78]},
                    {"id": "B", "bearing": [0.30, 0.60, 0.74], "sigma_deg": 0.3}]}

- ``stamp``: capture time, UNIX seconds, finite.
- ``frame``: ``ned`` (bearings level and north-aligned) or ``camera`` (optical
  frame: x right, y down, z forward) with ``q_ned_camera`` = [w, x, y, z], the
  unit quaternion (norm within 1 +- 0.05, then normalised) rotating optical
  vectors into NED: b_ned = R(q) b_cam.
- ``detections``: at most 64, distinct non-empty string ids; ``bearing`` three
  finite numbers of norm within 1 +- 0.05 (normalised on decode);
  ``sigma_deg`` optional, positive, <= 180 (below 1e-6 taken as 1e-6: a smaller one
  underflows to a zero variance).
- the whole payload is at most 64 KiB. Keys not listed are ignored (a newer
  pipeline may add some); a listed key that breaks its rule rejects the message.

The status key (``zenoh.status_key``) carries :class:`StatusMessage`.

Following h11, a decoder returns a value or raises
:class:`~companion.errors.RemoteProtocolError` (the peer sent garbage) and
nothing else; an encoder given something invalid raises
:class:`~companion.errors.LocalProtocolError` (our bug). Types and ranges are
checked by msgspec's typed decoder in C; only the norms, the stamp's finiteness
and duplicate ids are checked here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

import msgspec
import numpy as np

from companion.core.types import BearingFrame, Detection, FloatArray
from companion.errors import LocalProtocolError, RemoteProtocolError

MAX_PAYLOAD_BYTES = 64 * 1024
"""Largest accepted payload, bytes."""

MAX_DETECTIONS = 64
"""Most detections in one frame."""

MIN_SIGMA_DEG = 1e-6
"""Smallest ``sigma_deg`` used (smaller ones are raised to it), degrees."""

NORM_TOLERANCE = 0.05
"""Bearings and quaternions are accepted with a norm within 1 +- this, then normalised."""

FrameKind = Literal["ned", "camera"]

# Out-of-range (and so non-finite) components fail in msgspec's C decoder.
_Component = Annotated[float, msgspec.Meta(ge=-1.0 - NORM_TOLERANCE, le=1.0 + NORM_TOLERANCE)]
_Vec3 = tuple[_Component, _Component, _Component]
_Quat = tuple[_Component, _Component, _Component, _Component]


class _WireDetection(msgspec.Struct, frozen=True):
    id: Annotated[str, msgspec.Meta(min_length=1)]
    bearing: _Vec3
    sigma_deg: Annotated[float, msgspec.Meta(gt=0.0, le=180.0)] | None = None


class _WireFrame(msgspec.Struct, frozen=True):
    stamp: float
    frame: FrameKind
    detections: Annotated[list[_WireDetection], msgspec.Meta(max_length=MAX_DETECTIONS)]
    q_ned_camera: _Quat | None = None


_FRAME_DECODER = msgspec.json.Decoder(_WireFrame)
_ENCODER = msgspec.json.Encoder()


def quaternion_matrix(q_wxyz: FloatArray) -> FloatArray:
    """Rotation matrix R(q) of a unit quaternion [w, x, y, z] (Hamilton), shape (3, 3).

    With ``q_ned_camera``, ``R @ b_cam`` is the bearing in NED.
    """
    w, x, y, z = (float(c) for c in q_wxyz)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quaternion_from_matrix(r: FloatArray) -> FloatArray:
    """Unit quaternion [w, x, y, z], w >= 0, of a rotation matrix (Shepperd's method): the
    inverse of :func:`quaternion_matrix` (``q_ned_camera`` of a camera-to-NED rotation)."""
    m = np.asarray(r, dtype=np.float64)
    tr = float(np.trace(m))
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    out = np.asarray(q, dtype=np.float64)
    out /= np.linalg.norm(out)
    return out if out[0] >= 0.0 else -out


def _unit_quaternion(q: tuple[float, ...], error: type[Exception]) -> FloatArray:
    n = math.sqrt(sum(c * c for c in q))
    if not abs(n - 1.0) <= NORM_TOLERANCE:
        raise error(f"q_ned_camera must be a unit quaternion (norm within 1 +- 0.05), norm {n:.3f}")
    return np.asarray(q, dtype=np.float64) / n


def _as_bytes(payload: object) -> bytes:
    if isinstance(payload, bytes):
        return payload
    if isinstance(payload, bytearray | memoryview):
        return bytes(payload)
    raise RemoteProtocolError(f"payload must be bytes, got {type(payload).__name__}")


def decode_bearings(payload: bytes) -> BearingFrame:
    """Decode and validate one bearings message into a :class:`BearingFrame` in NED.

    Parameters
    ----------
    payload
        The Zenoh sample's bytes (UTF-8 JSON, docs/interfaces.md).

    Returns
    -------
    BearingFrame
        ``stamp_s`` the capture time (UNIX s); detections in wire order with unit
        ``bearing_ned`` (shape (3,), NED, rotated by ``q_ned_camera`` for
        ``camera`` frames) and ``sigma_rad`` if the message gave ``sigma_deg``.

    Raises
    ------
    RemoteProtocolError
        For any payload that breaks a rule of the module docstring; never anything else.
    """
    data = _as_bytes(payload)
    if len(data) > MAX_PAYLOAD_BYTES:
        raise RemoteProtocolError(f"payload of {len(data)} bytes exceeds {MAX_PAYLOAD_BYTES}")
    try:
        wire = _FRAME_DECODER.decode(data)
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise RemoteProtocolError(f"bad bearings message: {exc}") from None
    except RecursionError:  # JSON nested deeper than msgspec follows (an unknown key's value)
        raise RemoteProtocolError("bad bearings message: nested too deeply") from None
    if not math.isfinite(wire.stamp):
        raise RemoteProtocolError("stamp must be a finite number of seconds")
    dets = wire.detections
    count = len(dets)
    rows = np.empty((count, 3))
    seen: set[str] = set()
    for row, det in enumerate(dets):
        if det.id in seen:
            raise RemoteProtocolError(f"duplicate detection id {det.id!r}")
        seen.add(det.id)
        x, y, z = det.bearing
        n = math.sqrt(x * x + y * y + z * z)
        if not abs(n - 1.0) <= NORM_TOLERANCE:
            raise RemoteProtocolError(
                f"bearing of {det.id!r} has norm {n:.3f}, outside 1 +- {NORM_TOLERANCE}"
            )
        rows[row] = (x / n, y / n, z / n)
    if wire.frame == "camera":
        if wire.q_ned_camera is None:
            raise RemoteProtocolError("frame 'camera' needs q_ned_camera [w, x, y, z]")
        q = _unit_quaternion(wire.q_ned_camera, RemoteProtocolError)
        rows = rows @ quaternion_matrix(q).T
    rows.flags.writeable = False
    detections = tuple(
        Detection(
            landmark_id=det.id,
            bearing_ned=rows[i],
            sigma_rad=(None if det.sigma_deg is None
                       else math.radians(max(det.sigma_deg, MIN_SIGMA_DEG))),
        )
        for i, det in enumerate(dets)
    )
    return BearingFrame(stamp_s=wire.stamp, detections=detections)


def encode_bearings(
    frame: BearingFrame,
    frame_kind: FrameKind = "ned",
    q_ned_camera: FloatArray | None = None,
) -> bytes:
    """Encode a :class:`BearingFrame` (bearings in NED) as a docs/interfaces.md payload.

    Parameters
    ----------
    frame
        Capture stamp (UNIX s) and detections with 3-D NED bearings.
    frame_kind
        ``ned``: bearings written as they are. ``camera``: written in the optical
        frame, b_cam = R(q)^T b_ned, together with ``q_ned_camera``.
    q_ned_camera
        [w, x, y, z] rotating optical vectors into NED; required for ``camera``.

    Raises
    ------
    LocalProtocolError
        Unknown ``frame_kind``, missing or non-unit quaternion, non-finite stamp,
        duplicate ids, more than 64 detections, a bearing that is not a finite
        unit 3-vector (norm within 1 +- 0.05), or a payload over 64 KiB.
    """
    if not math.isfinite(frame.stamp_s):
        raise LocalProtocolError("stamp must be finite")
    if len(frame.detections) > MAX_DETECTIONS:
        raise LocalProtocolError(f"at most {MAX_DETECTIONS} detections per frame")
    ids = [d.landmark_id for d in frame.detections]
    if len(set(ids)) != len(ids) or not all(isinstance(i, str) and i for i in ids):
        raise LocalProtocolError("detection ids must be distinct non-empty strings")
    vecs = [np.asarray(d.bearing_ned, dtype=np.float64) for d in frame.detections]
    if any(v.shape != (3,) for v in vecs):
        raise LocalProtocolError("bearings must be 3-vectors")
    rows = np.array(vecs) if vecs else np.zeros((0, 3))
    if not np.all(np.isfinite(rows)):
        raise LocalProtocolError("bearings must be finite")
    if np.any(np.abs(np.linalg.norm(rows, axis=1) - 1.0) > NORM_TOLERANCE):
        raise LocalProtocolError("bearings must be unit vectors (norm within 1 +- 0.05)")
    msg: dict[str, Any] = {"stamp": float(frame.stamp_s), "frame": frame_kind}
    if frame_kind == "camera":
        if q_ned_camera is None:
            raise LocalProtocolError("frame 'camera' needs q_ned_camera")
        q = np.asarray(q_ned_camera, dtype=np.float64)
        if q.shape != (4,) or not np.all(np.isfinite(q)):
            raise LocalProtocolError("q_ned_camera must be 4 finite numbers [w, x, y, z]")
        q = _unit_quaternion(tuple(float(c) for c in q), LocalProtocolError)
        rows = rows @ quaternion_matrix(q)
        msg["q_ned_camera"] = [float(c) for c in q]
    elif frame_kind != "ned":
        raise LocalProtocolError(f"unknown frame kind {frame_kind!r}; use 'ned' or 'camera'")
    dets: list[dict[str, Any]] = []
    for det, row in zip(frame.detections, rows, strict=True):
        item: dict[str, Any] = {"id": det.landmark_id, "bearing": [float(c) for c in row]}
        if det.sigma_rad is not None:
            item["sigma_deg"] = math.degrees(det.sigma_rad)
        dets.append(item)
    msg["detections"] = dets
    out = _ENCODER.encode(msg)
    if len(out) > MAX_PAYLOAD_BYTES:
        raise LocalProtocolError(f"encoded frame is {len(out)} bytes, over {MAX_PAYLOAD_BYTES}")
    return out


_Finite = Annotated[float, msgspec.Meta(ge=-1e300, le=1e300)]


class _WireStatus(msgspec.Struct, frozen=True):
    stamp: _Finite
    state: str
    visible: list[str]
    angle_to_home_deg: _Finite | None
    delta_min: _Finite | None
    accel_cmd: tuple[_Finite, _Finite, _Finite]
    fov_margin_deg: _Finite | None


_STATUS_KEYS = frozenset(_WireStatus.__struct_fields__)


@dataclass(frozen=True, slots=True)
class StatusMessage:
    """The companion's status (docs/interfaces.md), published at >= 2 Hz.

    Attributes
    ----------
    stamp_s : float
        UNIX seconds.
    state : str
        Supervisor state name.
    visible : tuple[str, ...]
        Ids of the landmarks in use.
    angle_to_home_deg : float | None
        angle(v, v*), degrees; None when undefined (fewer than 2 landmarks).
    delta_min : float | None
        min over pairs of delta_ij (cosine units); None when undefined.
    accel_cmd_ned_m_s2 : tuple[float, float, float]
        The last acceleration setpoint, NED, m/s^2.
    fov_margin_deg : float | None
        phi_FOV minus the largest pairwise angle seen, degrees; None when undefined.
    extra : Mapping[str, Any]
        Further JSON keys (e.g. loop jitter), written beside the contract keys.
    """

    stamp_s: float
    state: str
    visible: tuple[str, ...]
    angle_to_home_deg: float | None
    delta_min: float | None
    accel_cmd_ned_m_s2: tuple[float, float, float]
    fov_margin_deg: float | None
    extra: Mapping[str, Any] = field(default_factory=dict)


def _json_number(value: float | None) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


def encode_status(status: StatusMessage) -> bytes:
    """Encode a :class:`StatusMessage` as JSON; non-finite numbers are written as null.

    Raises
    ------
    LocalProtocolError
        An ``extra`` key collides with a contract key, or a value is not JSON-encodable.
    """
    clash = _STATUS_KEYS.intersection(status.extra)
    if clash:
        raise LocalProtocolError(f"status extra keys collide with contract keys: {sorted(clash)}")
    msg: dict[str, Any] = {
        "stamp": float(status.stamp_s),
        "state": status.state,
        "visible": list(status.visible),
        "angle_to_home_deg": _json_number(status.angle_to_home_deg),
        "delta_min": _json_number(status.delta_min),
        "accel_cmd": [float(c) if math.isfinite(c) else 0.0 for c in status.accel_cmd_ned_m_s2],
        "fov_margin_deg": _json_number(status.fov_margin_deg),
        **status.extra,
    }
    try:
        return _ENCODER.encode(msg)
    except (TypeError, ValueError, OverflowError) as exc:
        raise LocalProtocolError(f"status not encodable: {exc}") from None


def decode_status(payload: bytes) -> StatusMessage:
    """Decode a status message; keys beyond the contract's go to ``extra``.

    Raises
    ------
    RemoteProtocolError
        Not JSON, over 64 KiB, nested too deeply, not an object, or a contract key missing
        or of the wrong type.
    """
    data = _as_bytes(payload)
    if len(data) > MAX_PAYLOAD_BYTES:
        raise RemoteProtocolError(f"payload of {len(data)} bytes exceeds {MAX_PAYLOAD_BYTES}")
    try:
        raw = msgspec.json.decode(data)
        if not isinstance(raw, dict):
            raise RemoteProtocolError("status must be a JSON object")
        wire = msgspec.convert(raw, _WireStatus)
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise RemoteProtocolError(f"bad status message: {exc}") from None
    except RecursionError:  # msgspec's untyped decoder gives up on deep nesting so
        raise RemoteProtocolError("bad status message: nested too deeply") from None
    return StatusMessage(
        stamp_s=wire.stamp,
        state=wire.state,
        visible=tuple(wire.visible),
        angle_to_home_deg=wire.angle_to_home_deg,
        delta_min=wire.delta_min,
        accel_cmd_ned_m_s2=wire.accel_cmd,
        fov_margin_deg=wire.fov_margin_deg,
        extra={k: v for k, v in raw.items() if k not in _STATUS_KEYS},
    )
