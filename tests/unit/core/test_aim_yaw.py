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
