"""The mock autopilot's guidance (sim/autopilot/guidance.py) as pure functions, without the mock.

test_mock.py flies these rules through the whole mock; here each rule is checked on its own
with values worked out by hand from ArduCopter's (``GCS_MAVLink_Copter.cpp``
``handle_message_set_position_target_local_ned``, ``rotate_body_frame_to_NE``, PSC_VELXY_P 2,
PSC_POSXY_P 1, WPNAV_SPEED 5 m/s, WPNAV_SPEED_UP 2.5 m/s, ATC_RATE_Y_MAX 60 deg/s): masks,
frames, body rotation, non-finite triplets, the yaw fields, each controller, the heading
update and the tilt a multicopter needs. Mask bits are written as numbers here (MAVLink
POSITION_TARGET_TYPEMASK), not taken from the module.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.protocol.mavlink_events import SetPositionTarget
from sim.autopilot.guidance import (
    Target,
    control,
    interpret_setpoint,
    tilt_from_accel,
    update_heading,
)
from sim.lockstep.vehicle import VehicleState

IGN_POS, IGN_VEL, IGN_ACC = 0b111, 0b111 << 3, 0b111 << 6  # 7, 56, 448
FORCE, IGN_YAW, IGN_YAW_RATE = 512, 1024, 2048
ACCEL_ONLY = IGN_POS | IGN_VEL | IGN_YAW | IGN_YAW_RATE
VEL_ONLY = IGN_POS | IGN_ACC | IGN_YAW | IGN_YAW_RATE
G = 9.80665
NOW = 12.5


def sp(frame: int = 1, mask: int = ACCEL_ONLY, pos: tuple[float, float, float] = (0.0, 0.0, 0.0),
       vel: tuple[float, float, float] = (0.0, 0.0, 0.0),
       acc: tuple[float, float, float] = (0.0, 0.0, 0.0), yaw: float = 0.0,
       yaw_rate: float = 0.0) -> SetPositionTarget:
    return SetPositionTarget(255, 190, 1, 1, 0, frame, mask, np.array(pos), np.array(vel),
                             np.array(acc), yaw, yaw_rate)


def state(pos: tuple[float, float, float] = (0.0, 0.0, -10.0),
          vel: tuple[float, float, float] = (0.0, 0.0, 0.0), heading: float = 0.0) -> VehicleState:
    return VehicleState(np.array(pos), np.array(vel), np.zeros(3), heading)


def assert_hold(t: Target) -> None:
    assert t.kind == "hold" and t.position_m is None and t.received_s == NOW
    assert t.velocity_m_s.tolist() == [0.0] * 3 and t.accel_m_s2.tolist() == [0.0] * 3


# --- interpret_setpoint


def test_accel_only_in_local_ned_passes_with_the_nose_tracking() -> None:
    t = interpret_setpoint(sp(acc=(0.5, -0.2, 0.1)), state(heading=1.0), NOW)

    assert t.kind == "accel" and t.position_m is None and t.received_s == NOW
    assert t.accel_m_s2.tolist() == [0.5, -0.2, 0.1] and t.velocity_m_s.tolist() == [0.0] * 3
    # yaw and yaw rate both ignored: the nose follows the track, no yaw angle or rate kept
    assert (t.yaw_mode, t.yaw_rad, t.yaw_rate_rad_s) == ("track", 0.0, 0.0)


@pytest.mark.parametrize("frame", [0, 3, 6, 11])  # GLOBAL, GLOBAL_RELATIVE_ALT, ..._INT, BODY_FRD
def test_an_unsupported_frame_stops(frame: int) -> None:
    assert_hold(interpret_setpoint(sp(frame=frame, acc=(1.0, 0.0, 0.0)), state(), NOW))


def test_the_force_bit_with_the_acceleration_used_stops() -> None:
    assert_hold(interpret_setpoint(sp(mask=ACCEL_ONLY | FORCE, acc=(1.0, 0.0, 0.0)), state(), NOW))


def test_body_frame_is_rotated_by_the_heading_only() -> None:
    """Heading 30 deg: body forward 1, right 2, down 3 is north cos30 - 2 sin30, east
    sin30 + 2 cos30, down 3 (a yaw rotation about the down axis)."""
    t = interpret_setpoint(sp(frame=8, mask=VEL_ONLY, vel=(1.0, 2.0, 3.0)),
                           state(heading=math.radians(30.0)), NOW)

    r3 = math.sqrt(3.0)
    assert t.kind == "velocity"
    np.testing.assert_allclose(t.velocity_m_s, [r3 / 2 - 1.0, 0.5 + r3, 3.0], atol=1e-12)


def test_local_ned_is_not_rotated_whatever_the_heading() -> None:
    t = interpret_setpoint(sp(mask=VEL_ONLY, vel=(1.0, 2.0, 3.0)), state(heading=2.0), NOW)
    assert t.velocity_m_s.tolist() == [1.0, 2.0, 3.0]


def test_offset_and_body_offset_positions_add_the_current_position() -> None:
    pos_only = IGN_VEL | IGN_ACC | IGN_YAW | IGN_YAW_RATE
    here = state(pos=(10.0, 20.0, -5.0), heading=math.pi / 2)
    local = interpret_setpoint(sp(frame=1, mask=pos_only, pos=(1.0, 2.0, -1.0)), here, NOW)
    offset = interpret_setpoint(sp(frame=7, mask=pos_only, pos=(1.0, 2.0, -1.0)), here, NOW)
    body = interpret_setpoint(sp(frame=9, mask=pos_only, pos=(1.0, 2.0, -1.0)), here, NOW)

    assert local.kind == offset.kind == body.kind == "position"
    assert local.position_m is not None and local.position_m.tolist() == [1.0, 2.0, -1.0]
    assert offset.position_m is not None and offset.position_m.tolist() == [11.0, 22.0, -6.0]
    # facing east: forward 1 is east, right 2 is south
    assert body.position_m is not None
    np.testing.assert_allclose(body.position_m, [10.0 - 2.0, 20.0 + 1.0, -6.0], atol=1e-12)


@pytest.mark.parametrize(("mask", "pos", "vel", "acc"), [
    (VEL_ONLY, (0, 0, 0), (math.nan, 0.0, 0.0), (0, 0, 0)),
    (IGN_POS | IGN_YAW | IGN_YAW_RATE, (0, 0, 0), (math.inf, 0.0, 0.0), (0.5, 0.0, 0.0)),  # vel bad, acc fine
    (IGN_ACC | IGN_YAW | IGN_YAW_RATE, (math.nan, 0.0, 0.0), (1.0, 0.0, 0.0), (0, 0, 0)),  # pos bad, vel fine
    (ACCEL_ONLY, (0, 0, 0), (0, 0, 0), (0.0, math.nan, 0.0)),
])
def test_a_non_finite_used_triplet_stops(mask: int, pos: tuple[float, ...], vel: tuple[float, ...],
                                         acc: tuple[float, ...]) -> None:
    # ArduCopter: sane_vel_or_acc_vector (and the position's isnan check) fail -> stop
    assert_hold(interpret_setpoint(sp(mask=mask, pos=pos, vel=vel, acc=acc),  # type: ignore[arg-type]
                                   state(), NOW))


def test_a_non_finite_ignored_triplet_is_not_read() -> None:
    t = interpret_setpoint(sp(mask=ACCEL_ONLY, vel=(math.nan, 0.0, 0.0), acc=(1.0, 0.0, 0.0)),
                           state(), NOW)
    assert t.kind == "accel"


def test_yaw_angle_local_and_body() -> None:
    use_yaw = IGN_POS | IGN_VEL | IGN_YAW_RATE
    local = interpret_setpoint(sp(mask=use_yaw, yaw=0.25), state(heading=0.5), NOW)
    body = interpret_setpoint(sp(frame=8, mask=use_yaw, yaw=0.25), state(heading=0.5), NOW)

    assert (local.yaw_mode, local.yaw_rad) == ("angle", 0.25)
    assert body.yaw_mode == "angle" and body.yaw_rad == pytest.approx(0.75)  # relative to the nose


def test_yaw_rate_when_the_yaw_is_ignored_or_not_finite() -> None:
    ignored = interpret_setpoint(sp(mask=IGN_POS | IGN_VEL | IGN_YAW, yaw=0.3, yaw_rate=0.2),
                                 state(), NOW)
    nan_yaw = interpret_setpoint(sp(mask=IGN_POS | IGN_VEL, yaw=math.nan, yaw_rate=-0.4),
                                 state(), NOW)

    assert (ignored.yaw_mode, ignored.yaw_rad, ignored.yaw_rate_rad_s) == ("rate", 0.0, 0.2)
    assert (nan_yaw.yaw_mode, nan_yaw.yaw_rate_rad_s) == ("rate", -0.4)


def test_simple_and_hold_targets() -> None:
    land = Target.simple("land", 3.0)
    assert (land.kind, land.received_s, land.position_m) == ("land", 3.0, None)
    assert land.accel_m_s2.tolist() == [0.0] * 3 and land.velocity_m_s.tolist() == [0.0] * 3
    assert Target.simple("idle").received_s == 0.0 and Target.hold().received_s == 0.0


# --- control


def test_accel_target_passes_through_as_a_copy() -> None:
    t = Target("accel", np.array([1.0, 2.0, 3.0]), np.zeros(3))
    _, a = control(t, state(vel=(4.0, 0.0, 0.0)), 0.5)
    a[0] = 9.0
    assert t.accel_m_s2.tolist() == [1.0, 2.0, 3.0]


def test_velocity_target_is_a_p_loop_with_feed_forward_on_the_estimate() -> None:
    t = Target("velocity", np.array([0.0, 0.5, 0.0]), np.array([1.0, 0.0, 0.0]))
    _, truth = control(t, state(vel=(0.5, 0.0, 0.0)), 0.5)
    _, est = control(t, state(vel=(0.5, 0.0, 0.0)), 0.5, velocity_est_m_s=np.array([0.0, 0.0, 0.2]))

    np.testing.assert_allclose(truth, [2.0 * 0.5, 0.5, 0.0])  # PSC_VELXY_P 2
    np.testing.assert_allclose(est, [2.0 * 1.0, 0.5, -0.4])


def test_position_target_speed_limited_horizontally_and_in_climb() -> None:
    far = Target("position", np.zeros(3), np.zeros(3), position_m=np.array([30.0, 40.0, -30.0]))
    _, a = control(far, state(pos=(0.0, 0.0, -10.0)), 0.5)
    # P 1: desired (30, 40) m/s clamped to 5 along (0.6, 0.8); climb -20 clamped to -2.5
    np.testing.assert_allclose(a, [2.0 * 3.0, 2.0 * 4.0, 2.0 * -2.5])

    near = Target("position", np.zeros(3), np.array([0.1, 0.0, 0.0]),
                  position_m=np.array([1.0, -2.0, -9.0]))
    _, b = control(near, state(pos=(0.0, 0.0, -10.0), vel=(0.5, 0.0, 0.0)), 0.5)
    np.testing.assert_allclose(b, [2.0 * (1.0 + 0.1 - 0.5), 2.0 * -2.0, 2.0 * 1.0])


def test_land_holds_the_point_where_it_started_and_descends_at_land_speed() -> None:
    t, a = control(Target.simple("land"), state(pos=(3.0, 4.0, -10.0), vel=(0.0, 0.0, 0.1)), 0.5)
    assert t.position_m is not None and t.position_m.tolist() == [3.0, 4.0, -10.0]
    np.testing.assert_allclose(a, [0.0, 0.0, 2.0 * (0.5 - 0.1)])

    t2, a2 = control(t, state(pos=(3.5, 4.0, -9.0), vel=(0.0, 0.0, 0.5)), 0.5)
    assert t2.position_m is not None and t2.position_m.tolist() == [3.0, 4.0, -10.0]
    np.testing.assert_allclose(a2, [2.0 * -0.5, 0.0, 0.0])


def test_idle_and_fall() -> None:
    assert control(Target.simple("idle"), state(vel=(1.0, 0, 0)), 0.5)[1].tolist() == [0.0] * 3
    assert control(Target.simple("fall"), state(), 0.5)[1].tolist() == [0.0, 0.0, G]


def test_hold_brakes_then_captures_the_point_where_it_stopped() -> None:
    moving = state(pos=(1.0, 2.0, -10.0), vel=(0.3, 0.0, 0.0))
    t, a = control(Target.hold(), moving, 0.5, velocity_est_m_s=np.array([0.2, 0.0, 0.0]))
    assert t.position_m is None
    np.testing.assert_allclose(a, [-2.0 * 0.2, 0.0, 0.0])  # braking on the estimate

    slow = state(pos=(1.5, 2.0, -10.0), vel=(0.05, 0.0, 0.0))  # under 0.1 m/s (the truth)
    t, a = control(t, slow, 0.5)
    assert t.position_m is not None and t.position_m.tolist() == [1.5, 2.0, -10.0]
    np.testing.assert_allclose(a, [-2.0 * 0.05, 0.0, 0.0])

    _, a = control(t, state(pos=(2.0, 2.0, -10.0)), 0.5)  # drifted 0.5 m: pulled back
    np.testing.assert_allclose(a, [2.0 * -0.5, 0.0, 0.0])


# --- update_heading and tilt_from_accel


def test_heading_rate_and_angle_limited_to_60_deg_per_s() -> None:
    step = math.radians(6.0)  # 60 deg/s for 0.1 s
    rate = Target("velocity", np.zeros(3), np.zeros(3), yaw_mode="rate", yaw_rate_rad_s=2.0)
    slow = Target("velocity", np.zeros(3), np.zeros(3), yaw_mode="rate", yaw_rate_rad_s=-0.5)
    angle = Target("velocity", np.zeros(3), np.zeros(3), yaw_mode="angle", yaw_rad=1.0)
    close = Target("velocity", np.zeros(3), np.zeros(3), yaw_mode="angle", yaw_rad=0.05)

    assert update_heading(rate, state(), 0.1) == pytest.approx(step)
    assert update_heading(slow, state(), 0.1) == pytest.approx(-0.05)
    assert update_heading(angle, state(), 0.1) == pytest.approx(step)
    assert update_heading(close, state(), 0.1) == pytest.approx(0.05)
    # the short way round, wrapped: from 179 deg to -179 deg is +2 deg
    wrap = Target("velocity", np.zeros(3), np.zeros(3), yaw_mode="angle",
                  yaw_rad=math.radians(-179.0))
    assert update_heading(wrap, state(heading=math.radians(179.0)), 0.1) == \
        pytest.approx(math.radians(-179.0))


def test_heading_tracks_the_velocity_above_1_m_s_and_holds_otherwise() -> None:
    track = Target("accel", np.zeros(3), np.zeros(3), yaw_mode="track")
    hold = Target("accel", np.zeros(3), np.zeros(3), yaw_mode="hold")
    east = state(vel=(0.0, 2.0, 0.0), heading=math.pi / 2 - 0.01)

    assert update_heading(track, east, 0.1) == pytest.approx(math.pi / 2)
    assert update_heading(track, state(vel=(0.0, 0.9, 5.0), heading=0.3), 0.1) == 0.3
    assert update_heading(track, state(vel=(0.0, 1.0, 0.0), heading=0.3), 0.1) == 0.3  # not above
    assert update_heading(hold, east, 0.1) == math.pi / 2 - 0.01


def test_tilt_for_forward_and_rightward_acceleration() -> None:
    roll, pitch = tilt_from_accel(np.array([G, 0.0, 0.0]), 0.0)
    assert (roll, pitch) == pytest.approx((0.0, -math.pi / 4))  # nose down 45 deg
    roll, pitch = tilt_from_accel(np.array([0.0, G, 0.0]), 0.0)
    assert (roll, pitch) == pytest.approx((math.pi / 4, 0.0))  # right roll 45 deg
    roll, pitch = tilt_from_accel(np.array([0.0, G, 0.0]), math.pi / 2)  # east is forward now
    assert (roll, pitch) == pytest.approx((0.0, -math.pi / 4), abs=1e-12)
    roll, pitch = tilt_from_accel(np.array([0.0, 0.0, -G]), 0.0)  # climbing at 1 g: level
    assert (roll, pitch) == pytest.approx((0.0, 0.0))


@pytest.mark.parametrize(("mask", "kind"), [
    (IGN_ACC | IGN_YAW | IGN_YAW_RATE, "position"),  # pos + vel: position with feed-forward
    (IGN_YAW | IGN_YAW_RATE, "position"),            # pos + vel + acc: the same
    (IGN_POS | IGN_YAW | IGN_YAW_RATE, "velocity"),  # vel + acc feed-forward
    (IGN_VEL | IGN_YAW | IGN_YAW_RATE, "hold"),      # pos + acc: not a combination it takes
    (IGN_POS | IGN_VEL | IGN_ACC | IGN_YAW | IGN_YAW_RATE, "hold"),  # nothing used
])
def test_which_triplet_combinations_are_taken(mask: int, kind: str) -> None:
    t = interpret_setpoint(sp(mask=mask, pos=(1.0, 2.0, -3.0), vel=(0.5, 0.0, 0.0),
                              acc=(0.0, 0.1, 0.0)), state(), NOW)
    if kind == "hold":
        assert_hold(t)
        return
    assert t.kind == kind and t.received_s == NOW
    if kind == "position":
        assert t.position_m is not None and t.position_m.tolist() == [1.0, 2.0, -3.0]
        assert t.velocity_m_s.tolist() == [0.5, 0.0, 0.0]
    else:
        assert t.position_m is None and t.velocity_m_s.tolist() == [0.5, 0.0, 0.0]
        assert t.accel_m_s2.tolist() == [0.0, 0.1, 0.0]


def test_tilt_combined_and_off_the_axes() -> None:
    # facing east, a northward push is to the left: roll left 45 deg
    assert tilt_from_accel(np.array([G, 0.0, 0.0]), math.pi / 2) == \
        pytest.approx((-math.pi / 4, 0.0), abs=1e-12)
    # forward and climbing at 1 g each: thrust along (1, 0, 2) g, pitch atan(1/2) nose down
    assert tilt_from_accel(np.array([G, 0.0, -G]), 0.0) == pytest.approx((0.0, -math.atan(0.5)))
    # forward and right at 1 g each: pitch 45 deg; roll from the pitched thrust, atan(1/sqrt 2)
    assert tilt_from_accel(np.array([G, G, 0.0]), 0.0) == \
        pytest.approx((math.atan(1 / math.sqrt(2.0)), -math.pi / 4))
