"""The setpoint frames packed directly (companion/protocol/mavlink_fastpack.py) are pymavlink's.

The reference is an independent pymavlink dialect object given the same identity, sequence
number and signing state, sending the same message through its own ``*_encode`` and
``send``: every frame the codec returns must be byte for byte the reference's, unsigned and
signed, interleaved with frames the codec packs through pymavlink (which share the sequence
number and the signing timestamp), across the sequence number's wrap and a change of system id.
The companion sends MAVLink 2 only; MAVLink 1 framing is not offered by either path here.
"""

from __future__ import annotations

import math
import struct
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.errors import LocalProtocolError
from companion.protocol.mavlink_codec import MavlinkCodec, SigningConfig
from companion.protocol.mavlink_fastpack import x25crc

KEY = bytes(range(1, 33))
START_UNIX_S = 1_766_000_000.0


class _Sink:
    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.frames.append(bytes(buf))


def reference(codec: MavlinkCodec, signed: bool) -> tuple[Any, _Sink]:
    """A pymavlink dialect object in the codec's state (identity, next sequence, signing)."""
    sink = _Sink()
    ref = mav.MAVLink(sink, srcSystem=codec.system_id, srcComponent=codec.component_id)
    ref.seq = codec._mav.seq
    if signed:
        ref.signing.secret_key = KEY
        ref.signing.link_id = 3
        ref.signing.sign_outgoing = True
        ref.signing.timestamp = codec._mav.signing.timestamp
    return ref, sink


def make_codec(signed: bool) -> MavlinkCodec:
    return MavlinkCodec(1, 191, SigningConfig(KEY, START_UNIX_S, link_id=3) if signed else None)


def ref_setpoint(ref: Any, target: int, component: int, frame: int, mask: int,
                 pos: tuple[float, ...], vel: tuple[float, ...], acc: tuple[float, ...],
                 yaw: float, yaw_rate: float, boot_ms: int) -> None:
    ref.send(ref.set_position_target_local_ned_encode(boot_ms, target, component, frame, mask,
                                                       *pos, *vel, *acc, yaw, yaw_rate))


f32 = st.floats(-3.0e38, 3.0e38, allow_subnormal=False)  # doubles, rounded to float32 on the wire
vec = st.tuples(f32, f32, f32)
zero_or = st.one_of(st.just(0.0), st.just(-0.0), f32)


@pytest.mark.parametrize("signed", [False, True])
@settings(max_examples=150, deadline=None)
@given(target=st.integers(0, 255), component=st.integers(0, 255), frame=st.integers(0, 255),
       mask=st.integers(0, 0xFFFF), pos=vec, vel=vec, acc=st.tuples(zero_or, zero_or, zero_or),
       yaw=zero_or, yaw_rate=zero_or, boot_ms=st.integers(0, 2**32 - 1),
       seq=st.integers(0, 255))
def test_a_setpoint_frame_is_pymavlinks_frame(signed: bool, target: int, component: int,
                                              frame: int, mask: int, pos: tuple[float, ...],
                                              vel: tuple[float, ...], acc: tuple[float, ...],
                                              yaw: float, yaw_rate: float, boot_ms: int,
                                              seq: int) -> None:
    codec = make_codec(signed)
    codec._mav.seq = seq
    ref, sink = reference(codec, signed)

    got = codec.set_position_target(target, component, frame, mask, position_m=pos,
                                    velocity_m_s=vel, accel_m_s2=acc, yaw_rad=yaw,
                                    yaw_rate_rad_s=yaw_rate, time_boot_ms=boot_ms)
    ref_setpoint(ref, target, component, frame, mask, pos, vel, acc, yaw, yaw_rate, boot_ms)

    assert got == sink.frames[0]
    assert codec._mav.seq == ref.seq == (seq + 1) % 256
    assert codec._mav.signing.timestamp == ref.signing.timestamp


def test_trailing_zero_bytes_are_trimmed_as_pymavlink_trims_them() -> None:
    # Frame 0, targets 0, zero yaw rate...: the payload's tail is zeros; all zeros keep 1 byte.
    codec = make_codec(False)
    ref, sink = reference(codec, False)
    zeros = (0.0, 0.0, 0.0)
    for args in [(0, 0, 0, 0, zeros, zeros, zeros, 0.0, 0.0, 0),
                 (0, 0, 0, 0, zeros, zeros, (0.0, 0.0, 1.0), 0.0, 0.0, 0),
                 (0, 0, 0, 1, zeros, zeros, zeros, 0.0, 0.0, 0)]:
        t, c, f, m, p, v, a, y, yr, ms = args
        got = codec.set_position_target(t, c, f, m, position_m=p, velocity_m_s=v, accel_m_s2=a,
                                        yaw_rad=y, yaw_rate_rad_s=yr, time_boot_ms=ms)
        ref_setpoint(ref, *args)
        assert got == sink.frames[-1]
    assert [f[1] for f in sink.frames] == [1, 40, 49]  # payload lengths after trimming (afz ends at byte 40)


@pytest.mark.parametrize("signed", [False, True])
def test_setpoints_interleave_with_pymavlink_frames_across_the_sequence_wrap(signed: bool) -> None:
    codec = make_codec(signed)
    codec._mav.seq = 250
    ref, sink = reference(codec, signed)
    rng = np.random.default_rng(5)
    got = []
    for n in range(12):
        a = rng.normal(size=3)
        got.append(codec.accel_setpoint(1, 1, a))
        ref_setpoint(ref, 1, 1, mav.MAV_FRAME_LOCAL_NED, 1087, (0.0,) * 3, (0.0,) * 3,
                     tuple(float(x) for x in a), 0.0, 0.0, 0)
        if n % 3 == 0:  # a heartbeat and a stop through the codec's other paths
            got.append(codec.companion_heartbeat())
            ref.send(ref.heartbeat_encode(mav.MAV_TYPE_ONBOARD_CONTROLLER,
                                          mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE))
            got.append(codec.stop_setpoint(1, 1))
            ref_setpoint(ref, 1, 1, mav.MAV_FRAME_LOCAL_NED, 1479, (0.0,) * 3, (0.0,) * 3,
                         (0.0,) * 3, 0.0, 0.0, 0)
        if n == 6:  # the autopilot's system id becomes ours
            codec.system_id = 42
            ref.srcSystem = 42

    assert got == sink.frames
    assert [f[4] for f in got][:8] == [250, 251, 252, 253, 254, 255, 0, 1]
    assert {f[5] for f in got[-3:]} == {42}


def test_a_signed_setpoint_is_accepted_by_a_codec_with_the_key_and_refused_without() -> None:
    codec = make_codec(True)
    frame = codec.velocity_setpoint(1, 1, [1.0, -2.0, 0.5], [0.1, 0.2, -0.3])
    good = MavlinkCodec(1, 1, SigningConfig(KEY, START_UNIX_S - 10.0, link_id=0))
    wrong = MavlinkCodec(1, 1, SigningConfig(bytes(32), START_UNIX_S - 10.0))

    good.receive_data(frame, frame_boundary=True)
    wrong.receive_data(frame, frame_boundary=True)
    events = list(good.events())

    assert len(events) == 1
    sp: Any = events[0]
    assert (sp.type_mask, sp.velocity_m_s.tolist(), sp.accel_m_s2.tolist()) == \
        (1031, [1.0, -2.0, 0.5], pytest.approx([0.1, 0.2, -0.3], rel=1e-7))
    assert list(wrong.events()) == [] and wrong.stats.bad_signature == 1


def test_a_value_beyond_float32_is_refused_and_consumes_nothing() -> None:
    codec = make_codec(True)
    seq, stamp = codec._mav.seq, codec._mav.signing.timestamp
    with pytest.raises(LocalProtocolError):
        codec.accel_setpoint(1, 1, [4.0e38, 0.0, 0.0])
    with pytest.raises(LocalProtocolError):
        codec.accel_setpoint(1, 1, [math.inf, 0.0, 0.0])

    assert (codec._mav.seq, codec._mav.signing.timestamp) == (seq, stamp)


@settings(max_examples=200, deadline=None)
@given(data=st.binary(max_size=300))
def test_the_crc_is_pymavlinks_x25(data: bytes) -> None:
    # Against the pure-Python class pymavlink falls back to (the definition, bit by bit).
    slow = getattr(mav, "_x25crc_slow", None) or mav.x25crc
    assert x25crc(data) == slow(data).crc
    assert struct.pack("<H", x25crc(b"123456789")) == struct.pack("<H", 0x6F91)  # MCRF4XX check
