"""bench/sitl_flight.py's pure parts, without a SITL: the truth's conversion to NED (each the
inverse of what its simulator does, written here independently from the C++ sources), the rest
and velocity-bias measures on hand-made traces, and the mission built from --set (a misspelt
key stops the run before anything starts). The flight itself is a benchmark, not a test."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from companion.core.measurement import bearings_from
from companion.errors import ConfigError

SPEC = importlib.util.spec_from_file_location(
    "sitl_flight", Path(__file__).resolve().parents[4] / "bench" / "sitl_flight.py")
assert SPEC is not None and SPEC.loader is not None
sf = importlib.util.module_from_spec(SPEC)
sys.modules["sitl_flight"] = sf  # its dataclasses look their module up while it loads
SPEC.loader.exec_module(sf)

LAT0, LON0 = -353632610, 1491652299  # ArduCopter SITL's home (degE7), --home -35.363261,149.165230


def ardupilot_offset(lat: int, lon: int, north_m: float, east_m: float) -> tuple[int, int]:
    """AP_Common/Location.cpp Location::offset_latlng, as SIM_Aircraft::update_position uses it."""
    inv = 89.83204953368922  # LATLON_TO_M_INV, AP_Math/definitions.h
    dlat = int(north_m * inv)
    scale = max(math.cos(math.radians((lat + dlat / 2) * 1e-7)), 0.01)
    dlng = int((east_m * inv) / scale)
    return lat + dlat, lon + dlng


@pytest.mark.parametrize("ned", [(9.0, -6.0, -16.0), (-6.0, 6.0, -12.0), (0.3, 0.1, -12.0),
                                 (40.0, 35.0, -30.0)])
def test_ardupilot_truth_inverts_the_simulators_offset(ned: tuple[float, float, float]) -> None:
    lat, lon = ardupilot_offset(LAT0, LON0, ned[0], ned[1])
    proj = sf.Projection("ardupilot", LAT0, LON0, 584.09)
    got = proj.to_ned(np.array([lat]), np.array([lon]), np.array([584.09 - ned[2]]))[0]
    # degE7 integers: 1.1 cm of latitude, under 1.4 cm of longitude here (truncation)
    assert np.allclose(got, ned, atol=0.015)


def test_px4_truth_is_metric_on_the_wgs84_ellipsoid() -> None:
    lat0 = math.radians(47.3977432)
    a, e2 = 6378137.0, 6.69437999014e-3
    meridian = a * (1 - e2) / (1 - e2 * math.sin(lat0) ** 2) ** 1.5
    prime = a / math.sqrt(1 - e2 * math.sin(lat0) ** 2)
    lat_e7 = 473977432 + math.degrees(10.0 / meridian) * 1e7
    lon_e7 = 85455942 + math.degrees(-7.0 / (prime * math.cos(lat0))) * 1e7
    proj = sf.Projection("px4", 473977432, 85455942, 489.399)
    got = proj.to_ned(np.array([lat_e7]), np.array([lon_e7]), np.array([489.399 + 12.0]))[0]
    assert np.allclose(got, [10.0, -7.0, -12.0], atol=0.005)


def test_time_to_rest_waits_for_slow_and_near_for_a_second() -> None:
    t = np.arange(0.0, 10.0, 0.02)
    north = np.where(t < 5.0, 1.0 - 0.2 * t, 0.0)
    pos = np.column_stack([north, np.zeros_like(t), np.zeros_like(t)])
    vel = np.column_stack([np.where(t < 5.0, -0.2, 0.0), np.zeros_like(t), np.zeros_like(t)])
    # within 0.5 m from t = 2.5 s, but at 0.2 m/s (not under it) until the stop at 5 s
    assert sf.time_to_rest(t, pos, vel, np.zeros(3), 0.5) == pytest.approx(5.0)
    assert sf.time_to_rest(t[t < 5.8], pos[t < 5.8], vel[t < 5.8], np.zeros(3), 0.5) is None


def test_velocity_bias_averages_only_truly_still_stretches() -> None:
    t = np.arange(0.0, 20.0, 0.04)
    moving = (t >= 5.0) & (t < 10.0)
    true_v = np.zeros((len(t), 3))
    true_v[moving, 0] = 0.5
    reported = true_v + np.array([0.02, -0.01, 0.0])
    reported[moving] += np.array([0.3, 0.3, 0.0])  # a large error while moving must not count
    lpn = np.column_stack([t, np.zeros((len(t), 3)), reported])
    out = sf.velocity_bias(lpn, t, true_v, 0.0, 20.0)
    assert out["mean_error_ned_m_s"] == pytest.approx([0.02, -0.01, 0.0], abs=1e-6)
    assert out["horizontal_bias_m_s"] == pytest.approx(math.hypot(0.02, 0.01), abs=1e-4)
    assert 14.0 <= out["still_s"] <= 15.0


def test_stream_gaps_counts_only_long_silences_in_the_window() -> None:
    t = np.concatenate([np.arange(0.0, 5.0, 0.02), np.arange(5.6, 8.0, 0.02), [9.0]])
    gaps = sf.stream_gaps(t, 0.0, 8.5)
    assert gaps["count"] == 1
    assert gaps["max_s"] == pytest.approx(0.62, abs=0.01)


def _args(tmp_path: Path, *extra: str) -> object:
    return sf.parse_args(["--autopilot", "ardupilot", "--out", str(tmp_path), *extra])


def test_mission_takes_home_bearings_from_the_truth_and_set_overrides(tmp_path: Path) -> None:
    args = _args(tmp_path, "--set", "control.damping=0.7", "--set", "arrival.then=land")
    world = sf.build_scenario(args)
    mission = sf.build_mission_raw(args, world, 7999)
    assert mission["control"]["damping"] == 0.7
    assert mission["arrival"]["then"] == "land"
    assert mission["mavlink"] == {**mission["mavlink"], "url": "tcp:127.0.0.1:5762",
                                  "autopilot": "ardupilot"}
    assert mission["zenoh"]["connect"] == ["tcp/127.0.0.1:7999"]
    home = np.array([0.0, 0.0, -12.0])
    lms = np.array([sf.DEFAULT_LANDMARKS[k] for k in mission["landmarks"]])
    want = bearings_from(home, lms)
    got = np.array([mission["home"]["bearings"][k] for k in mission["landmarks"]])
    assert np.allclose(got, want)


def test_a_misspelt_mission_key_stops_before_anything_starts(tmp_path: Path) -> None:
    args = _args(tmp_path, "--set", "control.dampng=1")
    with pytest.raises(ConfigError, match="dampng"):
        sf.build_mission_raw(args, sf.build_scenario(args), 7999)
    assert sf.main(["--autopilot", "px4", "--out", str(tmp_path), "--set", "control.dampng=1"]) == 2
