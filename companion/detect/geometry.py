"""Pure camera geometry: pixels -> unit rays in the optical frame -> NED.

Frames. The optical frame is OpenCV's: x right, y down, z forward (docs/interfaces.md,
``frame: camera``). The gimbal frame is MAVLink's FRD: x forward along the optical
axis, y right, z down; GIMBAL_DEVICE_ATTITUDE_STATUS's quaternion ``q_ned_gimbal``
rotates gimbal vectors into NED. Hence ``R_ned_camera = R(q_ned_gimbal) M`` with
M = [e_y e_z e_x] (optical x = gimbal y, optical y = gimbal z, optical z = gimbal x).
Quaternions are [w, x, y, z] (Hamilton), ``R(q) b_cam = b_ned`` as in
:func:`companion.protocol.bearing_codec.quaternion_matrix`.

Marker centre. The bearing of a marker is the ray through the image of its physical
centre. A perspective projection maps lines to lines, so the centre of the square (the
intersection of its diagonals) images to the intersection of the diagonals of the
imaged quadrilateral; the mean of the four imaged corners does not (a tilted square's
near corners spread further apart than its far ones, pulling the mean toward the
camera). Lens distortion bends lines, so the corners are undistorted first and the
diagonals intersected in the normalised (ideal pinhole) image plane.

Sigma. Four corners of a square give 8 numbers; its pose up to scale (rotation 3, the
direction of the translation 2, depth over size 1) has 6, so a planar-square fit (OpenCV's
IPPE_SQUARE) leaves 2 degrees of freedom of residual: the corner noise estimate is
sigma_c^2 = sum(r^2) / 2 (pixels), floored at ``min_corner_sigma_px``. The centre, from
two diagonals through the four corners, carries about half of it: sigma_centre =
sigma_c / 2; the angle is sigma_centre / f (times cos of the off-axis angle for a
pinhole lens, whose pixels subtend less off axis). An attitude uncertainty is added in
quadrature by the caller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from companion.core.types import FloatArray
from companion.protocol.bearing_codec import quaternion_from_matrix as quat_from_matrix

Model = Literal["pinhole", "fisheye"]

PINHOLE_COEFF_COUNTS = (0, 4, 5, 8, 12, 14)
"""Lengths OpenCV accepts for pinhole distortion (k1 k2 p1 p2 [k3 [k4 k5 k6 [s1..s4 [tx ty]]]])."""

_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)

GIMBAL_TO_OPTICAL: FloatArray = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
"""M: columns are the optical x, y, z axes written in the gimbal's FRD frame."""


@dataclass(frozen=True, slots=True)
class Calibration:
    """Camera intrinsics for one image size.

    Attributes
    ----------
    model : ``pinhole`` | ``fisheye``
        OpenCV's pinhole model (``calibrateCamera``; k1 k2 p1 p2 [k3 ...]) or its fisheye
        (equidistant) model (``cv::fisheye::calibrate``; k1 k2 k3 k4).
    width_px, height_px : int
        The image size the calibration was made at; frames of another size are refused.
    camera_matrix : FloatArray
        K, 3x3: fx, fy, cx, cy in pixels (skew allowed).
    dist_coeffs : FloatArray
        Distortion coefficients in OpenCV's order, shape (n,).
    source : str
        Where it came from, for messages.
    """

    model: Model
    width_px: int
    height_px: int
    camera_matrix: FloatArray
    dist_coeffs: FloatArray
    source: str = "inline"

    @property
    def focal_px(self) -> float:
        """The mean focal length, pixels (the scale of pixel errors -> angles)."""
        return 0.5 * float(self.camera_matrix[0, 0] + self.camera_matrix[1, 1])

    def check(self) -> str | None:
        """Why this calibration is unusable, or None if it is fine."""
        k = self.camera_matrix
        if k.shape != (3, 3) or not np.all(np.isfinite(k)):
            return "camera_matrix must be 3x3 finite numbers"
        if not (k[0, 0] > 0 and k[1, 1] > 0) or k[2, 0] != 0 or k[2, 1] != 0 or k[2, 2] != 1:
            return "camera_matrix must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0"
        if not (0 <= k[0, 2] <= self.width_px and 0 <= k[1, 2] <= self.height_px):
            return (f"principal point ({k[0, 2]:g}, {k[1, 2]:g}) outside the "
                    f"{self.width_px}x{self.height_px} image")
        if self.width_px <= 0 or self.height_px <= 0:
            return "image size must be positive"
        d = self.dist_coeffs
        if d.ndim != 1 or not np.all(np.isfinite(d)):
            return "distortion coefficients must be finite numbers"
        if self.model == "fisheye" and d.shape[0] != 4:
            return f"the fisheye model has 4 coefficients (k1 k2 k3 k4), got {d.shape[0]}"
        if self.model == "pinhole" and d.shape[0] not in PINHOLE_COEFF_COUNTS:
            return (f"the pinhole model takes 4, 5, 8, 12 or 14 coefficients, got {d.shape[0]}")
        return None


@dataclass(frozen=True, slots=True)
class MarkerRay:
    """The bearing of one marker in the optical frame.

    Attributes
    ----------
    ray_cam : FloatArray
        Unit ray through the marker's centre, optical frame (x right, y down, z forward).
    centre_norm : FloatArray
        The centre in the normalised image plane (x/z, y/z).
    corner_sigma_px : float
        Estimated corner noise (1 sigma, pixels, floored).
    sigma_rad : float
        1-sigma angular uncertainty of ``ray_cam`` from the corners alone.
    """

    ray_cam: FloatArray
    centre_norm: FloatArray
    corner_sigma_px: float
    sigma_rad: float


def undistort_normalized(points_px: FloatArray, calib: Calibration) -> FloatArray:
    """Pixel coordinates of the distorted image -> normalised ideal coordinates (x/z, y/z).

    Iterates to convergence (OpenCV's default of 5 fixed iterations leaves errors of a
    pixel toward the corners of a strongly distorted image).

    Parameters
    ----------
    points_px
        Shape (n, 2), pixels, origin at the top-left pixel's corner as OpenCV has it.
    calib
        The intrinsics.

    Returns
    -------
    FloatArray
        Shape (n, 2).
    """
    pts = np.asarray(points_px, dtype=np.float64).reshape(-1, 1, 2)
    k = np.asarray(calib.camera_matrix, dtype=np.float64)
    d = np.asarray(calib.dist_coeffs, dtype=np.float64)
    if calib.model == "fisheye":
        out = cv2.fisheye.undistortPoints(pts, k, d, criteria=_UNDISTORT_CRITERIA)
    elif hasattr(cv2, "undistortPointsIter"):  # OpenCV 4.x spelling
        out = cv2.undistortPointsIter(pts, k, d, None, None, _UNDISTORT_CRITERIA)
    else:
        out = cv2.undistortPoints(pts, k, d, criteria=_UNDISTORT_CRITERIA)
    result: FloatArray = np.asarray(out, dtype=np.float64).reshape(-1, 2)
    return result


def diagonal_centre(corners_norm: FloatArray) -> FloatArray:
    """Intersection of the diagonals 0-2 and 1-3 of a quadrilateral, shape (2,).

    Raises
    ------
    ValueError
        The diagonals are parallel or the quadrilateral is degenerate.
    """
    c = np.asarray(corners_norm, dtype=np.float64)
    h = np.hstack([c, np.ones((4, 1))])
    x = np.cross(np.cross(h[0], h[2]), np.cross(h[1], h[3]))
    scale = float(np.abs(h[:, :2]).max()) + 1.0
    if abs(x[2]) < 1e-12 * scale * scale:
        raise ValueError("degenerate marker quadrilateral (parallel diagonals)")
    centre: FloatArray = x[:2] / x[2]
    # The intersection of a convex quadrilateral's diagonals lies inside it.
    lo, hi = c.min(axis=0), c.max(axis=0)
    if np.any(centre < lo - 1e-9) or np.any(centre > hi + 1e-9):
        raise ValueError("marker quadrilateral is not convex")
    return centre


def ray_from_normalized(xy: FloatArray) -> FloatArray:
    """The unit ray (x, y, 1) / |.| of a normalised image point, optical frame."""
    v = np.array([float(xy[0]), float(xy[1]), 1.0])
    out: FloatArray = v / math.sqrt(float(v @ v))
    return out


_SQUARE = np.array([[-0.5, 0.5, 0.0], [0.5, 0.5, 0.0], [0.5, -0.5, 0.0], [-0.5, -0.5, 0.0]])


def square_fit_residual(corners_norm: FloatArray) -> float:
    """RMS over the 8 coordinates of the best planar-square fit, normalised image units.

    The corners are in the ArUco order (top-left, top-right, bottom-right, bottom-left
    of the marker as printed), which is the order IPPE_SQUARE expects for ``_SQUARE``.
    """
    img = np.asarray(corners_norm, dtype=np.float64).reshape(4, 1, 2)
    ok, rvec, tvec = cv2.solvePnP(_SQUARE, img, np.eye(3), None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if not ok:
        return math.inf
    proj, _ = cv2.projectPoints(_SQUARE, rvec, tvec, np.eye(3), None)
    r = proj.reshape(4, 2) - img.reshape(4, 2)
    return math.sqrt(float((r * r).sum()) / 8.0)


def marker_ray(corners_px: FloatArray, calib: Calibration,
               min_corner_sigma_px: float = 0.1) -> MarkerRay:
    """The bearing of a square marker from its four imaged corners (see module docstring).

    Parameters
    ----------
    corners_px
        Shape (4, 2), pixels, ArUco corner order.
    calib
        The intrinsics.
    min_corner_sigma_px
        Floor of the corner noise estimate (the 2-dof residual is itself noisy).

    Raises
    ------
    ValueError
        A degenerate or non-convex quadrilateral.
    """
    norm = undistort_normalized(corners_px, calib)
    centre = diagonal_centre(norm)
    f = calib.focal_px
    rms_px = square_fit_residual(norm) * f
    # RMS over 8 numbers with 2 dof of residual: sigma^2 = sum r^2 / 2 = 4 rms^2.
    sigma_c = max(min_corner_sigma_px, 2.0 * rms_px) if math.isfinite(rms_px) else math.inf
    ray = ray_from_normalized(centre)
    # Pixel error at the centre -> angle. A pinhole pixel subtends less off axis (by cos
    # across the radius, cos^2 along it: the larger is used); an equidistant fisheye's
    # angle is linear in the radius.
    scale = float(ray[2]) if calib.model == "pinhole" else 1.0
    sigma_rad = 0.5 * sigma_c / f * scale
    return MarkerRay(ray_cam=ray, centre_norm=centre, corner_sigma_px=sigma_c, sigma_rad=sigma_rad)


# -- rotations ---------------------------------------------------------------------------

def quat_multiply(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product a * b of [w, x, y, z] quaternions (R(a b) = R(a) R(b))."""
    w1, x1, y1, z1 = (float(c) for c in a)
    w2, x2, y2, z2 = (float(c) for c in b)
    return np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])


def quat_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> FloatArray:
    """ZYX (yaw, then pitch, then roll) Euler angles -> [w, x, y, z], MAVLink's convention."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return np.array([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])


def quat_yaw(yaw_rad: float) -> FloatArray:
    """Rotation by ``yaw_rad`` about NED down."""
    return np.array([math.cos(0.5 * yaw_rad), 0.0, 0.0, math.sin(0.5 * yaw_rad)])


def yaw_of(q: FloatArray) -> float:
    """The ZYX yaw of a quaternion, rad."""
    w, x, y, z = (float(c) for c in q)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def slerp(a: FloatArray, b: FloatArray, frac: float) -> FloatArray:
    """Spherical interpolation from ``a`` (frac 0) to ``b`` (frac 1), shortest way round."""
    qa = np.asarray(a, dtype=np.float64)
    qb = np.asarray(b, dtype=np.float64)
    dot = float(qa @ qb)
    if dot < 0.0:
        qb, dot = -qb, -dot
    if dot > 0.9995:
        out = qa + frac * (qb - qa)
    else:
        theta = math.acos(min(1.0, dot))
        s = math.sin(theta)
        out = (math.sin((1.0 - frac) * theta) / s) * qa + (math.sin(frac * theta) / s) * qb
    result: FloatArray = out / np.linalg.norm(out)
    return result


_Q_GIMBAL_TO_OPTICAL = quat_from_matrix(GIMBAL_TO_OPTICAL)


def q_ned_camera_from_gimbal(q_ned_gimbal: FloatArray) -> FloatArray:
    """``q_ned_camera`` (optical frame -> NED) of a camera looking along the gimbal's x axis."""
    q = quat_multiply(np.asarray(q_ned_gimbal, dtype=np.float64), _Q_GIMBAL_TO_OPTICAL)
    out: FloatArray = q / np.linalg.norm(q)
    return out
