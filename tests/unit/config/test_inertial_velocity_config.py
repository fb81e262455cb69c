"""control.velocity_source and its keys: decoded, validated, and what the core receives."""

from __future__ import annotations

import math
from typing import Any

import pytest

from companion.config import build_mission, inertial_params
from companion.errors import ConfigError
from tests.unit.config.test_gain_schedule_config import GOOD


def test_the_settings_reach_the_core() -> None:
    m = build_mission({**GOOD, "control": {"velocity_source": "bearings_inertial",
                                           "inertial_drag": 0.7, "inertial_lag_s": 0.1},
                       "tracker": {"noise_deg": 0.8}}, "m.yaml")
    p = inertial_params(m)
    assert (p.source, p.drag_per_s, p.lag_s) == ("bearings_inertial", 0.7, 0.1)
    assert p.enabled and p.bearing_sigma_rad == pytest.approx(math.radians(0.8))
    assert not inertial_params(build_mission(GOOD, "m.yaml")).enabled  # default: reported


@pytest.mark.parametrize(("raw", "key"), [
    ({"control": {"velocity_source": "bearings"}}, "velocity_source"),
    ({"control": {"inertial_drag": -1.0}}, "inertial_drag"),
    # It integrates the commanded acceleration: velocity setpoints have none to integrate.
    ({"control": {"velocity_source": "bearings_inertial"},
      "mavlink": {"setpoint": "velocity"}}, "velocity_source"),
    # On PX4 too, when the mission asks for velocity setpoints.
    ({"control": {"velocity_source": "bearings_inertial"},
      "mavlink": {"autopilot": "px4", "setpoint": "velocity"}}, "velocity_source"),
    ({"control": {"velocity_source": "bearings_inertial", "velocity_correction": "bearings"}},
     "velocity_source"),
])
def test_a_bad_setting_names_its_key(raw: dict[str, Any], key: str) -> None:
    with pytest.raises(ConfigError, match=key):
        build_mission({**GOOD, **raw}, "m.yaml")


def test_px4_with_acceleration_setpoints_takes_it() -> None:
    m = build_mission({**GOOD, "control": {"velocity_source": "bearings_inertial"},
                       "mavlink": {"autopilot": "px4", "setpoint": "accel"}}, "m.yaml")
    assert inertial_params(m).enabled
