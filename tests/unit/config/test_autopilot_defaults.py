"""Defaults per autopilot (issue 21): a mission that names PX4 and nothing else flies PX4's
defaults; a value the file sets wins; ``homing check`` prints every value with its origin."""

from __future__ import annotations

from typing import Any

import pytest

from companion.cli import main
from companion.config import build_mission, load_mission
from companion.errors import ConfigError
from tests.conftest import CONFIGS

# configs/worlds/default.yaml's home (the contract's example home leaves the safety filter,
# which PX4's defaults switch on, no room at 90 deg).
GOOD: dict[str, Any] = {
    "landmarks": ["A", "B", "C"],
    "home": {"bearings": {"A": [0.2822, -0.4515, 0.8465], "B": [0.2229, 0.5016, 0.8359],
                          "C": [-0.5538, 0.0554, 0.8308]}},
    "fov_deg": 90,
}

# What configs/missions/px4.yaml set before issue 21 moved it into PX4's defaults, and the
# stiffer, better damped velocity-mode law measured on PX4 SITL since (accel_gain 20, damping
# 4: the same stiffness accel_gain / damping = 5 m/s at low frequency, a faster loop), with
# the gains following the range (that pair is tuned for landmarks 10-15 m away).
# Since the sixth session of issue 21: acceleration setpoints damped on the velocity from the
# bearings and the commanded accelerations (control.velocity_source: bearings_inertial).
PX4 = {"mavlink.setpoint": "accel", "mavlink.url": "udpin:127.0.0.1:14540",
       "control.accel_gain": 20.0, "control.damping": 4.0, "field.tangential_gain": 6.0,
       "arrival.max_angle_deg": 0.5, "control.gain_schedule": "range",
       "control.velocity_source": "bearings_inertial", "field.guard": "min"}
GENERAL = {"mavlink.setpoint": "accel", "mavlink.url": "udpin:127.0.0.1:14550",
           "control.accel_gain": 3.0, "control.damping": 1.2, "field.tangential_gain": 3.0,
           "arrival.max_angle_deg": 1.0, "control.gain_schedule": "none",
           "control.velocity_source": "reported", "field.guard": "switch"}


def _value(mission: Any, dotted: str) -> Any:
    section, key = dotted.split(".")
    return getattr(getattr(mission.file, section), key)


def test_px4_alone_gets_px4s_defaults_and_says_so() -> None:
    m = build_mission({**GOOD, "mavlink": {"autopilot": "px4"}}, "m.yaml")
    origins = dict(m.origins)
    for key, value in PX4.items():
        assert _value(m, key) == value, key
        assert origins[key] == "px4 defaults", key
    # px4.yaml set safety.enabled: true; auto turns the filter on here (room at home) too
    assert m.safety.enabled == "auto" and m.safety_on
    assert origins["mavlink.autopilot"] == "file" and origins["control.max_accel"] == "default"


@pytest.mark.parametrize("mavlink", [{}, {"autopilot": "ardupilot"}])
def test_ardupilot_flies_the_general_defaults(mavlink: dict[str, Any]) -> None:
    m = build_mission({**GOOD, "mavlink": mavlink}, "m.yaml")
    origins = dict(m.origins)
    for key, value in GENERAL.items():
        assert _value(m, key) == value, key
        assert origins[key] == "default", key


def test_a_value_the_file_sets_wins_over_px4s_default() -> None:
    raw = {**GOOD, "mavlink": {"autopilot": "px4", "setpoint": "accel"},
           "control": {"accel_gain": 4.0}, "safety": {"enabled": False}}
    m = build_mission(raw, "m.yaml")
    origins = dict(m.origins)
    assert m.mavlink.setpoint == "accel" and origins["mavlink.setpoint"] == "file"
    assert m.control.accel_gain == 4.0 and origins["control.accel_gain"] == "file"
    assert m.safety.enabled is False and not m.safety_on
    # the keys it leaves out still take PX4's
    assert m.field.tangential_gain == 6.0 and origins["field.tangential_gain"] == "px4 defaults"
    assert m.mavlink.url == "udpin:127.0.0.1:14540"
    assert raw["control"] == {"accel_gain": 4.0}  # the caller's mapping is not changed


def test_px4_yaml_holds_only_what_a_user_must_set_and_flies_px4s_defaults() -> None:
    m = load_mission(CONFIGS / "missions" / "px4.yaml")
    from_file = {k for k, origin in m.origins if origin == "file"}
    assert from_file == {"landmarks", "home.bearings", "fov_deg", "mavlink.autopilot"}
    for key, value in PX4.items():
        assert _value(m, key) == value, key
    assert m.safety_on


@pytest.mark.parametrize(("raw", "key"), [
    ({**GOOD, "mavlink": {"autopilot": "apm"}}, "mavlink.autopilot"),
    ({**GOOD, "mavlink": {"autopilot": "px4"}, "control": 3}, "control"),
    ({**GOOD, "mavlink": {"autopilot": "px4"}, "field": {"tangential_gain": -1}},
     "field.tangential_gain"),
])
def test_errors_still_name_the_key(raw: dict[str, Any], key: str) -> None:
    with pytest.raises(ConfigError) as info:
        build_mission(raw, "m.yaml")
    assert str(info.value).startswith(f"m.yaml: {key}")


def test_check_prints_every_value_in_force_and_its_origin(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(CONFIGS / "missions" / "px4.yaml")]) == 0
    out = capsys.readouterr().out.splitlines()
    start = next(n for n, line in enumerate(out) if line.startswith("  values in force"))
    lines = [x.strip() for x in out[start + 1:] if x.startswith("    ")]
    m = load_mission(CONFIGS / "missions" / "px4.yaml")
    assert len(lines) == len(m.origins)  # every value, once
    assert "control.accel_gain: 20.0  [px4 defaults]" in lines
    assert "mavlink.setpoint: accel  [px4 defaults]" in lines
    assert "control.velocity_source: bearings_inertial  [px4 defaults]" in lines
    assert "mavlink.autopilot: px4  [file]" in lines
    assert "control.damping: 4.0  [px4 defaults]" in lines
    assert "control.max_accel: 3.0  [default]" in lines
    assert "fov_deg: 90.0  [file]" in lines


@pytest.mark.parametrize("given", [{"mavlink": {"autopilot": "px4", "setpoint": "velocity"}},
                                   {"mavlink": {"autopilot": "px4"},
                                    "control": {"velocity_correction": "bearings"}}])
def test_px4s_inertial_velocity_default_yields_to_velocity_setpoints_or_the_correction(
        given: dict[str, Any]) -> None:
    # The inertial velocity needs acceleration setpoints and replaces the correction; a file
    # that chooses either flies the reported velocity, not a refusal of a key it never set.
    m = build_mission({**GOOD, **given}, "m.yaml")
    origins = dict(m.origins)
    assert m.control.velocity_source == "reported"
    assert origins["control.velocity_source"] == "default"
    assert m.field.tangential_gain == 6.0  # PX4's other defaults still fill in
    # and setting the inertial velocity with velocity setpoints is still refused, by name
    if given["mavlink"].get("setpoint") == "velocity":
        bad = {**GOOD, **given, "control": {"velocity_source": "bearings_inertial"}}
        with pytest.raises(ConfigError, match=r"control\.velocity_source"):
            build_mission(bad, "m.yaml")
