"""PX4's arrival test is not held back by its velocity estimate's error (issue 21).

With velocity setpoints PX4 flies its estimate to the reference, so a vehicle truly at rest
reports the estimate's error (PX4 SITL hovering: 0.1-0.3 m/s, correlated over seconds). A PX4
mission therefore bounds the window's mean reported speed at 0.5 m/s (a gross bound) instead of
the general 0.2 m/s, and leaves stillness to the bearings' halves test; the ArduPilot defaults
keep 0.2. The vehicle here sits at home (its bearings are the home bearings, no camera noise)
and reports a constant velocity; the arrival test runs on the law's own steps.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from companion.config import build_mission, homing_params
from companion.core.arrival import ArrivalMonitor
from companion.core.homing import HomingLaw
from companion.core.types import TrackedBearings
from tests.unit.config.test_autopilot_defaults import GOOD

RATE_HZ = 50.0


def _declared_after(autopilot: str, reported_m_s: float, seconds: float = 3.0) -> float | None:
    """Seconds of control ticks at home until the mission's test declares (None: not in
    ``seconds``), the autopilot reporting ``reported_m_s`` m/s north the whole time."""
    m = build_mission({**GOOD, "mavlink": {"autopilot": autopilot}}, "m.yaml")
    params = homing_params(m)
    law = HomingLaw(params)
    mon = ArrivalMonitor(params.arrival, m.arrival.smoothing)
    ids = tuple(m.landmark_ids)
    home = np.array([GOOD["home"]["bearings"][i] for i in ids], dtype=np.float64)
    home /= np.linalg.norm(home, axis=1, keepdims=True)
    vel = np.array([reported_m_s, 0.0, 0.0])
    for n in range(int(seconds * RATE_HZ) + 1):
        t = n / RATE_HZ
        step = law.step(TrackedBearings(stamp_s=t, landmark_ids=ids, bearings_ned=home), vel,
                        aim=False)
        if mon.update(t, step, vel):
            return t
    return None


@pytest.mark.parametrize("reported", [0.0, 0.3])
def test_px4_declares_a_vehicle_at_rest_whatever_its_estimate_error(reported: float) -> None:
    t = _declared_after("px4", reported)
    assert t is not None and t == pytest.approx(1.0, abs=1.5 / RATE_HZ)


def test_ardupilot_keeps_the_reported_speed_clause() -> None:
    assert _declared_after("ardupilot", 0.0) is not None
    assert _declared_after("ardupilot", 0.3) is None  # its estimate is a witness there


def test_px4_still_refuses_a_gross_reported_speed() -> None:
    assert _declared_after("px4", 0.6) is None


def test_a_px4_mission_that_sets_max_speed_flies_its_own() -> None:
    m: Any = build_mission({**GOOD, "mavlink": {"autopilot": "px4"},
                            "arrival": {"max_speed": 0.2}}, "m.yaml")
    assert m.arrival.max_speed == 0.2 and dict(m.origins)["arrival.max_speed"] == "file"
