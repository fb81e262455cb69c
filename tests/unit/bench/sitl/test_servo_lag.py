"""The servo slew and latency model of ``--mount servo`` (bench.sitl.servo_lag).

The expected angles are the step response worked out by hand: a step of A deg commanded at t0
to a servo of latency d and slew rate w stays put until t0 + d, then ramps at w, and holds the
new angle from t0 + d + A / w.
"""

from __future__ import annotations

import math
from typing import Any

import pytest

from bench.sitl.cli import parse_args
from bench.sitl.servo_lag import ServoDynamics, ServoLag
from bench.sitl.servo_mount import ServoMountState

D = math.radians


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
    assert _deg(lag.angles_at(0.70)) == pytest.approx([6.0, -100.0, 50.0], abs=1e-6)  # no way back


def test_the_default_is_sitls_instant_servo() -> None:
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


class _Msg:
    def __init__(self, kind: str, **fields: Any) -> None:
        self._kind = kind
        self.__dict__.update(fields)

    def get_type(self) -> str:
        return self._kind


def test_the_rendered_camera_lags_and_the_report_does_not() -> None:
    st = ServoMountState(object(), dynamics=ServoDynamics(slew_deg_s=100.0, delay_s=0.05))
    level = [1.0, 0.0, 0.0, 0.0]
    # tilt -35 deg (1500 us), then -90 deg (800 us): 55 deg down
    st.tap(_Msg("SERVO_OUTPUT_RAW", port=0, servo5_raw=1500, servo6_raw=1500, servo7_raw=1500), 10.0)
    st.tap(_Msg("SERVO_OUTPUT_RAW", port=0, servo5_raw=1500, servo6_raw=800, servo7_raw=1500), 11.0)
    st.tap(_Msg("GIMBAL_DEVICE_ATTITUDE_STATUS", q=[math.cos(D(-45)), 0.0, math.sin(D(-45)), 0.0],
                flags=60), 11.0)  # the report: tilt -90 at once
    st.tap(_Msg("ATTITUDE", roll=0.0, pitch=0.0, yaw=0.0), 11.0)
    # at 11.15 s: 0.10 s of slew at 100 deg/s, tilt -45 deg: 45 deg from the report
    r = st.true_rotation(level, 11.15)  # type: ignore[arg-type]
    assert r is not None
    assert r[:, 2] == pytest.approx([math.cos(D(45)), 0.0, math.sin(D(45))], abs=1e-9)
    err = st.attitude_error_deg(r, level, 11.15, None)  # type: ignore[arg-type]
    assert err == pytest.approx(45.0, abs=1e-6)
    row = st.frames.snapshot()[0]
    assert row["servo_cmd_deg"][1] == pytest.approx(-90.0)
    assert row["servo_true_deg"][1] == pytest.approx(-45.0)


def test_servo_options_need_the_servo_mount() -> None:
    base = ["--autopilot", "ardupilot", "--camera", "render", "--mount", "servo"]
    args = parse_args([*base, "--servo-slew-deg-s", "120", "--servo-delay-ms", "40"])
    assert (args.servo_slew_deg_s, args.servo_delay_ms) == (120.0, 40.0)
    assert parse_args(base).servo_slew_deg_s == math.inf
    for bad in (["--autopilot", "ardupilot", "--servo-slew-deg-s", "120"],
                [*base, "--servo-slew-deg-s", "0"], [*base, "--servo-delay-ms", "-1"]):
        with pytest.raises(SystemExit):
            parse_args(bad)
