"""Mission files: defaults, and one clear error per kind of mistake, naming the key."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
import yaml

from companion.config import build_mission, load_mission
from companion.errors import ConfigError

GOOD: dict[str, Any] = {
    "landmarks": ["A", "B", "C"],
    "home": {"bearings": {"A": [0.35, -0.52, 0.78], "B": [0.30, 0.60, 0.74],
                          "C": [-0.71, 0.10, 0.70]}},
    "fov_deg": 90,
}


def with_(**changes: Any) -> dict[str, Any]:
    raw = yaml.safe_load(yaml.safe_dump(GOOD))
    for dotted, value in changes.items():
        node = raw
        *parents, last = dotted.split("__")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    return raw


def error_of(raw: dict[str, Any]) -> str:
    with pytest.raises(ConfigError) as info:
        build_mission(raw, "m.yaml")
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("m.yaml: ")
    return msg


def test_mission_defaults_are_the_contract_defaults() -> None:
    m = build_mission(with_(), "m.yaml")
    assert (m.field.terminal, m.field.range_proxy, m.field.guard_margin) == ("linear", "mean", 0.01)
    assert (m.control.accel_gain, m.control.damping, m.control.max_accel, m.control.max_speed,
            m.control.rate_hz) == (3.0, 1.2, 3.0, 5.0, 50.0)
    assert (m.arrival.max_angle_deg, m.arrival.max_delta, m.arrival.then) == (1.0, 0.005, "hold")
    assert m.mavlink.url == "udpin:127.0.0.1:14550" and m.mavlink.type_mask == 1087
    assert m.zenoh.connect == ["tcp/127.0.0.1:7447"] and m.zenoh.bearings_key == "homing/bearings"
    assert (m.timeouts.bearings_s, m.timeouts.autopilot_s) == (0.5, 3.0)
    assert m.eps == pytest.approx(0.5 * m.eps_bound)


def test_mission_bearings_are_normalised_within_tolerance() -> None:
    m = build_mission(with_(home__bearings={"A": [0, 0, 1.04], "B": [0, 0.5, 0.87],
                                            "C": [0.5, 0, 0.87]}), "m.yaml")
    assert m.home_bearings[0].tolist() == [0.0, 0.0, 1.0]


@pytest.mark.parametrize(
    ("changes", "key", "reason"),
    [
        ({"control__max_accel": "fast"}, "control.max_accel", "expected a number"),
        ({"control__damping": -1}, "control.damping", ">= 0"),
        ({"field__termnal": "paper"}, "field.termnal", "did you mean 'terminal'"),
        ({"contrl": {}}, "contrl", "did you mean 'control'"),
        ({"field__terminal": "cubic"}, "field.terminal", "invalid enum value"),
        ({"landmarks": ["A"], "home": {"bearings": {"A": [0, 0, 1]}}}, "landmarks",
         "at least 2 landmarks"),
        ({"landmarks": ["A", "B", "C", "D"]}, "home.bearings.D", "no home bearing"),
        ({"home__bearings__A": [0, 0, 2]}, "home.bearings.A", "unit vector"),
        ({"home__bearings": {"A": [0, 0, 1], "B": [0, 0, 1], "C": [0, 0, 1]}}, "home.bearings",
         "coincide"),
        ({"fov_deg": 180}, "fov_deg", "below 180"),
        ({"field__eps": 0.9}, "field.eps", "bound"),
        ({"fov_deg": 60}, "home.bearings", "breaks the FOV"),
        ({"mavlink__autopilot": "inav"}, "mavlink.autopilot", "invalid enum value"),
        ({"landmarks": "A"}, "landmarks", "expected a list"),
    ],
)
def test_mission_error_names_key_and_reason(changes: dict[str, Any], key: str, reason: str) -> None:
    msg = error_of(with_(**changes))
    assert f": {key}: " in msg, msg
    assert reason.lower() in msg.lower(), msg


def test_mission_eps_bound_matches_section_iv_c() -> None:
    m = build_mission(with_(), "m.yaml")
    u = m.home_bearings
    cos = u @ u.T
    want = min(cos[i, j] for i in range(3) for j in range(3) if i != j) - math.cos(math.pi / 2)
    assert m.eps_bound == pytest.approx(want)
    assert build_mission(with_(field__eps=float(0.99 * want)), "m.yaml").eps == pytest.approx(0.99 * want)
    assert "field.eps" in error_of(with_(field__eps=float(want)))


def test_mission_file_errors_name_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("landmarks: [A, B\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml: not valid YAML"):
        load_mission(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        load_mission(tmp_path / "missing.yaml")
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_mission(bad)


def test_safety_filter_is_auto_by_default_and_its_keys_convert_to_radians() -> None:
    from companion.config import safety_params  # noqa: PLC0415

    # auto: on where the margin leaves room at home. The test mission's widest home bearing
    # is 43.7 deg off their mean in a 90 deg camera: inside 45 - 0.5 deg, not 45 - 2 (the
    # default margin), so auto is off there and says why.
    default = build_mission(with_(), "m.yaml")
    assert default.safety.enabled == "auto" and not default.safety_on
    assert default.safety_off_reason is not None and "43.7 deg" in default.safety_off_reason
    roomy = build_mission(with_(safety={"margin_deg": 0.5}), "m.yaml")
    assert roomy.safety_on and roomy.safety_off_reason is None and safety_params(roomy).enabled
    off = build_mission(with_(safety={"enabled": False}), "m.yaml")
    assert not off.safety_on and not safety_params(off).enabled
    m = build_mission(with_(safety={"enabled": True, "margin_deg": 3.0, "smoothing_deg": 1.0,
                                    "constraint": "pairwise"}), "m.yaml")
    p = safety_params(m)
    assert p.enabled and p.constraint == "pairwise"
    assert p.margin_rad == pytest.approx(math.radians(3.0))
    assert p.smoothing_rad == pytest.approx(math.radians(1.0))


def test_safety_auto_turns_off_where_the_margin_leaves_no_room_and_says_why() -> None:
    """A margin wider than the room at home: asked for (true), an error; by default (auto),
    the filter is off and the mission says why (homing check prints it); a mission is never
    refused for a key it did not set."""
    from companion.config import safety_params  # noqa: PLC0415

    m = build_mission(with_(safety={"margin_deg": 30.0}), "m.yaml")
    assert not m.safety_on and not safety_params(m).enabled
    assert m.safety_off_reason is not None and "leaves no room at home" in m.safety_off_reason
    assert "safety.margin_deg" in error_of(with_(safety={"enabled": True, "margin_deg": 30.0}))


@pytest.mark.parametrize(("safety", "key", "reason"), [
    ({"enabled": True, "margin_deg": 30.0}, "safety.margin_deg", "leaves no room at home"),
    ({"enabled": True, "constraint": "hull"}, "safety", "hull"),
    ({"enabled": True, "brake_share": 1.5}, "safety", "brake_share"),
    ({"enabled": True, "min_range_m": 50.0, "max_range_m": 20.0}, "safety.max_range_m",
     "must be above"),
    ({"enabled": True, "initial_range_m": 0.5}, "safety.initial_range_m", "between"),
    ({"enabled": True, "margn_deg": 2.0}, "safety", "margn_deg"),
])
def test_safety_filter_errors_name_the_key(safety: dict[str, Any], key: str, reason: str) -> None:
    msg = error_of(with_(safety=safety))
    assert key in msg and reason in msg


def test_gimbal_aim_is_the_enclosing_cone_by_default_and_reaches_the_law() -> None:
    from companion.config import homing_params  # noqa: PLC0415

    m = build_mission(with_(gimbal__aim="mean"), "m.yaml")
    assert m.gimbal.aim == "mean" and homing_params(m).aim == "mean"
    assert build_mission(with_(), "m.yaml").gimbal.aim == "enclosing"  # the default (issue 21)
    e = build_mission(with_(gimbal__aim="enclosing"), "m.yaml")
    assert e.gimbal.aim == "enclosing" and homing_params(e).aim == "enclosing"
    # The enclosing cone's half-angle at home is never above the mean's worst angle, and
    # on this home (two landmarks on one side) it is below it.
    assert e.home_enclosing_deg() < e.home_cone_deg() - 1.0


def test_gimbal_aim_error_names_the_key() -> None:
    msg = error_of(with_(gimbal__aim="median"))
    assert "gimbal" in msg and "median" in msg


def test_gimbal_pan_keys_have_defaults_and_errors_name_the_key() -> None:
    m = build_mission(with_(), "m.yaml")
    assert (m.gimbal.pan_tolerance_deg, m.gimbal.pan_range_deg) == (10.0, (-180.0, 180.0))
    m = build_mission(with_(gimbal__pan_tolerance_deg=0, gimbal__pan_range_deg=[-90, 90]),
                      "m.yaml")
    assert (m.gimbal.pan_tolerance_deg, m.gimbal.pan_range_deg) == (0.0, (-90.0, 90.0))
    msg = error_of(with_(gimbal__pan_range_deg=[90, -90]))
    assert "gimbal.pan_range_deg" in msg and "min < max" in msg
    assert "gimbal" in error_of(with_(gimbal__pan_tolerance_deg=-1))
    assert "gimbal" in error_of(with_(gimbal__pan_range_deg=[-200, 180]))


@pytest.mark.parametrize("doc", [None, [], 3, "px4"], ids=["empty", "list", "int", "str"])
def test_a_mission_document_that_is_not_a_mapping_is_one_config_error(doc: Any) -> None:
    # Found by the fuzzer: an empty document (None) reached the autopilot defaults and raised
    # TypeError instead of the documented error.
    with pytest.raises(ConfigError, match=r"m\.yaml: \(top level\): expected a mapping"):
        build_mission(doc, "m.yaml")


def test_field_guard_reaches_the_law_and_a_wrong_value_names_the_key() -> None:
    from companion.config import homing_params  # noqa: PLC0415

    assert build_mission(GOOD, "m.yaml").field.guard == "switch"  # the general form's
    mission = build_mission(with_(field__guard="min"), "m.yaml")
    assert homing_params(mission).guard == "min"
    msg = error_of(with_(field__guard="smooth"))
    assert "field.guard" in msg
