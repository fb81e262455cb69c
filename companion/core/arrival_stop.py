"""The stop after an arrival declared on the inertial velocity (pure).

With ``control.velocity_source: bearings_inertial`` the law damps on a velocity from the
bearings and the commanded accelerations, not on the autopilot's report, so the report's error
is never flown out: on PX4 SITL it read 0.1-0.8 m/s for a vehicle that was still (docs/results.md,
"the hand-over's drift"). A zero-velocity stop then makes the autopilot's velocity loop fly the
vehicle at minus that error until the hand-over mode is confirmed (0.7-2.7 s: 0.09-1.04 m).

So at the declaration the stop's velocity is the report's error there, ``reported - inertial``
(NED, m/s; the vehicle's velocity in the autopilot's frame when it is truly still), bounded by
:data:`MAX_STOP_VELOCITY_M_S`, and the stop is judged still on ``reported - stop velocity``
(the vehicle's velocity if the error holds for the stop's few ticks). It is still a velocity
setpoint with zero acceleration: the companion never ends on an acceleration.
"""

from __future__ import annotations

import numpy as np

from companion.core.types import FloatArray

MAX_STOP_VELOCITY_M_S = 1.0
"""Bound on the stop's velocity (m/s): the largest report error seen at a declaration on PX4
SITL was 0.83 m/s; a filter gone wrong cannot send the vehicle faster than this."""


def stop_velocity(reported_m_s: FloatArray, inertial_m_s: FloatArray) -> FloatArray:
    """The stop's velocity setpoint (NED m/s): ``reported - inertial``, its norm bounded by
    :data:`MAX_STOP_VELOCITY_M_S`; zero where either is not finite."""
    err = np.asarray(reported_m_s, dtype=np.float64) - np.asarray(inertial_m_s, dtype=np.float64)
    if not np.all(np.isfinite(err)):
        return np.zeros_like(err)
    norm = float(np.linalg.norm(err))
    if norm > MAX_STOP_VELOCITY_M_S:
        err = err * (MAX_STOP_VELOCITY_M_S / norm)
    out: FloatArray = err
    return out


def stop_speed(reported_m_s: FloatArray, stop_velocity_m_s: FloatArray) -> float:
    """The vehicle's speed under the stop (m/s): the report less the stop's velocity."""
    diff = np.asarray(reported_m_s, dtype=np.float64) - stop_velocity_m_s
    return float(np.sqrt(diff @ diff))
