"""The camera image message on Zenoh (``homing/camera/image``): bytes <-> :class:`ImageMessage`.

Sans-IO, in the style of :mod:`companion.protocol.bearing_codec`. One payload per
frame::

    uint32 big-endian N | N bytes of UTF-8 JSON header | image bytes

Header (msgspec-validated; unknown keys ignored)::

    {"stamp": 1765540000.123,        # capture time, UNIX s (mid-exposure for the simulator)
     "seq": 17,                      # frame counter of the sender (gaps = frames lost)
     "encoding": "mono8",            # mono8 | bgr8 (raw, row-major) | jpeg
     "width": 640, "height": 480,
     "truth": {"q_ned_camera": [w, x, y, z], "position_m": [n, e, d]}}   # optional

``truth`` is the simulator's: the camera's true attitude and position at the stamp,
for tests and benchmarks. ``homing detect`` reads ``truth.q_ned_camera`` only with
``attitude.source: frame`` and never reads the position.

:func:`decode_image` returns the image as a numpy array (JPEG decoded) or raises
:class:`~companion.errors.RemoteProtocolError`, nothing else; :func:`encode_image`
raises :class:`~companion.errors.LocalProtocolError` on bad input.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Annotated, Any, Literal

import cv2
import msgspec
import numpy as np

from companion.core.types import FloatArray
from companion.errors import LocalProtocolError, RemoteProtocolError

Encoding = Literal["mono8", "bgr8", "jpeg"]

MAX_HEADER_BYTES = 4096
MAX_SIDE_PX = 8192
MAX_PAYLOAD_BYTES = 64 * 1024 * 1024

_Side = Annotated[int, msgspec.Meta(ge=1, le=MAX_SIDE_PX)]
_Finite = Annotated[float, msgspec.Meta(ge=-1e300, le=1e300)]


class _WireTruth(msgspec.Struct, frozen=True):
    q_ned_camera: tuple[_Finite, _Finite, _Finite, _Finite] | None = None
    position_m: tuple[_Finite, _Finite, _Finite] | None = None


class _WireHeader(msgspec.Struct, frozen=True):
    stamp: _Finite
    encoding: Encoding
    width: _Side
    height: _Side
    seq: Annotated[int, msgspec.Meta(ge=0)] = 0
    truth: _WireTruth | None = None


_DECODER = msgspec.json.Decoder(_WireHeader)
_ENCODER = msgspec.json.Encoder()
_CHANNELS = {"mono8": 1, "bgr8": 3}


@dataclass(frozen=True, slots=True)
class ImageMessage:
    """A decoded frame.

    Attributes
    ----------
    stamp_s : float
        Capture time, UNIX s.
    seq : int
        The sender's frame counter.
    image : numpy.ndarray
        uint8, (h, w) for mono8, (h, w, 3) BGR otherwise (JPEG decoded as it was encoded).
    encoding : str
        What was on the wire.
    q_ned_camera : FloatArray | None
        The true attitude (simulator), [w, x, y, z], optical frame -> NED.
    position_m : FloatArray | None
        The true camera position (simulator), NED m; for tests only.
    """

    stamp_s: float
    seq: int
    image: np.ndarray
    encoding: Encoding
    q_ned_camera: FloatArray | None = None
    position_m: FloatArray | None = None


def encode_image(image: np.ndarray, stamp_s: float, *, seq: int = 0,
                 encoding: Encoding = "mono8", jpeg_quality: int = 90,
                 q_ned_camera: FloatArray | None = None,
                 position_m: FloatArray | None = None) -> bytes:
    """One image message (see the module docstring).

    Raises
    ------
    LocalProtocolError
        Not a uint8 image of the encoding's channels, a non-finite stamp, or a failed encode.
    """
    if not math.isfinite(stamp_s):
        raise LocalProtocolError("image stamp must be finite")
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim not in (2, 3):
        raise LocalProtocolError("image must be a uint8 array (h, w) or (h, w, 3)")
    h, w = image.shape[:2]
    channels = 1 if image.ndim == 2 else image.shape[2]
    if encoding == "jpeg":
        ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
        if not ok:
            raise LocalProtocolError("JPEG encoding failed")
        data = buf.tobytes()
    else:
        if channels != _CHANNELS[encoding]:
            raise LocalProtocolError(f"{encoding} needs {_CHANNELS[encoding]} channel(s), "
                                     f"got {channels}")
        data = np.ascontiguousarray(image).tobytes()
    header: dict[str, Any] = {"stamp": float(stamp_s), "seq": int(seq), "encoding": encoding,
                              "width": int(w), "height": int(h)}
    truth: dict[str, Any] = {}
    if q_ned_camera is not None:
        truth["q_ned_camera"] = [float(c) for c in q_ned_camera]
    if position_m is not None:
        truth["position_m"] = [float(c) for c in position_m]
    if truth:
        header["truth"] = truth
    head = _ENCODER.encode(header)
    return struct.pack(">I", len(head)) + head + data


def decode_image(payload: bytes) -> ImageMessage:
    """Decode and validate one image message.

    Raises
    ------
    RemoteProtocolError
        A short or oversized payload, a bad header, a raw image whose byte count does not
        match width x height x channels, or JPEG bytes that do not decode to that size.
    """
    if isinstance(payload, bytearray | memoryview):
        payload = bytes(payload)
    if not isinstance(payload, bytes):
        raise RemoteProtocolError(f"payload must be bytes, got {type(payload).__name__}")
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise RemoteProtocolError(f"image payload of {len(payload)} bytes is too large")
    if len(payload) < 4:
        raise RemoteProtocolError("image payload shorter than its length prefix")
    (n,) = struct.unpack(">I", payload[:4])
    if n > MAX_HEADER_BYTES or 4 + n > len(payload):
        raise RemoteProtocolError(f"image header length {n} is out of range")
    try:
        head = _DECODER.decode(payload[4:4 + n])
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise RemoteProtocolError(f"bad image header: {exc}") from None
    data = payload[4 + n:]
    if head.encoding == "jpeg":
        image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise RemoteProtocolError("JPEG data does not decode")
        if image.shape[:2] != (head.height, head.width):
            raise RemoteProtocolError(f"JPEG is {image.shape[1]}x{image.shape[0]}, header says "
                                      f"{head.width}x{head.height}")
    else:
        c = _CHANNELS[head.encoding]
        want = head.width * head.height * c
        if len(data) != want:
            raise RemoteProtocolError(f"{head.encoding} {head.width}x{head.height} needs {want} "
                                      f"bytes, got {len(data)}")
        flat = np.frombuffer(data, dtype=np.uint8)
        image = flat.reshape(head.height, head.width) if c == 1 else flat.reshape(
            head.height, head.width, c)
    q = pos = None
    if head.truth is not None:
        if head.truth.q_ned_camera is not None:
            qa = np.asarray(head.truth.q_ned_camera, dtype=np.float64)
            norm = float(np.linalg.norm(qa))
            if not abs(norm - 1.0) <= 0.05:
                raise RemoteProtocolError(f"truth.q_ned_camera has norm {norm:.3f}, not unit")
            q = qa / norm
        if head.truth.position_m is not None:
            pos = np.asarray(head.truth.position_m, dtype=np.float64)
    return ImageMessage(stamp_s=head.stamp, seq=head.seq, image=image, encoding=head.encoding,
                        q_ned_camera=q, position_m=pos)
