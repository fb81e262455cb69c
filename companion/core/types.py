"""Frozen, slotted value types shared by the core, the codecs and the I/O shell.

Frames and units follow docs/interfaces.md: NED (x north, y east, z down), SI units,
radians inside code. Arrays are numpy float64; they are never mutated after
construction (treat them as read-only).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Detection:
    """One landmark seen in one camera frame.

    Attributes
    ----------
    landmark_id : str
        Id reported by the camera pipeline.
    bearing_ned : FloatArray
        Unit bearing from the camera to the landmark, NED, shape (3,) (or (2,)
        in planar lockstep worlds).
    sigma_rad : float | None
        1-sigma angular noise claimed by the pipeline, if any.
    """

    landmark_id: str
    bearing_ned: FloatArray
    sigma_rad: float | None = None


@dataclass(frozen=True, slots=True)
class BearingFrame:
    """All detections of one camera frame, already rotated into NED.

    Attributes
    ----------
    stamp_s : float
        Capture time, seconds (UNIX time on the wire, simulated time in lockstep).
    detections : tuple[Detection, ...]
        Zero or more detections with distinct ids.
    """

    stamp_s: float
    detections: tuple[Detection, ...] = ()


@dataclass(frozen=True, slots=True)
class VelocityReport:
    """Vehicle velocity as reported by the autopilot (LOCAL_POSITION_NED vx, vy, vz).

    The homing law only ever sees velocity, never position (docs/interfaces.md).
    """

    stamp_s: float
    velocity_ned_m_s: FloatArray


@dataclass(frozen=True, slots=True)
class AccelCommand:
    """An acceleration setpoint, NED, m/s^2 (SET_POSITION_TARGET_LOCAL_NED afx afy afz)."""

    accel_ned_m_s2: FloatArray


@dataclass(frozen=True, slots=True)
class TrackedBearings:
    """The tracker's estimate at one control time: ids and unit bearings, same order.

    Attributes
    ----------
    stamp_s : float
        The control time the estimate is predicted to, s.
    landmark_ids : tuple[str, ...]
        The landmarks tracked now.
    bearings_ned : FloatArray
        Unit bearings, NED, (k, d), rows in ``landmark_ids`` order.
    rates_ned : FloatArray | None
        d/dt of each unit bearing, 1/s, (k, d), tangent to it (orthogonal to its row of
        ``bearings_ned``); None where the source does not estimate rates (the hold-last
        ablation). The safety filter reads it (issue 13); the homing law does not.
    rate_sigma : FloatArray | None
        1-sigma of each rate, 1/s per axis, (k,) (the tracker's covariance).
    rate_lag_s : FloatArray | None
        How far behind the true rate each rate is while the bearing accelerates, s, (k,)
        (the constant-rate filter's lag; inf for a track with no rate yet).
    """

    stamp_s: float
    landmark_ids: tuple[str, ...]
    bearings_ned: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    rates_ned: FloatArray | None = None
    rate_sigma: FloatArray | None = None
    rate_lag_s: FloatArray | None = None
