"""One message type packed straight to MAVLink 2 frame bytes, as pymavlink packs it, faster.

pymavlink's ``MAVLink.send(msg)`` builds a message object (its ``*_encode``), a header object,
a ``bytearray`` grown piece by piece and a CRC object per frame: about 6 us per setpoint on
this project's benchmark machine when warm, several times that in a 50 Hz loop whose caches
are cold. :class:`FramePacker` does the same work with one precompiled
:class:`struct.Struct` for the payload and one for the header, for the one message the
companion sends at the control rate (SET_POSITION_TARGET_LOCAL_NED). It shares the dialect
object's state, so the two packers interleave on one link:

- the sequence number (``MAVLink.seq``, the next frame's, advanced mod 256 per frame) and the
  source system and component (``srcSystem``, ``srcComponent``, read per frame: a companion
  takes its autopilot's system id once known);
- signing (``MAVLink.signing``): with ``sign_outgoing`` the frame carries
  ``MAVLINK_IFLAG_SIGNED``, then link id, the 48-bit timestamp (10 us ticks, advanced by one
  per signed frame, as pymavlink's ``sign_packet`` does) and the first 6 bytes of
  SHA-256(secret key + frame so far);
- pymavlink's counters ``total_packets_sent`` and ``total_bytes_sent``.

The payload is MAVLink 2's: trailing zero bytes trimmed (one byte kept), the X.25 CRC
(CRC-16/MCRF4XX, pymavlink's ``x25crc``) over the header after the start marker, the payload
and the message's CRC_EXTRA. MAVLink 1 framing is not offered: the companion speaks MAVLink 2
only. ``tests/unit/protocol/test_mavlink_fastpack.py`` checks the frames byte for byte against
pymavlink's, signed and unsigned, interleaved with pymavlink's own sends.
"""

from __future__ import annotations

import hashlib
import struct

from pymavlink.dialects.v20 import ardupilotmega as mav

_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
_SIGN_STAMP = struct.Struct("<BQ")
_V2 = 0xFD
_TIMESTAMP_BYTES = 7  # link id + 48-bit timestamp


_MCRF4XX = getattr(mav, "mcrf4xx", None)  # fastcrc's C function, when pymavlink found it


def x25crc(data: bytes) -> int:
    """CRC-16/MCRF4XX of ``data`` as pymavlink computes it (fastcrc's C function when
    installed, as pymavlink uses it; else pymavlink's pure-Python class)."""
    if _MCRF4XX is not None:
        return int(_MCRF4XX(data, 0xFFFF))
    return int(mav.x25crc(data).crc)


class FramePacker:
    """Packs ``msg_type`` frames on the dialect object ``link`` (see the module docstring).

    Parameters
    ----------
    link
        The pymavlink dialect object whose sequence, identity and signing the frames use.
    msg_type
        The generated message class (its id, CRC_EXTRA and payload layout).
    """

    def __init__(self, link: mav.MAVLink, msg_type: type[mav.MAVLink_message]) -> None:
        self._link = link
        self._payload = struct.Struct(msg_type.unpacker.format)
        self._crc_extra = bytes([msg_type.crc_extra])
        self._id_low, self._id_high = msg_type.id & 0xFFFF, msg_type.id >> 16

    def pack(self, *fields: float | int) -> bytes:
        """The next frame carrying ``fields`` in the payload's wire order (pymavlink's
        ``ordered_fieldnames``: largest types first).

        Raises
        ------
        struct.error, OverflowError
            A field the wire type cannot hold (nothing is consumed: the sequence number and
            the signing timestamp are advanced only for a frame returned).
        """
        payload = self._payload.pack(*fields)
        payload = payload.rstrip(b"\0") or payload[:1]
        link = self._link
        signing = link.signing
        signed = bool(signing.sign_outgoing)
        head = _HEADER.pack(_V2, len(payload), mav.MAVLINK_IFLAG_SIGNED if signed else 0, 0,
                            link.seq, link.srcSystem, link.srcComponent, self._id_low,
                            self._id_high)
        body = head + payload
        frame = body + _CRC.pack(x25crc(body[1:] + self._crc_extra))
        if signed:
            frame += _SIGN_STAMP.pack(signing.link_id, signing.timestamp)[:_TIMESTAMP_BYTES]
            frame += hashlib.sha256(signing.secret_key + frame).digest()[:6]
            signing.timestamp += 1
        link.seq = (link.seq + 1) % 256
        link.total_packets_sent += 1
        link.total_bytes_sent += len(frame)
        return frame
