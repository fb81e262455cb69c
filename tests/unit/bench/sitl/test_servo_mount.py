"""``--mount servo``: ArduCopter's servo gimbal read back from its pulses, and the render pose.

Expected values are worked out by hand from the parameter definitions (SRV_Channels::move_servo:
pulse = SERVOn_MIN + v (SERVOn_MAX - SERVOn_MIN), v = (angle - MIN) / (MAX - MIN)) and from
plain geometry (a camera pitched down by p looking north has its optical axis (cos p, 0, sin p)
in NED), never from the code under test.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bench.sitl.cli import parse_args
from bench.sitl.errors import SetupError
from bench.sitl.render_camera import write_camera_file
from bench.sitl.scenario import build_scenario
from bench.sitl.servo_mount import (
    MOUNT,
    ServoAxis,
    ServoMountState,
    camera_rotation,
    mount_params,
    reported_rotation,
    rotation_angle_deg,
)
from companion.detect.camera_file import load_camera

D = math.radians


def _q(roll_deg: float, pitch_deg: float, yaw_deg: float) -> np.ndarray:
    """ZYX Euler -> [w, x, y, z], written out here (not the project's helper)."""
    cr, sr = math.cos(D(roll_deg) / 2), math.sin(D(roll_deg) / 2)
    cp, sp = math.cos(D(pitch_deg) / 2), math.sin(D(pitch_deg) / 2)
    cy, sy = math.cos(D(yaw_deg) / 2), math.sin(D(yaw_deg) / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


@pytest.mark.parametrize(("pwm", "angle"), [
    (800, -90.0), (2200, 20.0), (1500, -35.0),  # -90 + 700/1400 * 110
    (1372, -45.05714285714286),                 # -90 + 572/1400 * 110
    (700, -90.0), (2300, 20.0),                 # clamped to the pulse range
])
def test_tilt_pulse_to_angle_by_the_parameter_ranges(pwm: int, angle: float) -> None:
    tilt = MOUNT.tilt  # SERVO6_MIN 800, SERVO6_MAX 2200, MNT1_PITCH_MIN -90, MNT1_PITCH_MAX 20
    assert tilt.angle_deg(pwm) == pytest.approx(angle, abs=1e-9)


@pytest.mark.parametrize(("pwm", "angle"), [(1500, 0.0), (2200, 180.0), (800, -180.0),
                                            (1850, 90.0), (1150, -90.0), (1501, 360.0 / 1400)])
def test_pan_pulse_to_angle(pwm: int, angle: float) -> None:
    assert MOUNT.pan.angle_deg(pwm) == pytest.approx(angle, abs=1e-9)


def test_reversed_servo_and_roll_axis() -> None:
    rev = ServoAxis(5, 8, 1000, 2000, -30.0, 30.0, reversed=True)
    assert rev.angle_deg(1000) == pytest.approx(30.0)
    assert rev.angle_deg(1250) == pytest.approx(15.0)  # v = 0.25 -> 1 - v = 0.75 -> -30 + 45
    assert MOUNT.roll.angle_deg(1150) == pytest.approx(-15.0)  # -30 + 350/1400 * 60


def test_the_firmware_pulse_for_minus_45_deg_reads_back_within_one_step() -> None:
    # move_servo(-450 decideg, -900, 200): v = 450/1100, pulse = int(800 + v * 1400) = 1372.
    assert MOUNT.tilt.angle_deg(1372) == pytest.approx(-45.0, abs=MOUNT.tilt.step_deg())
    assert MOUNT.tilt.step_deg() == pytest.approx(110.0 / 1400)


def test_mount_params_name_the_servo_functions_and_ranges() -> None:
    p = mount_params()
    assert p["MNT1_TYPE"] == 1
    assert (p["SERVO5_FUNCTION"], p["SERVO6_FUNCTION"], p["SERVO7_FUNCTION"]) == (8, 7, 6)
    assert (p["MNT1_PITCH_MIN"], p["MNT1_PITCH_MAX"]) == (-90.0, 20.0)
    assert (p["MNT1_YAW_MIN"], p["MNT1_YAW_MAX"]) == (-180.0, 180.0)
    assert all(800 <= p[f"SERVO{c}_{k}"] <= 2200 for c in (5, 6, 7) for k in ("MIN", "MAX", "TRIM"))


def test_tilt_down_on_a_level_vehicle_facing_east() -> None:
    r = camera_rotation(_q(0, 0, 90), 0.0, D(-30), 0.0)
    assert r[:, 2] == pytest.approx([0.0, math.cos(D(30)), math.sin(D(30))], abs=1e-9)
    assert r[:, 0] == pytest.approx([-1.0, 0.0, 0.0], abs=1e-9)  # image right = body right = south


def test_pan_is_applied_before_tilt() -> None:
    # Pan 90 right, then tilt 30 down: the axis is east and 30 deg down. Tilting first, then
    # panning about the body's z, would look straight east.
    r = camera_rotation(_q(0, 0, 0), 0.0, D(-30), D(90))
    assert r[:, 2] == pytest.approx([0.0, math.cos(D(30)), math.sin(D(30))], abs=1e-9)


def test_vehicle_lean_adds_to_the_servo_angles() -> None:
    # Nose up 10 deg and tilt -40: the camera is 30 deg below the horizon, looking north.
    r = camera_rotation(_q(0, 10, 0), 0.0, D(-40), 0.0)
    assert r[:, 2] == pytest.approx([math.cos(D(30)), 0.0, math.sin(D(30))], abs=1e-9)
    # Rolled 20 deg right, the roll servo -20 levels an untilted camera: image right is east.
    r = camera_rotation(_q(20, 0, 0), D(-20), 0.0, 0.0)
    assert r[:, 0] == pytest.approx([0.0, 1.0, 0.0], abs=1e-9)
    assert r[:, 2] == pytest.approx([1.0, 0.0, 0.0], abs=1e-9)
    # Tilted 90 down, the roll servo turns about the optical axis (vertical), not the body's x:
    # rolled 20 right, image right is 20 deg below the horizon toward east... undone by -20.
    r = camera_rotation(_q(0, 0, 0), D(20), D(-90), 0.0)
    assert r[:, 2] == pytest.approx([0.0, 0.0, 1.0], abs=1e-9)
    assert r[:, 0] == pytest.approx([-math.sin(D(20)), math.cos(D(20)), 0.0], abs=1e-9)


def test_the_report_read_as_horizon_referenced_misses_the_lean() -> None:
    # ArduCopter reports the servo angles (tilt -40) with horizon flags; with the vehicle 10
    # deg nose up the camera truly looks 30 deg down: read by the flags, 10 deg off; read as
    # body-relative and composed with the vehicle's attitude, right.
    truth = camera_rotation(_q(0, 10, 0), 0.0, D(-40), 0.0)
    assert rotation_angle_deg(truth, reported_rotation(_q(0, -40, 0), _q(0, 10, 0), "horizon")) \
        == pytest.approx(10.0, abs=1e-6)
    assert rotation_angle_deg(truth, reported_rotation(_q(0, -40, 0), _q(0, 10, 0), "body")) \
        == pytest.approx(0.0, abs=1e-5)
    level = camera_rotation(_q(0, 0, 35), 0.0, D(-40), D(15))
    for frame in ("horizon", "body"):
        got = reported_rotation(_q(0, -40, 15), _q(0, 0, 35), frame)
        assert rotation_angle_deg(level, got) == pytest.approx(0.0, abs=1e-5)


class _Msg:
    def __init__(self, kind: str, **fields: Any) -> None:
        self._kind = kind
        self.__dict__.update(fields)

    def get_type(self) -> str:
        return self._kind


class _Link:
    def __init__(self) -> None:
        self.sent: list[tuple[Any, ...]] = []

    def send(self, fn: Any) -> None:
        outer = self

        class _Mav:
            def command_long_send(self, *a: Any) -> None:
                outer.sent.append(a)
        fn(_Mav())

    def message_interval(self, name: str, hz: float) -> None:
        pass


def test_state_renders_from_the_pulses_and_points_until_told_to_stop() -> None:
    link = _Link()
    st = ServoMountState(link)
    assert st.true_rotation(_q(0, 0, 0)) is None
    st.tap(_Msg("SERVO_OUTPUT_RAW", port=0, servo5_raw=1500, servo6_raw=1000, servo7_raw=1850), 1.0)
    # tilt -90 + 200/1400 * 110 = -74.2857; pan 90
    r = st.true_rotation(_q(0, 0, 0))
    assert r is not None
    tilt = D(-90 + 200 / 1400 * 110)
    assert r[:, 2] == pytest.approx([0.0, math.cos(tilt), -math.sin(tilt)], abs=1e-9)
    st.point(10.0, D(-45), D(30))
    st.point(10.1, D(-45), D(30))  # within POINT_EVERY_S: not sent again
    assert len(link.sent) == 1
    assert link.sent[0][2:6] == (1000, 0, pytest.approx(-45.0), pytest.approx(30.0))
    assert link.sent[0][8] == 16  # GIMBAL_MANAGER_FLAGS_YAW_LOCK
    st.pilot_points = False
    st.point(20.0, D(-45), D(30))
    assert len(link.sent) == 1


def test_mount_servo_needs_render_ardupilot_and_launch() -> None:
    base = ["--autopilot", "ardupilot", "--camera", "render", "--mount", "servo"]
    assert parse_args(base).mount == "servo"
    for bad in (["--autopilot", "px4", "--camera", "render", "--mount", "servo"],
                ["--autopilot", "ardupilot", "--mount", "servo"], [*base, "--connect"]):
        with pytest.raises(SystemExit):
            parse_args(bad)


def test_state_measures_the_report_and_the_ekf_against_the_truth() -> None:
    st = ServoMountState(_Link(), gimbal_frame="body")
    st.tap(_Msg("SERVO_OUTPUT_RAW", port=0, servo5_raw=1500, servo6_raw=1372, servo7_raw=1500), 1.0)
    # ArduCopter demanded tilt -45 (the pulse says -45.057); its EKF says yaw 11, the truth 10.
    st.tap(_Msg("GIMBAL_DEVICE_ATTITUDE_STATUS", q=list(_q(0, -45, 0)), flags=60), 1.0)
    st.tap(_Msg("ATTITUDE", roll=0.0, pitch=0.0, yaw=D(11.0)), 1.0)
    r = st.true_rotation(_q(0, 0, 10))
    assert r is not None
    err = st.attitude_error_deg(r, _q(0, 0, 10))
    # Tilt 0.057 deg and yaw 1 deg apart: about sqrt(1 + 0.057^2 ...) deg, at least the yaw.
    assert err is not None and 1.0 <= err < 1.01
    got = st.summary()
    assert got["ekf_vs_true_deg"]["p50"] == pytest.approx(1.0, abs=1e-3)
    assert got["frames_compared"] == 1


def test_servo_camera_file_reads_the_report_as_body_with_its_sigma(tmp_path: Path) -> None:
    args = parse_args(["--autopilot", "ardupilot", "--camera", "render", "--mount", "servo"])
    world = build_scenario(args)
    path = tmp_path / "camera.yaml"
    write_camera_file(world, path, bench_zenoh_port=7001, detect_zenoh_port=7002, gimbal_port=7003,
                      bearings_key="homing/bearings", rate_hz=30.0, mount="servo",
                      gimbal_frame="body", attitude_sigma_deg=2.0)
    setup = load_camera(path)
    assert setup.attitude.source == "gimbal" and setup.attitude.gimbal_frame == "body"
    assert setup.file.attitude.sigma_deg == 2.0
    assert setup.file.attitude.mavlink_url == "tcp:127.0.0.1:5763"


def test_detect_servo_model_goes_to_the_camera_file(tmp_path: Path) -> None:
    base = ["--autopilot", "ardupilot", "--launch", "--camera", "render", "--mount", "servo",
            "--servo-slew-deg-s", "300", "--servo-delay-ms", "20"]
    args = parse_args([*base, "--detect-servo-model"])
    assert args.detect_servo_model and not parse_args(base).detect_servo_model
    with pytest.raises(SystemExit):
        parse_args(["--autopilot", "ardupilot", "--detect-servo-model"])
    world = build_scenario(args)
    path = tmp_path / "camera.yaml"
    write_camera_file(world, path, bench_zenoh_port=7001, detect_zenoh_port=7002, gimbal_port=7003,
                      bearings_key="homing/bearings", rate_hz=30.0, mount="servo",
                      gimbal_frame="body", attitude_sigma_deg=0.6, servo_model=(300.0, 20.0))
    servo = load_camera(path).attitude.servo
    assert servo is not None and (servo.slew_deg_s, servo.delay_s) == (300.0, 0.020)
    write_camera_file(world, path, bench_zenoh_port=7001, detect_zenoh_port=7002, gimbal_port=7003,
                      bearings_key="homing/bearings", rate_hz=30.0, mount="servo",
                      gimbal_frame="body", servo_model=(math.inf, 0.0))
    assert load_camera(path).attitude.servo is None  # instant servos: no model


def test_the_detectors_model_can_be_set_off_its_servo() -> None:
    base = ["--autopilot", "ardupilot", "--launch", "--camera", "render", "--mount", "servo",
            "--servo-slew-deg-s", "300", "--servo-delay-ms", "20"]
    assert parse_args([*base, "--detect-servo-model"]).detect_servo == (300.0, 20.0)
    assert parse_args(base).detect_servo is None
    got = parse_args([*base, "--detect-servo-model", "--detect-servo-slew-deg-s", "200",
                      "--detect-servo-delay-ms", "30"]).detect_servo
    assert got == (200.0, 30.0)
    for bad in ([*base, "--detect-servo-slew-deg-s", "200"],
                [*base, "--detect-servo-model", "--detect-servo-slew-deg-s", "0"]):
        with pytest.raises(SystemExit):
            parse_args(bad)


def test_attitude_hz_sets_the_report_rates() -> None:
    base = ["--autopilot", "ardupilot", "--camera", "render", "--mount", "servo", "--launch"]
    assert parse_args(base).attitude_hz is None  # the detector at --rate-hz, the bench at 30
    assert parse_args([*base, "--attitude-hz", "50"]).attitude_hz == 50.0
    with pytest.raises(SystemExit):
        parse_args([*base, "--attitude-hz", "0"])
    asked: list[tuple[str, float]] = []

    class _Rates(_Link):
        def message_interval(self, name: str, hz: float) -> None:
            asked.append((name, hz))

    with pytest.raises(SetupError):  # no servo outputs come: it asks for them, then gives up
        ServoMountState(_Rates(), stream_hz=50.0).wait_up(0.01)
    assert asked and {hz for _, hz in asked} == {50.0}
