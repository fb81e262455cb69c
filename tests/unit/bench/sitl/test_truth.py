"""bench/sitl/truth.py: the truth's conversion to NED, each the inverse of what its simulator
does, written here independently from the C++ sources (no SITL needed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.sitl.truth import Projection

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
    proj = Projection("ardupilot", LAT0, LON0, 584.09)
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
    proj = Projection("px4", 473977432, 85455942, 489.399)
    got = proj.to_ned(np.array([lat_e7]), np.array([lon_e7]), np.array([489.399 + 12.0]))[0]
    assert np.allclose(got, [10.0, -7.0, -12.0], atol=0.005)
