"""MAVLink codec: framing (whole, byte by byte, garbage, resync), events, encoders, signing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mav

from companion.errors import LocalProtocolError, RemoteProtocolError
from companion.protocol import mavlink_events as ev
from companion.protocol.mavlink_codec import MavlinkCodec, SigningConfig
from companion.protocol.mavlink_encoders import MASK_STOP_VELOCITY

KEY = bytes(range(32))
START_UNIX_S = 1.765e9


def autopilot_frames(ap: MavlinkCodec) -> list[bytes]:
    base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_SAFETY_ARMED
    return [
        ap.heartbeat(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base, 4,
                     mav.MAV_STATE_ACTIVE),
        ap.local_position_ned(1500, [100.0, 200.0, -10.0], [1.0, -2.0, 0.5]),
        ap.command_ack(511, mav.MAV_RESULT_ACCEPTED, 1, 191),
        ap.gimbal_device_attitude_status(1600, -0.4, 1.2, 16),
        ap.statustext(mav.MAV_SEVERITY_INFO, "hello"),
    ]


def drain(codec: MavlinkCodec) -> list[ev.Event]:
    return list(codec.events())


def test_codec_whole_buffer_yields_typed_events_in_order() -> None:
    companion = MavlinkCodec(1, 191)
    companion.receive_data(b"".join(autopilot_frames(MavlinkCodec(1, 1))))

    events = drain(companion)

    assert [type(e) for e in events] == [ev.AutopilotHeartbeat, ev.LocalVelocity,
                                         ev.CommandAck, ev.GimbalAttitude, ev.StatusText]
    hb, vel, ack, gimbal, text = events
    assert isinstance(hb, ev.AutopilotHeartbeat)
    assert (hb.flavour, hb.mode, hb.custom_mode, hb.armed) == ("ardupilot", "GUIDED", 4, True)
    assert isinstance(vel, ev.LocalVelocity)
    np.testing.assert_allclose(vel.velocity_ned_m_s, [1.0, -2.0, 0.5])
    assert vel.stamp_s == pytest.approx(1.5)
    assert not hasattr(vel, "position_m")
    assert isinstance(ack, ev.CommandAck) and (ack.command, ack.result) == (511, 0)
    assert isinstance(gimbal, ev.GimbalAttitude)
    assert gimbal.pitch_rad == pytest.approx(-0.4, abs=1e-6)
    assert gimbal.yaw_rad == pytest.approx(1.2, abs=1e-6)
    assert isinstance(text, ev.StatusText) and text.text == "hello"
    assert companion.stats.rejected == 0


def test_codec_byte_by_byte_gives_the_same_events() -> None:
    data = b"".join(autopilot_frames(MavlinkCodec(1, 1)))
    whole, split = MavlinkCodec(1, 191), MavlinkCodec(1, 191)
    whole.receive_data(data)
    expected = drain(whole)

    got: list[ev.Event] = []
    for byte in data:
        split.receive_data(bytes([byte]))
        got.extend(drain(split))

    assert [repr(e) for e in got] == [repr(e) for e in expected]


def test_codec_garbage_around_frames_is_skipped_and_counted() -> None:
    frames = autopilot_frames(MavlinkCodec(1, 1))
    codec = MavlinkCodec(1, 191)
    codec.receive_data(b"\x00\x01junk" + frames[0] + b"\xfd\x09\x00trailing" + frames[1]
                       + b"more garbage")

    events = drain(codec)

    assert [type(e) for e in events] == [ev.AutopilotHeartbeat, ev.LocalVelocity]
    assert codec.stats.bytes_discarded > 0


def test_codec_bad_crc_drops_that_frame_and_keeps_the_next() -> None:
    frames = autopilot_frames(MavlinkCodec(1, 1))
    corrupt = bytearray(frames[1])
    corrupt[12] ^= 0xFF
    codec = MavlinkCodec(1, 191)
    codec.receive_data(bytes(corrupt) + frames[2])

    events = drain(codec)

    assert [type(e) for e in events] == [ev.CommandAck]
    assert codec.stats.bad_crc == 1


def test_codec_truncated_frame_does_not_swallow_the_following_frame() -> None:
    frames = autopilot_frames(MavlinkCodec(1, 1))
    codec = MavlinkCodec(1, 191)
    codec.receive_data(frames[1][:15])  # a datagram cut short
    assert codec.next_event() is None

    codec.receive_data(frames[0] + frames[2])
    events = drain(codec)

    assert [type(e) for e in events] == [ev.AutopilotHeartbeat, ev.CommandAck]


def test_codec_datagram_boundary_drops_a_cut_frame_at_once() -> None:
    frames = autopilot_frames(MavlinkCodec(1, 1))
    waiting, boundary = MavlinkCodec(1, 191), MavlinkCodec(1, 191)
    cut = frames[1][:15]

    waiting.receive_data(cut)
    waiting.receive_data(frames[2])
    boundary.receive_data(cut, frame_boundary=True)
    boundary.receive_data(frames[2], frame_boundary=True)

    assert waiting.next_event() is None  # still waiting for the cut frame's missing bytes
    assert isinstance(boundary.next_event(), ev.CommandAck)


def test_codec_datagram_boundary_keeps_a_frame_after_a_false_start() -> None:
    frames = autopilot_frames(MavlinkCodec(1, 1))
    codec = MavlinkCodec(1, 191)

    codec.receive_data(b"\xfd\xf0\x00" + frames[0], frame_boundary=True)

    assert isinstance(codec.next_event(), ev.AutopilotHeartbeat)


def test_codec_strict_raises_remote_error_then_carries_on() -> None:
    frames = autopilot_frames(MavlinkCodec(1, 1))
    codec = MavlinkCodec(1, 191, strict=True)
    codec.receive_data(b"garbage" + frames[0])

    with pytest.raises(RemoteProtocolError):
        codec.next_event()
    event = codec.next_event()

    assert isinstance(event, ev.AutopilotHeartbeat)


def test_codec_message_for_another_system_is_skipped() -> None:
    gcs_ack = MavlinkCodec(1, 1).command_ack(511, 0, target_system=255, target_component=190)
    other_comp = MavlinkCodec(1, 1).command_ack(511, 0, target_system=1, target_component=50)
    ours = MavlinkCodec(1, 1).command_ack(176, 0, target_system=1, target_component=191)
    codec = MavlinkCodec(1, 191)
    codec.receive_data(gcs_ack + other_comp + ours)

    events = drain(codec)

    assert len(events) == 1 and isinstance(events[0], ev.CommandAck)
    assert events[0].command == 176
    assert codec.stats.not_for_us == 2


def test_codec_non_finite_velocity_is_rejected() -> None:
    bad = MavlinkCodec(1, 1).local_position_ned(0, [0, 0, 0], [0, 0, 0])
    ap = MavlinkCodec(1, 1)
    msg = ap._mav.local_position_ned_encode(0, 0.0, 0.0, 0.0, float("nan"), 0.0, 0.0)
    codec = MavlinkCodec(1, 191)
    codec.receive_data(ap._pack(msg) + bad)

    events = drain(codec)

    assert len(events) == 1
    assert codec.stats.invalid_values == 1


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=600))
def test_codec_random_bytes_raise_only_remote_protocol_error(data: bytes) -> None:
    strict = MavlinkCodec(1, 191, strict=True)
    lenient = MavlinkCodec(1, 191)
    strict.receive_data(data)
    lenient.receive_data(data)

    for _ in range(len(data) + 2):
        try:
            if strict.next_event() is None:
                break
        except RemoteProtocolError:
            continue
    list(lenient.events())


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=80), st.integers(min_value=0, max_value=4))
def test_codec_random_prefix_then_frames_never_raises(prefix: bytes, which: int) -> None:
    frames = autopilot_frames(MavlinkCodec(1, 1))
    codec = MavlinkCodec(1, 191)

    codec.receive_data(prefix + frames[which] + b"\x00" * 300 + frames[which])
    events = drain(codec)

    assert len(events) >= 1


def test_codec_accel_setpoint_defaults_to_mask_1087_local_ned() -> None:
    tx, rx = MavlinkCodec(1, 191), MavlinkCodec(1, 1)
    rx.receive_data(tx.accel_setpoint(1, 1, [0.5, -1.0, 0.2]))
    rx.receive_data(tx.accel_setpoint(1, 1, [0.0, 0.0, 0.0], type_mask=3135))
    rx.receive_data(tx.stop_setpoint(1, 1))

    a, b, stop = drain(rx)

    assert isinstance(a, ev.SetPositionTarget) and isinstance(b, ev.SetPositionTarget)
    assert isinstance(stop, ev.SetPositionTarget)
    assert (a.frame, a.type_mask) == (mav.MAV_FRAME_LOCAL_NED, 1087)
    np.testing.assert_allclose(a.accel_m_s2, [0.5, -1.0, 0.2], rtol=1e-6)
    assert b.type_mask == 3135
    assert stop.type_mask == MASK_STOP_VELOCITY == 1479
    np.testing.assert_array_equal(stop.velocity_m_s, [0.0, 0.0, 0.0])


@pytest.mark.parametrize("accel", [[float("nan"), 0, 0], [0, float("inf"), 0], [1e39, 0, 0],
                                   [1.0, 2.0]])
def test_codec_accel_setpoint_refuses_bad_values(accel: list[float]) -> None:
    with pytest.raises(LocalProtocolError):
        MavlinkCodec(1, 191).accel_setpoint(1, 1, accel)


def test_codec_accel_setpoint_refuses_a_non_accel_mask() -> None:
    with pytest.raises(LocalProtocolError):
        MavlinkCodec(1, 191).accel_setpoint(1, 1, [0, 0, 0], type_mask=1479)


def test_codec_gimbal_command_is_pitchyaw_with_yaw_lock_in_degrees() -> None:
    tx, rx = MavlinkCodec(1, 191), MavlinkCodec(1, 1)
    rx.receive_data(tx.gimbal_pitch_yaw(1, 1, math.radians(-30.0), math.radians(45.0)))

    (cmd,) = drain(rx)

    assert isinstance(cmd, ev.CommandLong)
    assert cmd.command == mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW == 1000
    assert cmd.params[0] == pytest.approx(-30.0) and cmd.params[1] == pytest.approx(45.0)
    assert math.isnan(cmd.params[2]) and math.isnan(cmd.params[3])
    assert int(cmd.params[4]) & mav.GIMBAL_MANAGER_FLAGS_YAW_LOCK


@pytest.mark.parametrize(("flavour", "mode", "p2", "p3"),
                         [("ardupilot", "GUIDED", 4, 0), ("ardupilot", "BRAKE", 17, 0),
                          ("px4", "OFFBOARD", 6, 0), ("px4", "AUTO_LOITER", 4, 3)])
def test_codec_set_mode_command_params(flavour: ev.Flavour, mode: str, p2: int, p3: int) -> None:
    tx, rx = MavlinkCodec(1, 191), MavlinkCodec(1, 1)
    rx.receive_data(tx.set_mode(1, 1, flavour, mode))

    (cmd,) = drain(rx)

    assert isinstance(cmd, ev.CommandLong) and cmd.command == 176
    assert cmd.params[:3] == (1.0, float(p2), float(p3))


def test_codec_set_mode_unknown_name_is_local_error() -> None:
    with pytest.raises(LocalProtocolError):
        MavlinkCodec(1, 191).set_mode(1, 1, "ardupilot", "OFFBOARD")


def test_codec_statustext_over_50_bytes_is_local_error() -> None:
    with pytest.raises(LocalProtocolError):
        MavlinkCodec(1, 191).statustext(6, "x" * 51)


def test_codec_px4_heartbeat_mode_names() -> None:
    px4 = MavlinkCodec(1, 1)
    rx = MavlinkCodec(1, 191)
    offboard = ev.px4_custom_mode("OFFBOARD")
    loiter = ev.px4_custom_mode("AUTO_LOITER")
    assert offboard is not None and loiter is not None
    rx.receive_data(px4.heartbeat(2, mav.MAV_AUTOPILOT_PX4, 1, offboard, 4)
                    + px4.heartbeat(2, mav.MAV_AUTOPILOT_PX4, 1, loiter, 4))

    a, b = drain(rx)

    assert isinstance(a, ev.AutopilotHeartbeat) and isinstance(b, ev.AutopilotHeartbeat)
    assert (a.flavour, a.mode, b.mode, a.armed) == ("px4", "OFFBOARD", "AUTO_LOITER", False)


def test_codec_companion_heartbeat_is_onboard_controller_component_191() -> None:
    rx = MavlinkCodec(1, 1)
    rx.receive_data(MavlinkCodec(1, 191).companion_heartbeat())

    (hb,) = drain(rx)

    assert isinstance(hb, ev.PeerHeartbeat)
    assert (hb.component_id, hb.mav_type) == (191, mav.MAV_TYPE_ONBOARD_CONTROLLER)


def test_codec_signing_signed_accepted_unsigned_and_wrong_key_refused() -> None:
    signed = MavlinkCodec(1, 191, SigningConfig(KEY, START_UNIX_S))
    wrong = MavlinkCodec(1, 191, SigningConfig(bytes(32), START_UNIX_S), )
    plain = MavlinkCodec(1, 191)
    rx = MavlinkCodec(1, 1, SigningConfig(KEY, START_UNIX_S, link_id=1))

    rx.receive_data(plain.stop_setpoint(1, 1) + wrong.stop_setpoint(1, 1)
                    + signed.stop_setpoint(1, 1))
    events = drain(rx)

    assert len(events) == 1 and isinstance(events[0], ev.SetPositionTarget)
    assert rx.stats.unsigned_refused == 1
    assert rx.stats.bad_signature == 1


def test_codec_signing_outgoing_frames_carry_a_signature() -> None:
    frame = MavlinkCodec(1, 191, SigningConfig(KEY, START_UNIX_S)).companion_heartbeat()

    assert frame[0] == 0xFD and frame[2] & mav.MAVLINK_IFLAG_SIGNED
    assert len(frame) == 10 + frame[1] + 2 + 13


def test_codec_signing_replayed_frame_is_refused() -> None:
    frame = MavlinkCodec(1, 191, SigningConfig(KEY, START_UNIX_S)).stop_setpoint(1, 1)
    rx = MavlinkCodec(1, 1, SigningConfig(KEY, START_UNIX_S))

    rx.receive_data(frame + frame)
    events = drain(rx)

    assert len(events) == 1
    assert rx.stats.bad_signature == 1


def test_codec_signing_key_must_be_32_bytes() -> None:
    with pytest.raises(LocalProtocolError):
        SigningConfig(b"short", START_UNIX_S)


@given(st.floats(min_value=-1.5, max_value=0.5), st.floats(min_value=-3.1, max_value=3.1))
def test_codec_quaternion_round_trip(pitch: float, yaw: float) -> None:
    q = ev.pitch_yaw_to_quaternion(pitch, yaw)

    p2, y2 = ev.quaternion_to_pitch_yaw(q)

    assert p2 == pytest.approx(pitch, abs=1e-9)
    assert math.cos(y2 - yaw) == pytest.approx(1.0, abs=1e-9)


# --- Rules the mutation run (tests/mutation) found unguarded: every field of every event, each
# rejection's reason and counter, the resynchronisation's byte accounting, the signing limits.


def test_signing_config_limits_name_their_rule() -> None:
    assert SigningConfig(KEY, START_UNIX_S, link_id=255).link_id == 255
    assert SigningConfig(KEY, START_UNIX_S, link_id=0).link_id == 0
    with pytest.raises(LocalProtocolError, match=r"^signing link id must be 0\.\.255, got 256$"):
        SigningConfig(KEY, START_UNIX_S, link_id=256)
    with pytest.raises(LocalProtocolError, match=r"^signing link id must be 0\.\.255, got -1$"):
        SigningConfig(KEY, START_UNIX_S, link_id=-1)
    with pytest.raises(LocalProtocolError, match=r"^a MAVLink signing key has 32 bytes, got 5$"):
        SigningConfig(b"short", START_UNIX_S)


def strict_reason(codec: MavlinkCodec, data: bytes, *, boundary: bool = False) -> str:
    codec.receive_data(data, frame_boundary=boundary)
    with pytest.raises(RemoteProtocolError) as info:
        codec.next_event()
    return str(info.value)


def test_strict_rejections_name_their_reason_and_count_it() -> None:
    frames = autopilot_frames(MavlinkCodec(1, 1))
    signed = MavlinkCodec(1, 191, SigningConfig(KEY, START_UNIX_S))
    good = signed.stop_setpoint(1, 1)
    forged = MavlinkCodec(1, 191, SigningConfig(bytes(32), START_UNIX_S)).stop_setpoint(1, 1)

    cut = MavlinkCodec(1, 191, strict=True)
    assert strict_reason(cut, frames[1][:15], boundary=True) == \
        "frame cut short at the end of a datagram"
    assert cut.stats.bad_header == 1
    rx = MavlinkCodec(1, 1, SigningConfig(KEY, START_UNIX_S), strict=True)
    assert strict_reason(rx, MavlinkCodec(1, 191).stop_setpoint(1, 1)) == \
        "unsigned frame refused: signing is required"
    assert strict_reason(rx, forged) == "frame with a bad signature refused"
    rx.receive_data(good)
    assert isinstance(rx.next_event(), ev.SetPositionTarget)
    assert strict_reason(rx, good) == "frame with a replayed or stale timestamp refused"
    assert (rx.stats.unsigned_refused, rx.stats.bad_signature) == (1, 2)
    bad = MavlinkCodec(1, 1)
    nan = bad._pack(bad._mav.local_position_ned_encode(0, 0.0, 0.0, 0.0, 0.0, float("nan"), 0.0))
    values = MavlinkCodec(1, 191, strict=True)
    assert strict_reason(values, nan).startswith(
        "LOCAL_POSITION_NED with invalid values: expected 3 finite numbers, got (0.0, nan, 0.0)")
    assert values.stats.invalid_values == 1


def test_a_pymavlink_decode_error_is_counted_as_undecodable(monkeypatch: pytest.MonkeyPatch) -> None:
    """The boundary's promise: whatever pymavlink's decode raises (the codec's framing leaves
    it nothing to find in practice, but a pymavlink release may) is a rejected frame."""
    frames = autopilot_frames(MavlinkCodec(1, 1))
    lenient, strict = MavlinkCodec(1, 191), MavlinkCodec(1, 191, strict=True)
    for codec in (lenient, strict):
        def broken(buf: bytearray) -> None:
            raise mav.MAVError("payload garbled")
        monkeypatch.setattr(codec._mav, "decode", broken)

    lenient.receive_data(frames[0] + frames[2])

    assert drain(lenient) == []
    assert lenient.stats.undecodable == 2 and lenient.stats.rejected == 2
    assert strict_reason(strict, frames[0]) == "undecodable frame: payload garbled"
    assert strict.stats.undecodable == 1


def test_statustext_given_as_bytes_is_decoded_as_utf8_with_replacement(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """pymavlink releases that hand char arrays over as bytes: the text is still a str."""
    codec = MavlinkCodec(1, 191)
    decode = codec._mav.decode

    def as_bytes(buf: bytearray) -> mav.MAVLink_message:
        msg = decode(buf)
        msg.text = b"caf\xc3\xa9 \xff"
        return msg

    monkeypatch.setattr(codec._mav, "decode", as_bytes)
    codec.receive_data(MavlinkCodec(1, 1).statustext(mav.MAV_SEVERITY_INFO, "x"))

    (text,) = drain(codec)

    assert isinstance(text, ev.StatusText) and text.text == "caf\u00e9 \ufffd"


def test_resynchronising_drops_one_byte_per_false_start() -> None:
    """Three 0xFD bytes before a heartbeat, in one datagram: each is a false start (the next
    bytes make no MAVLink 2 header), so three bytes are discarded and the frame is kept."""
    frames = autopilot_frames(MavlinkCodec(1, 1))
    codec = MavlinkCodec(1, 191)

    codec.receive_data(b"\xfd\xfd\xfd" + frames[0], frame_boundary=True)

    assert isinstance(codec.next_event(), ev.AutopilotHeartbeat)
    assert (codec.stats.bytes_discarded, codec.stats.bad_header) == (3, 3)


def test_a_single_false_start_right_before_a_frame_costs_one_byte() -> None:
    frames = autopilot_frames(MavlinkCodec(1, 1))
    codec = MavlinkCodec(1, 191)

    codec.receive_data(b"\xfd" + frames[2], frame_boundary=True)

    assert isinstance(codec.next_event(), ev.CommandAck)
    assert codec.stats.bytes_discarded == 1


def test_a_message_addressed_to_a_system_only_reaches_every_component() -> None:
    """SET_MODE has target_system and no target_component: the whole system takes it."""
    gcs = MavlinkCodec(255, 190)
    codec = MavlinkCodec(1, 191)

    codec.receive_data(gcs.set_mode_message(1, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)
                       + gcs.set_mode_message(2, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5))

    (event,) = drain(codec)

    assert event == ev.SetMode(system_id=255, component_id=190, target_system=1,
                               base_mode=mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode=4)
    assert codec.stats.not_for_us == 1


def test_every_event_carries_every_field_of_its_message() -> None:
    ap = MavlinkCodec(7, 3)
    gcs = MavlinkCodec(9, 190)
    rx = MavlinkCodec(7, 191)
    rx.receive_data(
        ap.heartbeat(mav.MAV_TYPE_HEXAROTOR, mav.MAV_AUTOPILOT_GENERIC, 0x51, 77,
                     mav.MAV_STATE_CRITICAL)
        + gcs.heartbeat(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE)
        + ap.local_position_ned(2500, [1.0, 2.0, 3.0], [0.25, -0.5, 0.75])
        + ap.command_ack(400, mav.MAV_RESULT_DENIED, 7, 191)
        + ap.gimbal_device_attitude_status(1250, 0.1, -0.2, 44)
        + ap.statustext(mav.MAV_SEVERITY_ERROR, "low battery")
        + gcs.set_position_target(7, 191, mav.MAV_FRAME_BODY_NED, 0x0DC7,
                                  position_m=[1.0, 2.0, 3.0], velocity_m_s=[4.0, 5.0, 6.0],
                                  accel_m_s2=[7.0, 8.0, 9.0], yaw_rad=0.5, yaw_rate_rad_s=-0.25,
                                  time_boot_ms=4321)
        + gcs.command_long(7, 191, 511, (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0), confirmation=2)
        + gcs.set_mode_message(7, 1, 0x40000)
    )

    hb, peer, vel, ack, gimbal, text, sp, cmd, mode = drain(rx)

    assert hb == ev.AutopilotHeartbeat(system_id=7, component_id=3, flavour="other",
                                       mode="UNKNOWN_77", custom_mode=77, base_mode=0x51,
                                       armed=False, mav_type=mav.MAV_TYPE_HEXAROTOR,
                                       system_status=mav.MAV_STATE_CRITICAL)
    assert peer == ev.PeerHeartbeat(system_id=9, component_id=190, mav_type=mav.MAV_TYPE_GCS)
    assert isinstance(vel, ev.LocalVelocity) and (vel.system_id, vel.stamp_s) == (7, 2.5)
    np.testing.assert_array_equal(vel.velocity_ned_m_s, [0.25, -0.5, 0.75])
    assert ack == ev.CommandAck(system_id=7, component_id=3, command=400,
                                result=mav.MAV_RESULT_DENIED)
    assert isinstance(gimbal, ev.GimbalAttitude)
    assert (gimbal.system_id, gimbal.stamp_s, gimbal.flags) == (7, 1.25, 44)
    assert (gimbal.pitch_rad, gimbal.yaw_rad) == (pytest.approx(0.1, abs=1e-6),
                                                  pytest.approx(-0.2, abs=1e-6))
    assert text == ev.StatusText(system_id=7, component_id=3, severity=mav.MAV_SEVERITY_ERROR,
                                 text="low battery")
    assert isinstance(sp, ev.SetPositionTarget)
    assert (sp.system_id, sp.component_id, sp.target_system, sp.target_component,
            sp.time_boot_ms, sp.frame, sp.type_mask) == (9, 190, 7, 191, 4321,
                                                         mav.MAV_FRAME_BODY_NED, 0x0DC7)
    np.testing.assert_array_equal(sp.position_m, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(sp.velocity_m_s, [4.0, 5.0, 6.0])
    np.testing.assert_array_equal(sp.accel_m_s2, [7.0, 8.0, 9.0])
    assert (sp.yaw_rad, sp.yaw_rate_rad_s) == (0.5, -0.25)
    assert cmd == ev.CommandLong(system_id=9, component_id=190, target_system=7,
                                 target_component=191, command=511, confirmation=2,
                                 params=(1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0))
    assert mode == ev.SetMode(system_id=9, component_id=190, target_system=7, base_mode=1,
                              custom_mode=0x40000)
    assert rx.stats.events == 9 and rx.stats.ignored == 0


def test_messages_the_project_does_not_read_are_counted_as_ignored() -> None:
    rx = MavlinkCodec(1, 191)
    ap = MavlinkCodec(1, 1)

    rx.receive_data(ap.global_position_int(10, 47.0, 8.0, 500.0, 10.0, [0.0, 0.0, 0.0], 0.3)
                    + ap.sys_status(12000, 80)
                    + ap.extended_sys_state(mav.MAV_LANDED_STATE_IN_AIR))

    assert drain(rx) == []
    assert (rx.stats.frames, rx.stats.ignored, rx.stats.rejected) == (3, 3, 0)


def test_attitude_gives_the_heading() -> None:
    """ATTITUDE is read for its yaw (the gimbal's pan, companion.core.pan_aim)."""
    rx = MavlinkCodec(1, 191)
    ap = MavlinkCodec(1, 1)

    rx.receive_data(ap.attitude(1500, 0.1, -0.2, -2.8))

    (event,) = drain(rx)
    assert isinstance(event, ev.VehicleAttitude)
    assert (event.system_id, event.component_id, event.stamp_s) == (1, 1, 1.5)
    assert (event.roll_rad, event.pitch_rad, event.yaw_rad) == pytest.approx((0.1, -0.2, -2.8),
                                                                              abs=1e-6)
