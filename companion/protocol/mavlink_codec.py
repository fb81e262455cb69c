"""Sans-IO MAVLink 2 codec: bytes <-> typed events, on pymavlink's generated dialect.

In the h11 style: the caller feeds whatever bytes arrived with
:meth:`MavlinkCodec.receive_data`, then drains :meth:`MavlinkCodec.next_event`
(``None`` means "need more data"); encoder methods return the bytes of one
frame for the caller to write. No sockets, no clock, no threads: the caller
owns the I/O and passes time in (``time_boot_ms``, the signing start time).

Framing. The codec finds frames itself (0xFD MAVLink 2, 0xFE MAVLink 1
start markers, length from the header), checks the X.25 CRC with the
message's CRC_EXTRA, and hands each whole frame to the dialect object's
``decode`` (``pymavlink.dialects.v20.ardupilotmega.MAVLink``), which checks
the signature and unpacks the payload. It does not use ``parse_buffer``
because pymavlink's parser, after a bad CRC, throws away the whole length the
corrupt header claimed, which can swallow the good frame that follows; here a
bad candidate costs one byte and the scan resumes at the next marker.

Bad input is never fatal: garbage bytes, bad CRCs, unknown message ids,
unsigned or badly signed frames (when signing is on), non-finite values, frames from
system id 0 (the broadcast address) and messages addressed to another system or component
are skipped and counted in
:attr:`MavlinkCodec.stats`. With ``strict=True`` each rejection raises
:class:`~companion.errors.RemoteProtocolError` instead (after consuming the
offending bytes, so the next call carries on). No other exception escapes:
pymavlink's are caught at this boundary.

Signing (MAVLink 2): with a :class:`SigningConfig` every outgoing frame is
signed (SHA-256, 6-byte signature, timestamp in 10 us units since
2015-01-01 starting at ``start_unix_s``) and every incoming frame must carry
a valid signature; unsigned ones are refused (pymavlink's
``allow_unsigned_callback`` is left unset).
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.core.types import FloatArray
from companion.errors import LocalProtocolError, RemoteProtocolError
from companion.protocol import mavlink_events as ev
from companion.protocol.mavlink_encoders import MavlinkEncoders
from companion.protocol.mavlink_fastpack import FramePacker

SIGNING_EPOCH_UNIX_S = 1420070400.0
"""MAVLink 2 signing timestamps count 10 us ticks from 2015-01-01T00:00:00Z."""

_V2, _V1 = 0xFD, 0xFE
_PYMAVLINK_ERRORS = (mav.MAVError, struct.error, ValueError, TypeError, IndexError, KeyError)


@dataclass(frozen=True, slots=True)
class SigningConfig:
    """MAVLink 2 signing: 32-byte secret key, link id, and the wall time the codec starts at."""

    key: bytes
    start_unix_s: float
    link_id: int = 0

    def __post_init__(self) -> None:
        if len(self.key) != 32:
            raise LocalProtocolError(f"a MAVLink signing key has 32 bytes, got {len(self.key)}")
        if not 0 <= self.link_id <= 255:
            raise LocalProtocolError(f"signing link id must be 0..255, got {self.link_id}")


@dataclass(slots=True)
class CodecStats:
    """What the decoder accepted and what it dropped, by reason."""

    frames: int = 0
    events: int = 0
    bytes_discarded: int = 0
    bad_crc: int = 0
    bad_header: int = 0
    unknown_message: int = 0
    unsigned_refused: int = 0
    bad_signature: int = 0
    undecodable: int = 0
    invalid_values: int = 0
    not_for_us: int = 0
    ignored: int = 0

    @property
    def rejected(self) -> int:
        """Frames (or byte runs) dropped for a fault of the peer or the link."""
        return (self.bad_crc + self.bad_header + self.unknown_message + self.unsigned_refused
                + self.bad_signature + self.undecodable + self.invalid_values)


class _Sink:
    """File-like object the dialect writes packed frames into."""

    def __init__(self) -> None:
        self.data = b""

    def write(self, buf: bytes) -> None:
        self.data = bytes(buf)


class MavlinkCodec(MavlinkEncoders):
    """One end of a MAVLink 2 link: decoder state, sequence numbers and signing state.

    Parameters
    ----------
    system_id, component_id
        Our MAVLink identity: the source of every frame we encode, and the
        address that incoming targeted messages must match (0 = broadcast).
    signing
        Sign outgoing frames and refuse unsigned or badly signed incoming ones.
    strict
        Raise :class:`RemoteProtocolError` on each rejected input instead of
        only counting it.
    """

    def __init__(
        self,
        system_id: int,
        component_id: int,
        signing: SigningConfig | None = None,
        strict: bool = False,
    ) -> None:
        if not 1 <= system_id <= 255 or not 0 <= component_id <= 255:
            raise LocalProtocolError(f"bad MAVLink identity {system_id}/{component_id}")
        self._sink = _Sink()
        self._mav = mav.MAVLink(self._sink, srcSystem=system_id, srcComponent=component_id)
        self._setpoint_packer = FramePacker(self._mav, mav.MAVLink_set_position_target_local_ned_message)
        self._buf = bytearray()
        self._boundary = False
        self._strict = strict
        self.stats = CodecStats()
        self.signing = signing is not None
        self._key = signing.key if signing is not None else b""
        if signing is not None:
            self._mav.signing.secret_key = signing.key
            self._mav.signing.link_id = signing.link_id
            self._mav.signing.sign_outgoing = True
            ticks = int(max(0.0, signing.start_unix_s - SIGNING_EPOCH_UNIX_S) * 1e5)
            self._mav.signing.timestamp = ticks

    @property
    def system_id(self) -> int:
        """Our system id (a companion takes its autopilot's once known)."""
        return int(self._mav.srcSystem)

    @system_id.setter
    def system_id(self, value: int) -> None:
        if not 1 <= value <= 255:
            raise LocalProtocolError(f"system id must be 1..255, got {value}")
        self._mav.srcSystem = value

    @property
    def component_id(self) -> int:
        return int(self._mav.srcComponent)

    def receive_data(self, data: bytes, *, frame_boundary: bool = False) -> None:
        """Append received bytes (any split: whole datagrams, single bytes, partial frames).

        ``frame_boundary=True`` says no frame continues past ``data`` (a UDP datagram
        holds whole frames): a candidate frame still incomplete at its end is garbage
        and is skipped instead of waiting for bytes that belong to the next datagram.
        """
        self._buf.extend(data)
        self._boundary = frame_boundary

    def discard_buffered(self) -> int:
        """Drop the bytes buffered towards a frame (a stream's partial frame); returns how many."""
        n = len(self._buf)
        self._buf.clear()
        return n

    def next_event(self) -> ev.Event | None:
        """The next event decoded from the buffered bytes, or None when more bytes are needed.

        Raises
        ------
        RemoteProtocolError
            Only with ``strict=True``, for a rejected frame or byte run (already consumed).
        """
        while True:
            frame = self._next_frame()
            if frame is None:
                return None
            event = self._decode(frame)
            if event is not None:
                self.stats.events += 1
                return event

    def events(self) -> Iterator[ev.Event]:
        """Drain every event currently decodable."""
        while (event := self.next_event()) is not None:
            yield event

    def _reject(self, counter: str, reason: str) -> None:
        setattr(self.stats, counter, getattr(self.stats, counter) + 1)
        if self._strict:
            raise RemoteProtocolError(reason)

    def _next_frame(self) -> bytes | None:
        buf = self._buf
        while buf:
            starts = [i for i in (buf.find(_V2), buf.find(_V1)) if i >= 0]
            if not starts:
                self.stats.bytes_discarded += len(buf)
                buf.clear()
                self._reject("bad_header", "bytes without a MAVLink start marker")
                return None
            first = min(starts)
            if first:
                self.stats.bytes_discarded += first
                del buf[:first]
                self._reject("bad_header", f"{first} bytes before a MAVLink start marker")
            if buf[0] == _V2:
                if len(buf) < 10:
                    if self._cut_short():
                        continue
                    return None
                if buf[2] & ~mav.MAVLINK_IFLAG_SIGNED:
                    self._drop_one("bad_header", f"unknown incompat_flags 0x{buf[2]:02x}")
                    continue
                header_len = 10
                msg_id = buf[7] | (buf[8] << 8) | (buf[9] << 16)
                signed = buf[2] & mav.MAVLINK_IFLAG_SIGNED
                sig_len = mav.MAVLINK_SIGNATURE_BLOCK_LEN if signed else 0
            else:
                if len(buf) < 6:
                    if self._cut_short():
                        continue
                    return None
                header_len, msg_id, sig_len = 6, buf[5], 0
            end_payload = header_len + buf[1]
            total = end_payload + 2 + sig_len
            if len(buf) < total:
                if self._cut_short():
                    continue
                return None
            msg_type = mav.mavlink_map.get(msg_id)
            if msg_type is None:
                self._drop_one("unknown_message", f"unknown message id {msg_id}")
                continue
            crc = mav.x25crc(bytes(buf[1:end_payload]))
            crc.accumulate(bytes([msg_type.crc_extra]))
            if crc.crc != (buf[end_payload] | (buf[end_payload + 1] << 8)):
                self._drop_one("bad_crc", f"bad CRC on a candidate frame of message id {msg_id}")
                continue
            frame = bytes(buf[:total])
            del buf[:total]
            self.stats.frames += 1
            return frame
        return None

    def _cut_short(self) -> bool:
        """At a datagram boundary an incomplete candidate is not a frame: skip its first byte."""
        if not self._boundary:
            return False
        self._drop_one("bad_header", "frame cut short at the end of a datagram")
        return True

    def _drop_one(self, counter: str, reason: str) -> None:
        # Resynchronise: this start byte was not a frame; scan on from the next byte.
        del self._buf[:1]
        self.stats.bytes_discarded += 1
        self._reject(counter, reason)

    def _decode(self, frame: bytes) -> ev.Event | None:
        if self.signing:
            if not (frame[0] == _V2 and frame[2] & mav.MAVLINK_IFLAG_SIGNED):
                self._reject("unsigned_refused", "unsigned frame refused: signing is required")
                return None
            # Check the signature before pymavlink sees the frame: pymavlink records the
            # stream timestamp before comparing signatures, so a forged frame with a high
            # timestamp would otherwise make every genuine frame after it look replayed.
            digest = hashlib.sha256(self._key + frame[:-6]).digest()[:6]
            if not hmac.compare_digest(digest, frame[-6:]):
                self._reject("bad_signature", "frame with a bad signature refused")
                return None
        try:
            msg = self._mav.decode(bytearray(frame))
        except _PYMAVLINK_ERRORS as exc:
            text = str(exc)
            if "signature" in text.lower():
                self._reject("bad_signature", "frame with a replayed or stale timestamp refused")
            else:
                self._reject("undecodable", f"undecodable frame: {text}")
            return None
        if msg.get_srcSystem() == 0:
            # System id 0 is the broadcast address, never a sender: taken as the autopilot's
            # id it addressed every setpoint to every system.
            self._reject("invalid_values", "frame from system id 0 (the broadcast address)")
            return None
        target_system = getattr(msg, "target_system", 0)
        target_component = getattr(msg, "target_component", 0)
        if target_system not in (0, self.system_id) or (
            target_system != 0 and target_component not in (0, self.component_id)
        ):
            self.stats.not_for_us += 1
            return None
        try:
            return self._to_event(msg)
        except _PYMAVLINK_ERRORS as exc:
            self._reject("invalid_values", f"{msg.get_type()} with invalid values: {exc}")
            return None

    def _to_event(self, msg: mav.MAVLink_message) -> ev.Event | None:
        src, comp = msg.get_srcSystem(), msg.get_srcComponent()
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            if msg.autopilot == mav.MAV_AUTOPILOT_INVALID:
                return ev.PeerHeartbeat(system_id=src, component_id=comp, mav_type=msg.type)
            flavour: ev.Flavour = (
                "ardupilot" if msg.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
                else "px4" if msg.autopilot == mav.MAV_AUTOPILOT_PX4 else "other"
            )
            return ev.AutopilotHeartbeat(
                system_id=src, component_id=comp, flavour=flavour,
                mode=ev.mode_name_for(flavour, msg.custom_mode), custom_mode=msg.custom_mode,
                base_mode=msg.base_mode,
                armed=bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED),
                mav_type=msg.type, system_status=msg.system_status,
            )
        if kind == "LOCAL_POSITION_NED":
            vel = _finite(msg.vx, msg.vy, msg.vz)
            return ev.LocalVelocity(system_id=src, stamp_s=msg.time_boot_ms / 1000.0,
                                    velocity_ned_m_s=vel)
        if kind == "COMMAND_ACK":
            return ev.CommandAck(system_id=src, component_id=comp, command=msg.command,
                                 result=msg.result)
        if kind == "GIMBAL_DEVICE_ATTITUDE_STATUS":
            pitch, yaw = ev.quaternion_to_pitch_yaw(_finite(*msg.q, n=4))
            return ev.GimbalAttitude(system_id=src, stamp_s=msg.time_boot_ms / 1000.0,
                                     pitch_rad=pitch, yaw_rad=yaw, flags=msg.flags)
        if kind == "ATTITUDE":
            roll, pitch, yaw = _finite(msg.roll, msg.pitch, msg.yaw)
            return ev.VehicleAttitude(system_id=src, component_id=comp,
                                      stamp_s=msg.time_boot_ms / 1000.0, roll_rad=float(roll),
                                      pitch_rad=float(pitch), yaw_rad=float(yaw))
        if kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode("utf-8",
                                                                                   "replace")
            return ev.StatusText(system_id=src, component_id=comp, severity=msg.severity,
                                 text=text)
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            return ev.SetPositionTarget(
                system_id=src, component_id=comp, target_system=msg.target_system,
                target_component=msg.target_component, time_boot_ms=msg.time_boot_ms,
                frame=msg.coordinate_frame, type_mask=msg.type_mask,
                position_m=np.array([msg.x, msg.y, msg.z], dtype=np.float64),
                velocity_m_s=np.array([msg.vx, msg.vy, msg.vz], dtype=np.float64),
                accel_m_s2=np.array([msg.afx, msg.afy, msg.afz], dtype=np.float64),
                yaw_rad=float(msg.yaw), yaw_rate_rad_s=float(msg.yaw_rate),
            )
        if kind == "COMMAND_LONG":
            params = (float(msg.param1), float(msg.param2), float(msg.param3),
                      float(msg.param4), float(msg.param5), float(msg.param6),
                      float(msg.param7))
            return ev.CommandLong(system_id=src, component_id=comp,
                                  target_system=msg.target_system,
                                  target_component=msg.target_component, command=msg.command,
                                  confirmation=msg.confirmation, params=params)
        if kind == "SET_MODE":
            return ev.SetMode(system_id=src, component_id=comp, target_system=msg.target_system,
                              base_mode=msg.base_mode, custom_mode=msg.custom_mode)
        self.stats.ignored += 1
        return None

    def _pack(self, msg: mav.MAVLink_message) -> bytes:
        try:
            self._mav.send(msg)
        except (struct.error, OverflowError, ValueError, TypeError) as exc:
            raise LocalProtocolError(f"cannot encode {msg.get_type()}: {exc}") from exc
        return self._sink.data


def _finite(*values: float, n: int = 3) -> FloatArray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"expected {n} finite numbers, got {values!r}")
    return arr
