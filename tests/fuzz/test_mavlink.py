"""Fuzzing the MAVLink receive path: the sans-IO codec (companion.protocol.mavlink_codec and
mavlink_events), the companion's link (companion.io.mavlink_link) and the mock autopilot's
receive (sim.autopilot.mock), with random bytes, valid frames of random content (MAVLink 1 and 2,
signed and unsigned) and mutated frames (tests.fuzz.mavlink_frames), in arbitrary splits.

Allowed outcomes: typed events with the values their docstrings promise (finite where they say
so), counted rejections, and in strict mode RemoteProtocolError, after which decoding goes on.
Never another exception, never a loop that does not end.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from hypothesis import event, given
from hypothesis import strategies as st

from companion.config import MavlinkConfig
from companion.errors import RemoteProtocolError
from companion.io.mavlink_link import MavlinkLink
from companion.protocol import mavlink_events as ev
from companion.protocol.mavlink_codec import MavlinkCodec, SigningConfig
from sim.autopilot.mock import MockAutopilot
from sim.lockstep.world import load_world
from tests.conftest import CONFIGS, PERFECT_VEHICLE
from tests.fuzz.mavlink_frames import KEY, STREAM
from tests.fuzz.profile import fuzz

EVENT_TYPES = (ev.AutopilotHeartbeat, ev.PeerHeartbeat, ev.LocalVelocity, ev.CommandAck,
               ev.GimbalAttitude, ev.VehicleAttitude, ev.StatusText, ev.SetPositionTarget,
               ev.CommandLong, ev.SetMode)
START_UNIX_S = 1.765e9


def _codec(signed: bool, strict: bool = False) -> MavlinkCodec:
    return MavlinkCodec(1, 191, SigningConfig(KEY, START_UNIX_S) if signed else None,
                        strict=strict)


def _check(e: object) -> None:
    assert isinstance(e, EVENT_TYPES), e
    if isinstance(e, ev.LocalVelocity):
        assert e.velocity_ned_m_s.shape == (3,) and np.all(np.isfinite(e.velocity_ned_m_s))
        assert math.isfinite(e.stamp_s)
    elif isinstance(e, ev.GimbalAttitude):
        assert math.isfinite(e.pitch_rad) and math.isfinite(e.yaw_rad)
    elif isinstance(e, ev.VehicleAttitude):  # the heading the pan-tilt command reads
        assert all(math.isfinite(x) for x in (e.roll_rad, e.pitch_rad, e.yaw_rad, e.stamp_s))
    elif isinstance(e, ev.StatusText):
        assert isinstance(e.text, str)
    event(type(e).__name__)


def _chunks(data: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(data) + 1) for c in cuts} | {0, len(data)})
    return [data[a:b] for a, b in itertools.pairwise(points)]


@fuzz(150)
@given(STREAM, st.booleans(), st.lists(st.integers(0, 10_000), max_size=5), st.booleans())
def test_codec_turns_any_bytes_into_events_or_counted_rejections(
        datagrams: list[bytes], signed: bool, cuts: list[int], boundary: bool) -> None:
    codec = _codec(signed)
    for data in datagrams:
        # A datagram link (whole frames per read) or a byte stream cut anywhere.
        pieces = [data] if boundary else _chunks(data, cuts)
        for piece in pieces:
            codec.receive_data(piece, frame_boundary=boundary)
            for e in codec.events():
                _check(e)
    assert codec.stats.events <= codec.stats.frames
    if signed and codec.stats.events:
        event("signed frame accepted")


@fuzz(150)
@given(STREAM, st.booleans())
def test_strict_codec_raises_only_remote_protocol_errors_and_always_moves_on(
        datagrams: list[bytes], signed: bool) -> None:
    codec = _codec(signed, strict=True)
    data = b"".join(datagrams)
    codec.receive_data(data, frame_boundary=True)
    # Each call consumes at least one byte or returns None: the loop ends within len + 1 calls.
    for _ in range(len(data) + 2):
        try:
            e = codec.next_event()
        except RemoteProtocolError as exc:
            assert "\n" not in str(exc)
            event("RemoteProtocolError")
            continue
        if e is None:
            break
        _check(e)
    else:
        raise AssertionError("the strict codec did not drain its buffer")
    assert codec.next_event() is None


class _Transport:
    url = "udpin:127.0.0.1:0"
    errors = 0
    datagram = True

    def __init__(self, datagrams: list[bytes]) -> None:
        self.pending = list(datagrams)
        self.sent: list[bytes] = []

    def recv(self, now_s: float) -> list[bytes]:
        out, self.pending = self.pending, []
        return out

    def discard(self, now_s: float) -> int:
        dropped = sum(len(d) for d in self.pending)
        self.pending = []
        return dropped

    def send(self, data: bytes, now_s: float) -> None:
        self.sent.append(data)

    def close(self) -> None:
        pass


@fuzz(100)
@given(STREAM, st.sampled_from(["ardupilot", "px4"]))
def test_companion_link_polls_any_datagrams_without_raising(datagrams: list[bytes],
                                                             flavour: str) -> None:
    link = MavlinkLink(MavlinkConfig(autopilot=flavour), transport=_Transport(datagrams))  # type: ignore[arg-type]
    for e in link.poll(1.0):
        _check(e)
    link.poll(2.0)
    v = link.velocity()
    if v is not None:
        assert np.all(np.isfinite(v.velocity_ned_m_s))
    if link.status is not None:
        assert 1 <= link.status.system_id <= 255


WORLD = load_world(CONFIGS / "worlds" / "default.yaml",
                   overrides={"vehicle": PERFECT_VEHICLE, "start_velocity": [0, 0, 0]})
PX4_WORLD = load_world(CONFIGS / "worlds" / "default.yaml",
                       overrides={"vehicle": PERFECT_VEHICLE, "start_velocity": [0, 0, 0],
                                  "mavlink": {"flavour": "px4"}})


@fuzz(60)
@given(STREAM, st.booleans(), st.booleans())
def test_mock_autopilot_receives_any_datagrams_and_keeps_flying(
        datagrams: list[bytes], px4: bool, signed: bool) -> None:
    ap = MockAutopilot(PX4_WORLD if px4 else WORLD, links=1, start_unix_s=START_UNIX_S,
                       signing_key=KEY if signed else None)
    for data in datagrams:
        ap.receive(0, data, frame_boundary=True)
        for _ in range(5):
            ap.step(0.01)
        ap.drain()
    s = ap.state
    assert np.all(np.isfinite(s.position_m)) and np.all(np.isfinite(s.velocity_m_s))
