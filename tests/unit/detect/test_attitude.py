"""Attitude at capture time: clock offset, interpolation, gimbal frames, mount, fallback."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.detect.attitude import (
    AttitudeConfig,
    AttitudeEstimator,
    AttitudeHistory,
    ClockOffset,
    GimbalStatus,
    VehicleAttitude,
    yaw_in_earth_frame,
)
from companion.detect.geometry import quat_from_euler, yaw_of
from companion.protocol.bearing_codec import quaternion_matrix

EARTH = 16 | 64
VEHICLE = 32
UNIX0 = 1_765_540_000.0


def axis_of(q: np.ndarray) -> np.ndarray:
    """The optical axis (optical z) in NED."""
    return quaternion_matrix(q) @ np.array([0.0, 0.0, 1.0])


def test_clock_offset_is_the_least_delayed_message() -> None:
    c = ClockOffset()
    for boot, delay in [(1.0, 0.030), (1.02, 0.004), (1.04, 0.050)]:
        c.update(boot, UNIX0 + boot + delay)
    assert c.offset_s == pytest.approx(UNIX0 + 0.004)


def test_clock_offset_forgets_outside_the_window_and_on_reboot() -> None:
    c = ClockOffset(window_s=1.0)
    c.update(1.0, UNIX0 + 1.0)
    c.update(3.0, UNIX0 + 3.5)  # the first sample is 2.5 s old now
    assert c.offset_s == pytest.approx(UNIX0 + 0.5)
    c.update(0.1, UNIX0 + 4.0)  # boot time went back: a reboot
    assert c.resets == 1 and c.offset_s == pytest.approx(UNIX0 + 3.9)


def test_clock_offset_follows_a_step_within_a_second_but_not_a_late_message() -> None:
    c = ClockOffset()
    for n in range(500):  # 5 s at 100 Hz, 2 ms of delay
        c.update(0.01 * n, UNIX0 + 0.01 * n + 0.002)
    c.update(5.0, UNIX0 + 5.0 + 0.3)  # one message 300 ms late
    assert c.offset_s == pytest.approx(UNIX0 + 0.002)
    for n in range(1, 150):  # the clock steps: 0.5 s more between boot and UNIX time
        c.update(5.0 + 0.01 * n, UNIX0 + 5.5 + 0.01 * n + 0.002)
    assert c.steps >= 1 and c.offset_s == pytest.approx(UNIX0 + 0.502)


def test_history_interpolates_and_holds_within_max_age() -> None:
    h = AttitudeHistory()
    h.add(10.0, quat_from_euler(0.0, 0.0, 0.0))
    h.add(10.1, quat_from_euler(0.0, 0.0, 0.2))
    mid = h.at(10.05, 0.05)
    assert mid is not None and yaw_of(mid) == pytest.approx(0.1)
    held = h.at(10.14, 0.05)
    assert held is not None and yaw_of(held) == pytest.approx(0.2)
    assert h.at(10.2, 0.05) is None and h.at(9.9, 0.05) is None
    h.add(10.05, quat_from_euler(0.0, 0.0, 1.0))  # out of order: dropped
    again = h.at(10.05, 0.05)
    assert again is not None and yaw_of(again) == pytest.approx(0.1)


def test_history_does_not_bridge_a_long_gap() -> None:
    h = AttitudeHistory()
    h.add(0.0, quat_from_euler(0.0, 0.0, 0.0))
    h.add(2.0, quat_from_euler(0.0, 0.0, 1.0))
    assert h.at(1.0, 0.2) is None
    assert h.at(0.1, 0.2) is not None


@pytest.mark.parametrize(("flags", "earth"), [(64, True), (32, False), (16, True), (0, False),
                                              (16 | 32, False)])
def test_yaw_frame_flags(flags: int, earth: bool) -> None:
    assert yaw_in_earth_frame(flags) is earth


def feed(est: AttitudeEstimator, boot: float, q: np.ndarray, flags: int = EARTH,
         delta: float = math.nan) -> None:
    est.on_gimbal(GimbalStatus(boot, q, flags, delta), UNIX0 + boot)


def test_earth_frame_gimbal_gives_its_axis() -> None:
    est = AttitudeEstimator(AttitudeConfig())
    q = quat_from_euler(0.0, math.radians(-60.0), math.radians(30.0))
    feed(est, 5.0, q)
    got = est.q_ned_camera(UNIX0 + 5.0)
    assert got is not None and got[1] == "gimbal"
    want = np.array([math.cos(math.radians(60)) * math.cos(math.radians(30)),
                     math.cos(math.radians(60)) * math.sin(math.radians(30)),
                     math.sin(math.radians(60))])
    assert np.allclose(axis_of(got[0]), want)


def test_vehicle_frame_gimbal_is_rotated_by_delta_yaw_or_the_vehicle_yaw() -> None:
    rel = quat_from_euler(0.0, math.radians(-45.0), math.radians(10.0))
    est = AttitudeEstimator(AttitudeConfig())
    feed(est, 1.0, rel, VEHICLE, delta=math.radians(80.0))
    got = est.q_ned_camera(UNIX0 + 1.0)
    assert got is not None
    assert math.degrees(math.atan2(*axis_of(got[0])[[1, 0]])) == pytest.approx(90.0)
    est2 = AttitudeEstimator(AttitudeConfig())
    feed(est2, 1.0, rel, VEHICLE)  # no delta_yaw and no ATTITUDE yet: dropped
    assert est2.gimbal_dropped_no_yaw == 1 and est2.q_ned_camera(UNIX0 + 1.0) is None
    est2.on_vehicle(VehicleAttitude(1.1, quat_from_euler(0.05, -0.02, math.radians(-100.0))),
                    UNIX0 + 1.1)
    feed(est2, 1.12, rel, VEHICLE)
    got2 = est2.q_ned_camera(UNIX0 + 1.12)
    assert got2 is not None
    assert math.degrees(math.atan2(*axis_of(got2[0])[[1, 0]])) == pytest.approx(-90.0, abs=1e-6)


def test_body_frame_gimbal_is_composed_with_the_whole_vehicle_attitude() -> None:
    # ArduPilot's servo mount: tilt -40 relative to an airframe 10 deg nose up and heading 90:
    # the camera looks east, 30 deg below the horizon (the flags, horizon, would say 40).
    rel = quat_from_euler(0.0, math.radians(-40.0), 0.0)
    est = AttitudeEstimator(AttitudeConfig(gimbal_frame="body"))
    feed(est, 1.0, rel, 60)  # ArduCopter's flags: ROLL_LOCK | PITCH_LOCK | YAW_LOCK | IN_VEHICLE
    assert est.gimbal_dropped_no_yaw == 1 and est.q_ned_camera(UNIX0 + 1.0) is None
    est.on_vehicle(VehicleAttitude(1.1, quat_from_euler(0.0, math.radians(10.0), math.radians(90.0))),
                   UNIX0 + 1.1)
    feed(est, 1.12, rel, 60)
    got = est.q_ned_camera(UNIX0 + 1.12)
    assert got is not None
    c30, s30 = math.cos(math.radians(30.0)), math.sin(math.radians(30.0))
    assert axis_of(got[0]) == pytest.approx([0.0, c30, s30], abs=1e-9)
    horizon = AttitudeEstimator(AttitudeConfig())
    horizon.on_vehicle(VehicleAttitude(1.1, quat_from_euler(0.0, math.radians(10.0), math.radians(90.0))),
                       UNIX0 + 1.1)
    feed(horizon, 1.12, rel, 60)
    got_h = horizon.q_ned_camera(UNIX0 + 1.12)
    assert got_h is not None
    c40, s40 = math.cos(math.radians(40.0)), math.sin(math.radians(40.0))
    assert axis_of(got_h[0]) == pytest.approx([0.0, c40, s40], abs=1e-9)


def test_mount_earth_body_and_fallback() -> None:
    mount = quat_from_euler(0.0, math.radians(-90.0), 0.0)
    est = AttitudeEstimator(AttitudeConfig(source="mount", q_mount=mount, mount_frame="earth"))
    got = est.q_ned_camera(UNIX0)
    assert got is not None and np.allclose(axis_of(got[0]), [0, 0, 1])
    fwd = quat_from_euler(0.0, 0.0, 0.0)
    body = AttitudeEstimator(AttitudeConfig(source="mount", q_mount=fwd, mount_frame="body"))
    assert body.q_ned_camera(UNIX0 + 2.0) is None  # no vehicle attitude yet
    body.on_vehicle(VehicleAttitude(2.0, quat_from_euler(0.0, 0.0, math.radians(90.0))),
                    UNIX0 + 2.0)
    got_b = body.q_ned_camera(UNIX0 + 2.0)
    assert got_b is not None and np.allclose(axis_of(got_b[0]), [0, 1, 0])  # nose east
    fb = AttitudeEstimator(AttitudeConfig(fallback="mount", q_mount=mount, mount_frame="earth"))
    feed(fb, 1.0, fwd)
    assert fb.q_ned_camera(UNIX0 + 1.0)[1] == "gimbal"  # type: ignore[index]
    assert fb.q_ned_camera(UNIX0 + 5.0)[1] == "mount"  # type: ignore[index]
    none = AttitudeEstimator(AttitudeConfig(fallback="none"))
    feed(none, 1.0, fwd)
    assert none.q_ned_camera(UNIX0 + 5.0) is None


def test_capture_time_interpolation_uses_the_boot_clock_offset() -> None:
    est = AttitudeEstimator(AttitudeConfig())
    # The autopilot booted 1000 s before UNIX0; messages arrive 3-20 ms late.
    for n, delay in enumerate([0.02, 0.003, 0.01, 0.015]):
        boot = 1000.0 + 0.1 * n
        yaw = math.radians(10.0 * n)
        est.on_gimbal(GimbalStatus(boot, quat_from_euler(0.0, 0.0, yaw), EARTH),
                      UNIX0 + 0.1 * n + delay)
    # Capture 0.15 s after the first sample, on the UNIX clock: yaw 15 deg (with the
    # offset estimate 3 ms late, the interpolated yaw is off by 0.3 deg at most).
    got = est.q_ned_camera(UNIX0 + 0.15 + 0.003)
    assert got is not None
    yaw = math.degrees(math.atan2(*axis_of(got[0])[[1, 0]]))
    assert yaw == pytest.approx(15.0, abs=0.05)


def test_frame_source_uses_the_message_truth_only() -> None:
    est = AttitudeEstimator(AttitudeConfig(source="frame"))
    assert est.q_ned_camera(UNIX0) is None
    q = quat_from_euler(0.0, 0.0, 1.0)
    got = est.q_ned_camera(UNIX0, q)
    assert got is not None and got[1] == "frame" and np.allclose(got[0], q)
