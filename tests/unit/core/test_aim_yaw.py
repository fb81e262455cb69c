"""The gimbal command holds its yaw within HOLD_DEG of the nadir and follows the axis elsewhere."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.core.aim_yaw import HOLD_DEG, command_pitch_yaw


def _axis(off_nadir_deg: float, azimuth_deg: float) -> np.ndarray:
    e, a = math.radians(off_nadir_deg), math.radians(azimuth_deg)
    return np.array([math.sin(e) * math.cos(a), math.sin(e) * math.sin(a), math.cos(e)])


def test_near_the_nadir_the_yaw_is_held_and_the_camera_looks_straight_down() -> None:
    # Two axes 0.3 deg off the nadir on opposite sides: azimuths 30 and 210 deg.
    for azimuth in (30.0, 210.0):
        pitch, yaw = command_pitch_yaw(_axis(0.3, azimuth), math.radians(-75.0))
        assert pitch == pytest.approx(-math.pi / 2)
        assert yaw == pytest.approx(math.radians(-75.0))


def test_outside_the_hold_zone_and_at_the_first_command_the_axis_is_followed() -> None:
    pitch, yaw = command_pitch_yaw(_axis(HOLD_DEG + 0.5, 120.0), math.radians(-75.0))
    assert pitch == pytest.approx(-math.radians(90.0 - HOLD_DEG - 0.5))
    assert yaw == pytest.approx(math.radians(120.0))
    pitch, yaw = command_pitch_yaw(_axis(0.3, 30.0), None)
    assert pitch == pytest.approx(-math.radians(89.7))
    assert yaw == pytest.approx(math.radians(30.0))


def test_the_yaw_turns_at_most_the_step_the_shorter_way_round() -> None:
    step = math.radians(9.0)  # 90 deg/s at 10 Hz
    # 10 deg off the nadir at azimuth 150 from a yaw of 0: 9 deg toward it; the pitch is the axis'
    pitch, yaw = command_pitch_yaw(_axis(10.0, 150.0), 0.0, max_yaw_step_rad=step)
    assert pitch == pytest.approx(-math.radians(80.0))
    assert math.degrees(yaw) == pytest.approx(9.0)
    # from 175 to -170 (= 190): +15 the short way, limited to +9: 184 = -176
    _, yaw = command_pitch_yaw(_axis(10.0, -170.0), math.radians(175.0), max_yaw_step_rad=step)
    assert math.degrees(yaw) == pytest.approx(-176.0)
    # within the step: the axis' own yaw; without a limit: the axis' yaw whatever the change
    _, yaw = command_pitch_yaw(_axis(10.0, 5.0), 0.0, max_yaw_step_rad=step)
    assert math.degrees(yaw) == pytest.approx(5.0)
    _, yaw = command_pitch_yaw(_axis(10.0, 150.0), 0.0)
    assert math.degrees(yaw) == pytest.approx(150.0)


def test_the_mission_key_is_off_by_default() -> None:
    from companion.config import GimbalConfig  # noqa: PLC0415

    assert GimbalConfig().max_yaw_rate_deg_s is None
