"""Hypothesis strategies for MAVLink input: valid frames of the messages the project reads (and a
few it ignores) with random field values, MAVLink 1 and 2, signed or not, and mutations of them.

Frames are packed by pymavlink's generated dialects (v10 for MAVLink 1, v20 for MAVLink 2), the
field values drawn from each message's own field types (floats include NaN and infinities);
a mutation flips bits, cuts, inserts or repeats bytes, and may re-seal the CRC so that the
damage reaches the payload decoder instead of being stopped by the checksum.
"""

from __future__ import annotations

import struct
from typing import Any

from hypothesis import strategies as st
from pymavlink.dialects.v10 import ardupilotmega as mav1
from pymavlink.dialects.v20 import ardupilotmega as mav2

KEY = bytes(range(1, 33))
"""The signing key of the fuzzed links."""

NAMES = ["HEARTBEAT", "LOCAL_POSITION_NED", "COMMAND_ACK", "GIMBAL_DEVICE_ATTITUDE_STATUS",
         "STATUSTEXT", "SET_POSITION_TARGET_LOCAL_NED", "COMMAND_LONG", "SET_MODE", "ATTITUDE",
         "GLOBAL_POSITION_INT", "PARAM_VALUE", "SYS_STATUS"]

_INT_RANGES = {
    "uint8_t": (0, 2**8 - 1), "int8_t": (-(2**7), 2**7 - 1), "uint16_t": (0, 2**16 - 1),
    "int16_t": (-(2**15), 2**15 - 1), "uint32_t": (0, 2**32 - 1), "int32_t": (-(2**31), 2**31 - 1),
    "uint64_t": (0, 2**64 - 1), "int64_t": (-(2**63), 2**63 - 1),
}


def _scalar(ftype: str, name: str) -> st.SearchStrategy[Any]:
    if ftype in ("float", "double"):
        return st.floats(width=32 if ftype == "float" else 64)
    lo, hi = _INT_RANGES[ftype]
    # Identity-like fields are tried at the values that matter as often as at random ones.
    if name in ("target_system", "target_component"):
        return st.one_of(st.sampled_from([0, 1, 255]), st.integers(lo, hi))
    if name == "autopilot":
        return st.one_of(st.sampled_from([3, 8, 12]), st.integers(lo, hi))
    return st.integers(lo, hi)


def _field(ftype: str, length: int, name: str) -> st.SearchStrategy[Any]:
    if ftype == "char":
        return st.binary(max_size=length)
    if name == "q" and length == 4:  # a unit quaternion as often as four random floats
        unit = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
            lambda q: sum(c * c for c in q) > 1e-3).map(
            lambda q: [c / sum(x * x for x in q) ** 0.5 for c in q])
        return st.one_of(unit, st.lists(_scalar(ftype, name), min_size=4, max_size=4))
    if length:
        return st.lists(_scalar(ftype, name), min_size=length, max_size=length)
    return _scalar(ftype, name)


def message(dialect: Any, name: str) -> st.SearchStrategy[Any]:
    """A message object of ``dialect`` named ``name`` with random field values."""
    cls = getattr(dialect, f"MAVLink_{name.lower()}_message")
    return st.builds(cls,
                     *[_field(t, n, f) for f, t, n in zip(cls.fieldnames, cls.fieldtypes,
                                                          cls.array_lengths, strict=True)])


def _packer(dialect: Any, signed: bool, sys_id: int, comp_id: int, stamp: int) -> Any:
    m = dialect.MAVLink(None, srcSystem=sys_id, srcComponent=comp_id)
    if signed:
        m.signing.secret_key = KEY
        m.signing.link_id = 0
        m.signing.sign_outgoing = True
        m.signing.timestamp = stamp
    return m


@st.composite
def frame(draw: st.DrawFn) -> bytes:
    """One well-formed frame: MAVLink 1 or 2, signed (2 only) or not, from system 1 or another."""
    version = draw(st.sampled_from([1, 2, 2]))
    dialect = mav1 if version == 1 else mav2
    names = [n for n in NAMES if hasattr(dialect, f"MAVLink_{n.lower()}_message")
             and (version == 2 or getattr(dialect, f"MAVLINK_MSG_ID_{n}") < 256)]
    msg = draw(message(dialect, draw(st.sampled_from(names))))
    signed = version == 2 and draw(st.booleans())
    packer = _packer(dialect, signed, draw(st.sampled_from([1, 1, 255, 42])),
                     draw(st.sampled_from([1, 1, 190, 154])),
                     # 2026 in 10 us ticks since 2015, distinct from frame to frame (a repeated
                     # timestamp is a replay, refused)
                     draw(st.integers(400_000_000_000_000, 400_000_100_000_000)))
    packer.seq = draw(st.integers(0, 255))
    try:
        return bytes(msg.pack(packer))
    except (struct.error, OverflowError, ValueError, TypeError):
        return b""  # a value this message cannot hold; the empty frame is fine input too


def reseal(data: bytes) -> bytes:
    """``data`` with the CRC of a frame at its start recomputed (after a payload mutation)."""
    if len(data) < 12 or data[0] not in (0xFD, 0xFE):
        return data
    v2 = data[0] == 0xFD
    header = 10 if v2 else 6
    msg_id = (data[7] | data[8] << 8 | data[9] << 16) if v2 else data[5]
    cls = mav2.mavlink_map.get(msg_id)
    end = header + data[1]
    if cls is None or len(data) < end + 2:
        return data
    crc = mav2.x25crc(data[1:end])
    crc.accumulate(bytes([cls.crc_extra]))
    return data[:end] + struct.pack("<H", crc.crc) + data[end + 2:]


@st.composite
def mutated_frame(draw: st.DrawFn) -> bytes:
    """A valid frame with 0-3 mutations, CRC re-sealed half the time."""
    data = bytearray(draw(frame()))
    for _ in range(draw(st.integers(0, 3))):
        op = draw(st.sampled_from(["flip", "set", "cut", "insert", "repeat", "len"]))
        if not data and op != "insert":
            continue
        i = draw(st.integers(0, max(0, len(data) - 1)))
        if op == "flip":
            data[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "set":
            data[i] = draw(st.sampled_from([0x00, 0xFF, 0xFD, 0xFE, 0x01, 0x80]))
        elif op == "cut":
            del data[i:]
        elif op == "insert":
            data[i:i] = draw(st.binary(min_size=1, max_size=8))
        elif op == "repeat":
            data[i:i] = data[i:]
        elif op == "len" and len(data) > 1:
            data[1] = draw(st.integers(0, 255))
    out = bytes(data)
    return reseal(out) if draw(st.booleans()) else out


STREAM = st.lists(st.one_of(frame(), mutated_frame(), st.binary(max_size=300)),
                  min_size=1, max_size=6)
"""A run of datagrams: frames, mutated frames and random bytes."""
