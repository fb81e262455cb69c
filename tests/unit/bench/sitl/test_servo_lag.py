"""The servo slew and latency of ``--mount servo``: the rendered camera lags, the report does not.

The model itself (bench.sitl.servo_lag is the product's companion.detect.servo_model) and its
step response worked out by hand: tests/unit/detect/test_servo_model.py.
"""

from __future__ import annotations

import math
from typing import Any

import pytest

from bench.sitl.cli import parse_args
from bench.sitl.servo_lag import ServoDynamics
from bench.sitl.servo_mount import ServoMountState
from companion.detect.geometry import quat_from_euler

D = math.radians


def _deg(angles: tuple[float, ...] | None) -> list[float]:
    assert angles is not None
    return [math.degrees(a) for a in angles]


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


def test_the_detectors_model_on_the_report_follows_the_rendered_camera() -> None:
    # The same servos in the model (--detect-servo-model) as in the renderer: the report is the
    # demand, the model's camera is where the lagging servos are, the raw report 45 deg off.
    dyn = ServoDynamics(slew_deg_s=100.0, delay_s=0.05)
    st = ServoMountState(object(), dynamics=dyn, model=dyn)
    level = [1.0, 0.0, 0.0, 0.0]
    st.tap(_Msg("SERVO_OUTPUT_RAW", port=0, servo5_raw=1500, servo6_raw=1500, servo7_raw=1500), 10.0)
    st.tap(_Msg("GIMBAL_DEVICE_ATTITUDE_STATUS", q=list(quat_from_euler(0.0, D(-35.0), 0.0)),
                flags=60), 10.0)
    st.tap(_Msg("SERVO_OUTPUT_RAW", port=0, servo5_raw=1500, servo6_raw=800, servo7_raw=1500), 11.0)
    st.tap(_Msg("GIMBAL_DEVICE_ATTITUDE_STATUS", q=list(quat_from_euler(0.0, D(-90.0), 0.0)),
                flags=60), 11.0)
    st.tap(_Msg("ATTITUDE", roll=0.0, pitch=0.0, yaw=0.0), 11.0)
    r = st.true_rotation(level, 11.15)  # type: ignore[arg-type]
    assert r is not None
    assert st.attitude_error_deg(r, level, 11.15, None) == pytest.approx(45.0, abs=1e-6)  # type: ignore[arg-type]
    assert st.summary()["model_vs_true_deg"]["max"] == pytest.approx(0.0, abs=1e-3)
