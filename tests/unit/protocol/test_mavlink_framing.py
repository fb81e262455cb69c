"""MavlinkCodec framing, identity and signing clock, against frames built here by hand.

Frames are assembled from the MAVLink serialisation spec (mavlink.io/en/guide/serialization.html),
not by pymavlink or the codec under test: MAVLink 1 is ``0xFE len seq sys comp msgid payload
crc``, MAVLink 2 ``0xFD len incompat_flags compat_flags seq sys comp msgid[3] payload crc``,
the CRC the X.25 (CRC-16/MCRF4XX) of everything after the start byte followed by the
message's CRC_EXTRA (HEARTBEAT: 50, common.xml). ``compat_flags`` "can be ignored if not
understood"; an unknown ``incompat_flags`` bit means the frame cannot be read. Signing
timestamps count 10 us units since 2015-01-01T00:00:00Z. These tests were written for the
survivors of the mutmut 3.10 run of 2026-12-16 (docs/testing.md).
"""

from __future__ import annotations

import struct
from datetime import UTC, datetime

import pytest

from companion.errors import LocalProtocolError, RemoteProtocolError
from companion.protocol import mavlink_events as ev
from companion.protocol.mavlink_codec import MavlinkCodec, SigningConfig

HEARTBEAT_ID, HEARTBEAT_CRC_EXTRA = 0, 50
EPOCH_2015_S = datetime(2015, 1, 1, tzinfo=UTC).timestamp()
KEY = bytes(range(32))


def x25(data: bytes) -> int:
    """CRC-16/MCRF4XX as the MAVLink spec gives it (crc_accumulate)."""
    crc = 0xFFFF
    for b in data:
        tmp = (b ^ crc) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


def heartbeat_payload(custom_mode: int = 4, mav_type: int = 2, autopilot: int = 3,
                      base_mode: int = 0x81, status: int = 4) -> bytes:
    # common.xml HEARTBEAT, fields sorted by size: custom_mode uint32, type, autopilot,
    # base_mode, system_status, mavlink_version (3) uint8.
    return struct.pack("<IBBBBB", custom_mode, mav_type, autopilot, base_mode, status, 3)


def v1_frame(payload: bytes, seq: int = 0, sys_id: int = 1, comp: int = 1,
             msg_id: int = HEARTBEAT_ID, crc_extra: int = HEARTBEAT_CRC_EXTRA) -> bytes:
    body = bytes([len(payload), seq, sys_id, comp, msg_id]) + payload
    return b"\xfe" + body + struct.pack("<H", x25(body + bytes([crc_extra])))


def v2_frame(payload: bytes, *, incompat: int = 0, compat: int = 0, seq: int = 0,
             sys_id: int = 1, comp: int = 1, msg_id: int = HEARTBEAT_ID,
             crc_extra: int = HEARTBEAT_CRC_EXTRA) -> bytes:
    body = (bytes([len(payload), incompat, compat, seq, sys_id, comp])
            + msg_id.to_bytes(3, "little") + payload)
    return b"\xfd" + body + struct.pack("<H", x25(body + bytes([crc_extra])))


def strict_reason(data: bytes, *, boundary: bool = False) -> str:
    codec = MavlinkCodec(1, 191, strict=True)
    codec.receive_data(data, frame_boundary=boundary)
    with pytest.raises(RemoteProtocolError) as info:
        codec.next_event()
    return str(info.value)


def test_the_hand_built_frames_are_what_the_codec_reads() -> None:
    """The helpers themselves: a MAVLink 2 HEARTBEAT built here decodes field by field."""
    codec = MavlinkCodec(1, 191)
    codec.receive_data(v2_frame(heartbeat_payload(custom_mode=5), sys_id=7, comp=1))

    (event,) = codec.events()

    assert event == ev.AutopilotHeartbeat(system_id=7, component_id=1, flavour="ardupilot",
                                          mode="LOITER", custom_mode=5, base_mode=0x81,
                                          armed=True, mav_type=2, system_status=4)


def test_mavlink1_frames_back_to_back_are_each_decoded() -> None:
    # The payload's 0xFE (custom mode 254) and the second frame's start byte: the scan must
    # start at the first marker, and a MAVLink 1 header is 6 bytes with no signature.
    codec = MavlinkCodec(1, 191)
    codec.receive_data(v1_frame(heartbeat_payload(custom_mode=254), seq=1)
                       + v1_frame(heartbeat_payload(custom_mode=4), seq=2, sys_id=9))

    events = list(codec.events())

    assert [(e.system_id, e.custom_mode) for e in events  # type: ignore[union-attr]
            ] == [(1, 254), (9, 4)]
    assert (codec.stats.frames, codec.stats.rejected, codec.stats.bytes_discarded) == (2, 0, 0)


def test_compat_flags_are_ignored_and_unknown_incompat_flags_refused() -> None:
    codec = MavlinkCodec(1, 191)
    codec.receive_data(v2_frame(heartbeat_payload(), compat=0x80))
    events = list(codec.events())
    assert len(events) == 1 and isinstance(events[0], ev.AutopilotHeartbeat)
    assert codec.stats.rejected == 0

    refused = v2_frame(heartbeat_payload(), incompat=0x04)
    codec.receive_data(refused, frame_boundary=True)
    assert list(codec.events()) == []
    # Never a frame: every byte of it discarded, none handed to pymavlink.
    assert (codec.stats.frames, codec.stats.bytes_discarded, codec.stats.undecodable) == \
        (1, len(refused), 0)
    # The reason names incompat_flags (byte 2), not compat_flags (byte 3).
    assert strict_reason(v2_frame(heartbeat_payload(), incompat=0x02, compat=0x80)) == \
        "unknown incompat_flags 0x02"


def test_a_bare_ten_byte_header_with_bad_flags_is_refused_for_its_flags() -> None:
    """10 bytes are a whole MAVLink 2 header: at a datagram's end its flags are read first."""
    header = v2_frame(heartbeat_payload(), incompat=0x04)[:10]

    assert strict_reason(header, boundary=True) == "unknown incompat_flags 0x04"
    assert strict_reason(header[:9], boundary=True) == "frame cut short at the end of a datagram"


def test_a_message_id_uses_all_three_bytes() -> None:
    """Id 0x010000 (HEARTBEAT's low bytes, byte 9 set) is an unknown message, not a bad CRC."""
    frame = v2_frame(heartbeat_payload(), msg_id=0x010000)
    codec = MavlinkCodec(1, 191)
    codec.receive_data(frame)

    assert list(codec.events()) == []
    assert (codec.stats.unknown_message, codec.stats.bad_crc) == (1, 0)
    assert strict_reason(frame) == "unknown message id 65536"


def test_strict_reasons_of_garbage_and_bad_crc() -> None:
    assert strict_reason(b"abc") == "bytes without a MAVLink start marker"
    assert strict_reason(b"xy" + v2_frame(heartbeat_payload())) == \
        "2 bytes before a MAVLink start marker"
    bad = bytearray(v2_frame(heartbeat_payload()))
    bad[-1] ^= 0xFF
    assert strict_reason(bytes(bad)) == "bad CRC on a candidate frame of message id 0"


def test_discarded_bytes_add_up_across_calls() -> None:
    codec = MavlinkCodec(1, 191)
    frame = v2_frame(heartbeat_payload())

    for data in (b"abc", b"defg", b"xy" + frame, b"zzz" + frame):
        codec.receive_data(data)
        list(codec.events())

    assert (codec.stats.bytes_discarded, codec.stats.bad_header, codec.stats.events) == (12, 4, 2)


@pytest.mark.parametrize(("datagram", "discarded"), [(b"\xfd\xfe\x05", 3), (b"\xfe\x05", 2)])
def test_short_false_starts_at_a_datagram_end_are_all_skipped_at_once(datagram: bytes,
                                                                      discarded: int) -> None:
    """Each start byte too short for a header is dropped and the scan goes on to the end."""
    codec = MavlinkCodec(1, 191)
    codec.receive_data(datagram, frame_boundary=True)

    assert codec.next_event() is None
    assert (codec.stats.bytes_discarded, codec.stats.bad_header) == (discarded, discarded)


@pytest.mark.parametrize(("ids", "ok"), [((1, 0), True), ((255, 255), True), ((0, 1), False),
                                         ((256, 1), False), ((1, -1), False), ((1, 256), False)])
def test_identity_is_a_system_1_255_and_a_component_0_255(ids: tuple[int, int], ok: bool) -> None:
    if ok:
        codec = MavlinkCodec(*ids)
        assert (codec.system_id, codec.component_id) == ids
    else:
        with pytest.raises(LocalProtocolError,
                           match=rf"^bad MAVLink identity {ids[0]}/{ids[1]}$"):
            MavlinkCodec(*ids)


def signing_timestamp(frame: bytes) -> int:
    # Signature block: link id (1), timestamp (6, little-endian), signature (6).
    return int.from_bytes(frame[-12:-6], "little")


@pytest.mark.parametrize(("start_offset_s", "ticks"),
                         [(1000.5, 100_050_000), (0.5, 50_000), (-10.0, 0)])
def test_signing_timestamp_starts_at_the_wall_time_in_10_us_ticks(start_offset_s: float,
                                                                   ticks: int) -> None:
    codec = MavlinkCodec(1, 191, SigningConfig(KEY, EPOCH_2015_S + start_offset_s, link_id=3))

    first = codec.companion_heartbeat()

    assert first[-13] == 3  # the link id
    assert signing_timestamp(first) == ticks
    assert signing_timestamp(codec.companion_heartbeat()) == ticks + 1


def test_an_unpackable_message_names_itself() -> None:
    """COMMAND_LONG's command is a uint16: 70000 does not pack, and the error says what."""
    with pytest.raises(LocalProtocolError, match=r"^cannot encode COMMAND_LONG: "):
        MavlinkCodec(1, 191).command_long(1, 1, 70000)
