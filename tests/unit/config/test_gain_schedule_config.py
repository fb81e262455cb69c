"""control.gain_schedule and its keys: decoded, validated, and what the core receives."""

from __future__ import annotations

from typing import Any

import pytest

from companion.config import build_mission, schedule_params
from companion.errors import ConfigError

GOOD: dict[str, Any] = {
    "landmarks": ["A", "B", "C"],
    "home": {"bearings": {"A": [0.2822, -0.4515, 0.8465], "B": [0.2229, 0.5016, 0.8359],
                          "C": [-0.5538, 0.0554, 0.8308]}},
    "fov_deg": 90,
}


def test_the_schedule_s_settings_reach_the_core() -> None:
    m = build_mission({**GOOD, "control": {"gain_schedule": "range", "schedule_range_m": 12.0,
                                           "schedule_min_scale": 0.25},
                       "safety": {"min_range_m": 0.5, "max_range_m": 80.0,
                                  "velocity_error_m_s": 0.2}}, "m.yaml")
    p = schedule_params(m)
    assert (p.mode, p.reference_range_m, p.min_scale) == ("range", 12.0, 0.25)
    assert (p.min_range_m, p.max_range_m, p.velocity_error_m_s) == (0.5, 80.0, 0.2)
    assert p.enabled and p.min_parallax_m_s == pytest.approx(0.6)
    assert not schedule_params(build_mission(GOOD, "m.yaml")).enabled  # general: none


@pytest.mark.parametrize(("control", "key"), [
    ({"gain_schedule": "distance"}, "control.gain_schedule"),
    ({"schedule_min_scale": 0.0}, "control.schedule_min_scale"),
    ({"schedule_min_scale": 1.5}, "control.schedule_min_scale"),
    ({"schedule_range_m": -3.0}, "control.schedule_range_m"),
])
def test_a_bad_value_names_its_key(control: dict[str, Any], key: str) -> None:
    with pytest.raises(ConfigError, match=key.split(".")[1]):
        build_mission({**GOOD, "control": control}, "m.yaml")


def test_range_bounds_that_leave_no_range_are_refused_with_the_schedule_on() -> None:
    raw = {**GOOD, "control": {"gain_schedule": "range"},
           "safety": {"enabled": False, "min_range_m": 5.0, "max_range_m": 5.0}}
    with pytest.raises(ConfigError, match=r"safety\.max_range_m"):
        build_mission(raw, "m.yaml")
    raw["control"] = {"gain_schedule": "none"}
    build_mission(raw, "m.yaml")  # the filter off and no schedule: the bounds are unused
