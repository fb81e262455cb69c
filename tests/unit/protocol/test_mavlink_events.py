"""Mode tables and attitude conversions of companion/protocol/mavlink_events.py.

The numbers are written here from the autopilots' sources, not read from the tables:

- ArduCopter ``mode.h`` ``Mode::Number``: STABILIZE 0, ACRO 1, ALT_HOLD 2, AUTO 3, GUIDED 4,
  LOITER 5, RTL 6, CIRCLE 7, LAND 9, DRIFT 11, SPORT 13, FLIP 14, AUTOTUNE 15, POSHOLD 16,
  BRAKE 17, THROW 18, GUIDED_NOGPS 20, SMART_RTL 21.
- PX4 ``px4_custom_mode.h``: custom_mode = main << 16 | sub << 24; main MANUAL 1, ALTCTL 2,
  POSCTL 3, AUTO 4, ACRO 5, OFFBOARD 6, STABILIZED 7; AUTO's sub modes READY 1, TAKEOFF 2,
  LOITER 3, MISSION 4, RTL 5, LAND 6.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.protocol import mavlink_events as ev

ARDUCOPTER = {"STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5,
              "RTL": 6, "CIRCLE": 7, "LAND": 9, "DRIFT": 11, "SPORT": 13, "FLIP": 14,
              "AUTOTUNE": 15, "POSHOLD": 16, "BRAKE": 17, "THROW": 18, "GUIDED_NOGPS": 20,
              "SMART_RTL": 21}
PX4 = {"MANUAL": (1, 0), "ALTCTL": (2, 0), "POSCTL": (3, 0), "ACRO": (5, 0), "OFFBOARD": (6, 0),
       "STABILIZED": (7, 0), "AUTO_READY": (4, 1), "AUTO_TAKEOFF": (4, 2), "AUTO_LOITER": (4, 3),
       "AUTO_MISSION": (4, 4), "AUTO_RTL": (4, 5), "AUTO_LAND": (4, 6)}


@pytest.mark.parametrize(("name", "number"), sorted(ARDUCOPTER.items()))
def test_arducopter_mode_numbers_both_ways(name: str, number: int) -> None:
    assert ev.custom_mode_for("ardupilot", name) == number
    assert ev.mode_name_for("ardupilot", number) == name


@pytest.mark.parametrize(("name", "main_sub"), sorted(PX4.items()))
def test_px4_custom_modes_both_ways(name: str, main_sub: tuple[int, int]) -> None:
    main, sub = main_sub
    value = (main << 16) | (sub << 24)

    assert ev.custom_mode_for("px4", name) == ev.px4_custom_mode(name) == value
    assert ev.mode_name_for("px4", value) == ev.px4_mode_name(value) == name


def test_unknown_modes() -> None:
    assert ev.custom_mode_for("ardupilot", "OFFBOARD") is None
    assert ev.custom_mode_for("px4", "GUIDED") is None
    assert ev.custom_mode_for("other", "GUIDED") is None
    assert ev.mode_name_for("ardupilot", 8) == "UNKNOWN_8"
    assert ev.mode_name_for("other", 4) == "UNKNOWN_4"
    # PX4: an unknown main mode, and AUTO with an unknown sub mode (7).
    assert ev.px4_mode_name(9 << 16) == f"UNKNOWN_{9 << 16}"
    assert ev.px4_mode_name((4 << 16) | (7 << 24)) == f"UNKNOWN_{(4 << 16) | (7 << 24)}"


def test_px4_mode_name_reads_only_bytes_2_and_3() -> None:
    """Bytes 0-1 of PX4's custom mode are reserved; a main mode other than AUTO has no sub."""
    assert ev.px4_mode_name((6 << 16) | 0xFFFF) == "OFFBOARD"
    assert ev.px4_mode_name((4 << 16) | (3 << 24) | 0x1234) == "AUTO_LOITER"
    assert ev.px4_mode_name((3 << 16) | (3 << 24)) == "POSCTL"
    assert ev.px4_mode_name((1 << 32) | (6 << 16)) == "OFFBOARD"


@pytest.mark.parametrize(("flavour", "intent", "mode"), [
    ("ardupilot", "control", "GUIDED"), ("ardupilot", "hold", "LOITER"),
    ("ardupilot", "land", "LAND"), ("px4", "control", "OFFBOARD"),
    ("px4", "hold", "AUTO_LOITER"), ("px4", "land", "AUTO_LAND"),
])
def test_intent_modes(flavour: ev.Flavour, intent: ev.Intent, mode: str) -> None:
    assert ev.intent_mode(flavour, intent) == mode


def test_intent_of_an_unknown_flavour_is_a_key_error() -> None:
    with pytest.raises(KeyError):
        ev.intent_mode("other", "hold")


def test_vec3_is_float64() -> None:
    v = ev.vec3(1, 2, 3)

    assert v.dtype == np.float64 and v.tolist() == [1.0, 2.0, 3.0]


@pytest.mark.parametrize(("pitch_deg", "yaw_deg", "q"), [
    (0.0, 0.0, (1.0, 0.0, 0.0, 0.0)),
    # yaw about down (z): (cos y/2, 0, 0, sin y/2)
    (0.0, 90.0, (math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5))),
    # pitch about the body y axis: (cos p/2, 0, sin p/2, 0)
    (-60.0, 0.0, (math.cos(math.radians(30)), 0.0, -math.sin(math.radians(30)), 0.0)),
    # Z-Y-X: q = q_yaw * q_pitch = (cp cy, -sp sy, sp cy, cp sy)
    (40.0, 120.0, (math.cos(math.radians(20)) * math.cos(math.radians(60)),
                   -math.sin(math.radians(20)) * math.sin(math.radians(60)),
                   math.sin(math.radians(20)) * math.cos(math.radians(60)),
                   math.cos(math.radians(20)) * math.sin(math.radians(60)))),
])
def test_pitch_yaw_quaternion_both_ways(pitch_deg: float, yaw_deg: float,
                                        q: tuple[float, ...]) -> None:
    got = ev.pitch_yaw_to_quaternion(math.radians(pitch_deg), math.radians(yaw_deg))

    assert got == pytest.approx(q, abs=1e-12)
    pitch, yaw = ev.quaternion_to_pitch_yaw(q)
    assert (math.degrees(pitch), math.degrees(yaw)) == (pytest.approx(pitch_deg, abs=1e-9),
                                                        pytest.approx(yaw_deg, abs=1e-9))


def test_quaternion_to_pitch_yaw_normalises_and_refuses_a_non_unit_one() -> None:
    q = np.array(ev.pitch_yaw_to_quaternion(math.radians(-30.0), math.radians(45.0)))

    pitch, yaw = ev.quaternion_to_pitch_yaw(1.4 * q)
    small = ev.quaternion_to_pitch_yaw(0.6 * q)

    assert (math.degrees(pitch), math.degrees(yaw)) == (pytest.approx(-30.0), pytest.approx(45.0))
    assert small == pytest.approx((pitch, yaw))
    for scale in (0.5, 1.5, 0.0):
        with pytest.raises(ValueError, match=r"^quaternion norm .* is not about 1$"):
            ev.quaternion_to_pitch_yaw(scale * q)


def test_quaternion_to_pitch_yaw_at_the_pole_is_clipped_to_90_deg() -> None:
    # Straight down, 1e-16 beyond the pole by rounding: asin must not see more than 1.
    s = math.sqrt(0.5) * (1 + 1e-15)
    pitch, _ = ev.quaternion_to_pitch_yaw((s, 0.0, -s, 0.0))

    assert pitch == pytest.approx(-math.pi / 2)
    up, _ = ev.quaternion_to_pitch_yaw((s, 0.0, s, 0.0))
    assert up == pytest.approx(math.pi / 2)
