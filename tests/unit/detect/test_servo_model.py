"""The servo model of a gimbal without feedback (companion.detect.servo_model) and the
detector's attitude through it (``attitude.servo_slew_deg_s`` / ``servo_delay_ms``).

The expected angles are the step response worked out by hand: a step of A deg demanded at t0
to a servo of latency d and slew rate w stays put until t0 + d, then ramps at w, and holds the
new angle from t0 + d + A / w.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion.detect.attitude import AttitudeConfig, AttitudeEstimator, GimbalStatus, VehicleAttitude
from companion.detect.camera_file import build_camera
from companion.detect.geometry import quat_from_euler
from companion.detect.servo_model import ServoDynamics, ServoLag, servo_angles
from companion.errors import ConfigError
from companion.protocol.bearing_codec import quaternion_matrix

D = math.radians
UNIX0 = 1_765_540_000.0
TOL_DEG = 1e-3
"""On the UNIX axis a double resolves 2.4e-7 s near UNIX0: at 300 deg/s, 7e-5 deg."""


def _deg(angles: tuple[float, ...] | None) -> list[float]:
    assert angles is not None
    return [math.degrees(a) for a in angles]


def test_step_response_waits_the_delay_then_ramps_at_the_slew_rate() -> None:
    lag = ServoLag(ServoDynamics(slew_deg_s=120.0, delay_s=0.040))
    assert lag.angles_at(0.0) is None
    lag.command(0.0, (0.0,))
    lag.command(1.0, (D(30.0),))
    # t0 = 1.0: still at 0 until 1.04; 120 deg/s from there; 30 deg reached at 1.04 + 0.25.
    for t, want in ((1.0, 0.0), (1.039, 0.0), (1.09, 6.0), (1.19, 18.0), (1.289, 29.88),
                    (1.29, 30.0), (2.0, 30.0)):
        assert _deg(lag.angles_at(t))[0] == pytest.approx(want, abs=1e-6), t


def test_a_single_late_look_sees_the_same_angle_as_many() -> None:
    dyn = ServoDynamics(slew_deg_s=120.0, delay_s=0.040)
    sparse, dense = ServoLag(dyn), ServoLag(dyn)
    for lag in (sparse, dense):
        lag.command(0.0, (0.0,))
        lag.command(1.0, (D(30.0),))
    for i in range(1, 21):
        dense.angles_at(1.0 + 0.01 * i)
    # 1.2 s: 0.16 s of ramp at 120 deg/s = 19.2 deg
    assert _deg(sparse.angles_at(1.2))[0] == pytest.approx(19.2, abs=1e-6)
    assert _deg(dense.angles_at(1.2))[0] == pytest.approx(19.2, abs=1e-6)


def test_a_new_command_during_the_delay_acts_in_its_turn() -> None:
    lag = ServoLag(ServoDynamics(slew_deg_s=120.0, delay_s=0.040))
    lag.command(0.0, (0.0,))
    lag.command(1.00, (D(30.0),))  # acts at 1.04
    lag.command(1.02, (D(10.0),))  # acts at 1.06, when the servo is at 120 * 0.02 = 2.4 deg
    assert _deg(lag.angles_at(1.06))[0] == pytest.approx(2.4, abs=1e-6)
    assert _deg(lag.angles_at(1.10))[0] == pytest.approx(2.4 + 4.8, abs=1e-6)
    assert _deg(lag.angles_at(1.20))[0] == pytest.approx(10.0, abs=1e-6)  # 10 at 1.06 + 7.6/120


def test_axes_move_alone_and_both_ways() -> None:
    lag = ServoLag(ServoDynamics(slew_deg_s=120.0, delay_s=0.0))
    lag.command(0.0, (0.0, D(-10.0), D(50.0)))
    lag.command(0.0, (D(6.0), D(-100.0), D(50.0)))
    # roll +6 in 0.05 s; tilt -90 in 0.75 s; pan unchanged
    assert _deg(lag.angles_at(0.05)) == pytest.approx([6.0, -16.0, 50.0], abs=1e-6)
    assert _deg(lag.angles_at(0.5)) == pytest.approx([6.0, -70.0, 50.0], abs=1e-6)
    assert _deg(lag.angles_at(0.75)) == pytest.approx([6.0, -100.0, 50.0], abs=1e-6)


def test_a_look_back_is_exact_within_the_rewind_and_held_before_it() -> None:
    # A frame captured before the newest one asked about: the ramp of the step above at that
    # time, not the newest position; beyond rewind_s the oldest state kept.
    lag = ServoLag(ServoDynamics(slew_deg_s=100.0, delay_s=0.0), rewind_s=0.5)
    lag.command(0.0, (0.0,))
    lag.command(0.0, (D(90.0),))
    assert _deg(lag.angles_at(0.9))[0] == pytest.approx(90.0, abs=1e-6)
    assert _deg(lag.angles_at(0.5))[0] == pytest.approx(50.0, abs=1e-6)  # 0.4 s back: exact
    assert _deg(lag.angles_at(0.3))[0] == pytest.approx(40.0, abs=1e-6)  # 0.6 s back: at 0.4 s


def test_the_queue_is_bounded_without_looks() -> None:
    lag = ServoLag(ServoDynamics(slew_deg_s=100.0, delay_s=0.02), rewind_s=1.0)
    lag.command(0.0, (0.0,))
    for i in range(1, 2001):  # 40 s of 50 Hz demands, alternating, never asked
        lag.command(0.02 * i, (D(float(i % 2)),))
    assert len(lag._pending) < 60  # about 1 s of demands kept
    # the last demand (0 deg at 40.0, acting at 40.02) after a 1-deg one reached at 40.01
    assert _deg(lag.angles_at(40.05))[0] == pytest.approx(0.0, abs=1e-6)


def test_the_default_is_the_instant_servo() -> None:
    dyn = ServoDynamics()
    assert dyn.instant and dyn.describe() == {"slew_deg_s": None, "delay_ms": 0.0}
    lag = ServoLag(dyn)
    lag.command(0.0, (0.0,))
    lag.command(1.0, (D(170.0),))
    assert _deg(lag.angles_at(1.0))[0] == pytest.approx(170.0)


@pytest.mark.parametrize(("slew", "delay"), [(0.0, 0.0), (-5.0, 0.0), (math.nan, 0.0),
                                             (100.0, -0.01), (100.0, math.inf)])
def test_bad_dynamics_are_refused(slew: float, delay: float) -> None:
    with pytest.raises(ValueError, match="servo slew"):
        ServoDynamics(slew, delay)


@pytest.mark.parametrize("angles_deg", [(0.0, 0.0, 0.0), (5.0, -35.0, 120.0), (-20.0, 15.0, -170.0),
                                        (3.0, -89.9, 45.0), (-29.0, -60.0, 179.5)])
def test_servo_angles_invert_from_euler(angles_deg: tuple[float, float, float]) -> None:
    got = servo_angles(quat_from_euler(*(D(a) for a in angles_deg)))
    assert _deg(got) == pytest.approx(list(angles_deg), abs=1e-7)


@pytest.mark.parametrize("pitch_deg", [-90.0, 90.0])
def test_servo_angles_at_the_lock_keep_the_roll_and_the_attitude(pitch_deg: float) -> None:
    # Straight down or up: from_euler(2, -90, 50) = from_euler(r, -90, 52 - r) for any r
    # (roll and pan turn about the same axis: the sum is what counts; straight up, pan - roll).
    q = quat_from_euler(D(2.0), D(pitch_deg), D(50.0))
    roll, tilt, pan = servo_angles(q, previous_roll_rad=D(-1.0))
    assert math.degrees(roll) == pytest.approx(-1.0)
    assert math.degrees(tilt) == pytest.approx(pitch_deg, abs=1e-6)
    want_pan = 53.0 if pitch_deg < 0 else 47.0
    assert math.degrees(pan) == pytest.approx(want_pan, abs=1e-6)
    again = quat_from_euler(roll, tilt, pan)
    assert abs(float(again @ q)) == pytest.approx(1.0, abs=1e-12)  # the same rotation


# --- the detector's attitude through the model ---------------------------------------------

def _axis(q: np.ndarray) -> np.ndarray:
    return quaternion_matrix(q) @ np.array([0.0, 0.0, 1.0])  # optical axis, NED


def _estimator(slew: float, delay_s: float) -> AttitudeEstimator:
    est = AttitudeEstimator(AttitudeConfig(gimbal_frame="body", max_age_s=0.2,
                                           servo=ServoDynamics(slew, delay_s)))
    return est


def _feed(est: AttitudeEstimator, boot: float, tilt_deg: float, pan_deg: float = 0.0,
          yaw_deg: float = 0.0) -> None:
    """One ATTITUDE (level, heading ``yaw_deg``) and one report at ``boot``, received at once."""
    est.on_vehicle(VehicleAttitude(boot, quat_from_euler(0.0, 0.0, D(yaw_deg))), UNIX0 + boot)
    est.on_gimbal(GimbalStatus(boot, quat_from_euler(0.0, D(tilt_deg), D(pan_deg)), 60), UNIX0 + boot)


def _depression_deg(est: AttitudeEstimator, t: float) -> float:
    got = est.q_ned_camera(UNIX0 + t)
    assert got is not None and got[1] == "gimbal"
    a = _axis(got[0])
    return math.degrees(math.atan2(a[2], math.hypot(a[0], a[1])))


def test_a_demanded_tilt_step_is_seen_late_and_slow() -> None:
    # Level airframe; the report steps from tilt -30 to -90 at t0 = 1.0 (A = 60 deg); servos
    # of d = 40 ms, w = 120 deg/s: the camera still at -30 until 1.04, then down at 120 deg/s
    # (-42 at 1.14), on -90 from 1.04 + 0.5 = 1.54. Reports every 20 ms.
    est = _estimator(120.0, 0.040)
    for i in range(50):
        _feed(est, 0.02 * i, -30.0)
    for i in range(50, 100):
        _feed(est, 0.02 * i, -90.0)
    for t, want in ((1.02, 30.0), (1.04, 30.0), (1.14, 42.0), (1.29, 60.0), (1.54, 90.0),
                    (1.9, 90.0)):
        assert _depression_deg(est, t) == pytest.approx(want, abs=TOL_DEG), t


def test_without_the_model_the_report_is_the_camera() -> None:
    est = AttitudeEstimator(AttitudeConfig(gimbal_frame="body"))
    for i in range(51):
        _feed(est, 0.02 * i, -30.0)
    for i in range(51, 60):
        _feed(est, 0.02 * i, -90.0)
    assert _depression_deg(est, 1.14) == pytest.approx(90.0, abs=TOL_DEG)


def test_the_pan_lags_and_the_airframe_is_taken_at_the_capture_time() -> None:
    # Tilt -45, pan 0 -> 90 demanded at 0.5 (delay 20 ms, 300 deg/s: on 90 from 0.82); the
    # airframe turns from heading 0 to 10 deg at 0.6. At 0.62: pan 300 * 0.1 = 30 deg, heading
    # 10: the camera's azimuth 40 deg (the report with the heading: 100).
    est = _estimator(300.0, 0.020)
    for i in range(60):
        t = 0.01 * i
        _feed(est, t, -45.0, 0.0 if t < 0.5 else 90.0, 0.0 if t < 0.6 else 10.0)
    for i in range(60, 100):
        _feed(est, 0.01 * i, -45.0, 90.0, 10.0)
    for t, want in ((0.52, 0.0), (0.62, 40.0), (0.82, 100.0), (0.95, 100.0)):
        got = est.q_ned_camera(UNIX0 + t)
        assert got is not None
        a = _axis(got[0])
        assert math.degrees(math.atan2(a[1], a[0])) == pytest.approx(want, abs=TOL_DEG), t


def test_no_report_near_the_capture_time_no_attitude() -> None:
    est = _estimator(120.0, 0.040)
    assert est.q_ned_camera(UNIX0 + 1.0) is None
    for i in range(10):
        _feed(est, 0.02 * i, -60.0)
    for i in range(10, 30):  # the airframe's attitude goes on, the reports stop at 0.18 s
        est.on_vehicle(VehicleAttitude(0.02 * i, quat_from_euler(0.0, 0.0, 0.0)), UNIX0 + 0.02 * i)
    assert est.q_ned_camera(UNIX0 + 0.18 + 0.19) is not None
    assert est.q_ned_camera(UNIX0 + 0.18 + 0.21) is None  # max_age_s 0.2 after the last report
    est2 = _estimator(120.0, 0.040)
    est2.on_gimbal(GimbalStatus(0.0, quat_from_euler(0.0, D(-60.0), 0.0), 60), UNIX0)
    assert est2.q_ned_camera(UNIX0) is None  # no ATTITUDE to compose with


# --- the camera file's keys ---------------------------------------------------------------

def _camera(attitude: dict[str, Any]) -> Any:
    raw = {"source": "zenoh:homing/camera/image",
           "calibration": {"width": 640, "height": 480,
                           "camera_matrix": [[240, 0, 319.5], [0, 240, 239.5], [0, 0, 1]]},
           "markers": {"ids": {0: "A"}},
           "attitude": {"source": "gimbal", "mavlink_url": "udpin:127.0.0.1:14560", **attitude}}
    return build_camera(raw, "cam.yaml", Path("."))


def test_camera_file_servo_keys() -> None:
    assert _camera({"gimbal_frame": "body"}).attitude.servo is None  # off by default
    got = _camera({"gimbal_frame": "body", "servo_slew_deg_s": 300, "servo_delay_ms": 20})
    assert got.attitude.servo == ServoDynamics(300.0, 0.020)
    delay_only = _camera({"gimbal_frame": "body", "servo_delay_ms": 30}).attitude.servo
    assert delay_only is not None and math.isinf(delay_only.slew_deg_s)
    assert delay_only.delay_s == pytest.approx(0.030)


@pytest.mark.parametrize(("attitude", "needle"), [
    ({"servo_slew_deg_s": 300}, "attitude.servo_slew_deg_s: the servo model needs"),
    ({"gimbal_frame": "horizon", "servo_delay_ms": 20}, "attitude.servo_delay_ms: the servo"),
    ({"gimbal_frame": "body", "servo_slew_deg_s": 0}, "attitude.servo_slew_deg_s"),
    ({"gimbal_frame": "body", "servo_delay_ms": -1}, "attitude.servo_delay_ms"),
    ({"gimbal_frame": "body", "servo_slew_deg_s": math.inf}, "finite"),
])
def test_camera_file_servo_keys_refused(attitude: dict[str, Any], needle: str) -> None:
    with pytest.raises(ConfigError, match=needle):
        _camera(attitude)
