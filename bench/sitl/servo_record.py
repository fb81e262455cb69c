"""``--mount servo``: the true and the reported camera attitude at every rendered frame.

For each frame the renderer draws, :class:`ServoFrames` keeps the capture time (UNIX s), the
true camera (the truth attitude and the servos' angles, :func:`bench.sitl.servo_mount.
camera_rotation`), the camera ``homing detect`` makes from ArduCopter's newest report
(:func:`bench.sitl.servo_mount.reported_rotation`), the truth and EKF attitudes, the servo
angles commanded and the ones rendered (deg), and the true unit bearings (NED) of the landmarks
inside the true camera's cone. The run's ``samples.json.gz`` gets them (``servo_frames``).

The error that matters to the tracker is the bearing's, not the rotation's: the detector
measures a landmark's ray in the true camera (``c = R_true^T b``) and publishes it turned by
the reported attitude (``R_rep c``), so a landmark's bearing is off by
``angle(R_rep R_true^T b, b)`` (:func:`bearing_errors_deg`): at most the rotation angle,
less when the rotation's axis is near the bearing (a yaw error on a camera looking straight
down turns the picture about its centre). The detector's ``sigma_deg`` is a per-axis sigma of
a 2-axis error (docs/detect.md: 86 % of such errors within 2 sigma), and the project's rule is
that at least 80 % of the bearing errors lie within 2 published sigma, so the attitude's
share of it is ``sigma_deg >= p80(error) / 2`` (:func:`sigma_for`).
"""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np

from companion.core.types import FloatArray
from companion.protocol.bearing_codec import quaternion_from_matrix, quaternion_matrix

WITHIN = 0.80
"""The share of bearing errors the published sigma must cover within 2 sigma (docs/detect.md)."""


def bearing_errors_deg(r_true: FloatArray, r_rep: FloatArray, bearings: FloatArray) -> FloatArray:
    """The angle (deg) between each true unit bearing (rows, NED) and the one the detector
    publishes when it measures it in the true camera ``r_true`` and turns it with ``r_rep``
    (both R_ned_cam)."""
    b = np.asarray(bearings, dtype=np.float64).reshape(-1, 3)
    if b.size == 0:
        return np.zeros(0)
    pub = b @ (r_rep @ r_true.T).T
    cos = np.sum(pub * b, axis=1) / (np.linalg.norm(pub, axis=1) * np.linalg.norm(b, axis=1))
    out: FloatArray = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return out


def sigma_for(errors_deg: FloatArray, within: float = WITHIN) -> float:
    """The smallest per-axis sigma (deg) with ``within`` of ``errors_deg`` inside 2 sigma."""
    e = np.asarray(errors_deg, dtype=np.float64)
    return float(np.quantile(e, within)) / 2.0 if e.size else math.nan


def stats_deg(x: FloatArray) -> dict[str, float | int]:
    """n, p50, p80, p95, p99, max (deg, rounded to 0.001)."""
    x = np.asarray(x, dtype=np.float64)
    if x.size == 0:
        return {"n": 0}
    out: dict[str, float | int] = {"n": int(x.size)}
    for q in (50, 80, 95, 99):
        out[f"p{q}"] = round(float(np.percentile(x, q)), 3)
    out["max"] = round(float(x.max()), 3)
    return out


def _q(r: FloatArray) -> list[float]:
    return [round(float(v), 6) for v in quaternion_from_matrix(r)]


class ServoFrames:
    """The per-frame records of the module docstring (thread-safe)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.rows: list[dict[str, Any]] = []
        self.rotation_deg: list[float] = []
        self.bearing_deg: list[float] = []

    def add(self, t_s: float, r_true: FloatArray, r_rep: FloatArray, rotation_deg: float,
            q_true_body: FloatArray | None, q_ekf: FloatArray, cmd_rad: tuple[float, ...],
            true_rad: tuple[float, ...], bearings: FloatArray | None) -> None:
        """One frame (module docstring); quaternions [w, x, y, z], angles (roll, tilt, pan)."""
        b = np.zeros((0, 3)) if bearings is None else np.asarray(bearings, dtype=np.float64)
        errs = bearing_errors_deg(r_true, r_rep, b)
        row = {"t": round(t_s, 4), "q_cam_true": _q(r_true), "q_cam_reported": _q(r_rep),
               "q_body_true": None if q_true_body is None
               else [round(float(v), 6) for v in np.asarray(q_true_body) / np.linalg.norm(q_true_body)],
               "q_body_ekf": [round(float(v), 6) for v in q_ekf],
               "servo_cmd_deg": [round(math.degrees(a), 3) for a in cmd_rad],
               "servo_true_deg": [round(math.degrees(a), 3) for a in true_rad],
               "bearings_ned": b.round(6).tolist(), "rotation_err_deg": round(rotation_deg, 4),
               "bearing_err_deg": [round(float(e), 4) for e in errs]}
        with self._lock:
            self.rows.append(row)
            self.rotation_deg.append(rotation_deg)
            self.bearing_deg.extend(float(e) for e in errs)

    def snapshot(self) -> list[dict[str, Any]]:
        """Every row so far."""
        with self._lock:
            return list(self.rows)

    def summary(self) -> dict[str, Any]:
        """The bearing errors the report's attitude causes (deg) and the sigma_deg that covers
        :data:`WITHIN` of them within 2 sigma (over every rendered frame, hover included)."""
        with self._lock:
            b = np.asarray(self.bearing_deg, dtype=np.float64)
        return {"bearing_from_attitude_deg": stats_deg(b),
                "sigma_deg_for_80pct_within_2sigma": round(sigma_for(b), 3) if b.size else None}


def rotation_of(q: list[float]) -> FloatArray:
    """R from a recorded [w, x, y, z]."""
    return quaternion_matrix(np.asarray(q, dtype=np.float64))
