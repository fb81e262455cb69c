"""Fiducial detection with OpenCV's ArUco module (AprilTag 36h11 and the ArUco families).

:class:`MarkerDetector` wraps ``cv2.aruco.ArucoDetector``: a grey image in, the
integer ids and the four corners of every marker found out, corners in pixels in
the ArUco order (top-left, top-right, bottom-right, bottom-left of the marker as
printed, clockwise). Corner refinement (``refine``) is OpenCV's: ``contour`` (lines fitted
to the marker's edges, corners at their intersections; the default here: on rendered
frames, refined in the patch described below, it gave the smallest bearing error on
every lens measured, p50 0.008 / p99 0.050 deg against 0.023 / 0.19 for ``subpix`` on a
90 deg camera, and a ``sigma_deg`` that covers the errors, docs/detect_distortion.md),
``subpix`` (``cornerSubPix`` at each corner), ``apriltag`` (the AprilTag quad fit) or
``none``.

Lens distortion. A lens bends the marker's straight edges, so a refinement that fits
lines (``contour``) or a quad (``apriltag``) to the raw image puts the corners off the
edges' true ends: with k1 = -0.28 close up, bearing errors 6x those of an ideal lens and
up to 19x the published ``sigma_deg`` (docs/detect_distortion.md). Given the calibration
(:meth:`MarkerDetector.detect`), each marker found in the raw image is refined again in
undistorted coordinates: its neighbourhood is resampled (bicubic) into an ideal pinhole
image of twice the calibration's focal length (:data:`PATCH_SCALE`;
``initUndistortRectifyMap`` for that patch only), detected and refined there, and the
refined corners are distorted back into raw pixels (so every caller sees raw-image
corners as before). The 2x sampling also helps an undistorted lens: the contour
refinement fits its lines to contour points traced at half-pixel steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from companion.core.types import FloatArray
from companion.detect.geometry import Calibration, undistort_normalized
from companion.errors import ConfigError

Refine = Literal["subpix", "apriltag", "contour", "none"]

DICTIONARIES: dict[str, int] = {
    "apriltag_36h11": cv2.aruco.DICT_APRILTAG_36h11,
    "apriltag_25h9": cv2.aruco.DICT_APRILTAG_25h9,
    "apriltag_16h5": cv2.aruco.DICT_APRILTAG_16h5,
    "aruco_original": cv2.aruco.DICT_ARUCO_ORIGINAL,
    "4x4_50": cv2.aruco.DICT_4X4_50,
    "4x4_1000": cv2.aruco.DICT_4X4_1000,
    "5x5_1000": cv2.aruco.DICT_5X5_1000,
    "6x6_1000": cv2.aruco.DICT_6X6_1000,
    "7x7_1000": cv2.aruco.DICT_7X7_1000,
}
"""Dictionary names accepted in camera and world files -> OpenCV's constant."""

_REFINE = {
    "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
    "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
    "contour": cv2.aruco.CORNER_REFINE_CONTOUR,
    "none": cv2.aruco.CORNER_REFINE_NONE,
}


def dictionary(name: str) -> cv2.aruco.Dictionary:
    """OpenCV's predefined dictionary of this name (ConfigError if unknown)."""
    if name not in DICTIONARIES:
        raise ConfigError(f"markers.dictionary: {name!r} unknown (use one of "
                          f"{', '.join(DICTIONARIES)})")
    return cv2.aruco.getPredefinedDictionary(DICTIONARIES[name])


def marker_cells(name: str) -> int:
    """Cells across a marker of this dictionary, black border included (36h11: 8)."""
    return int(dictionary(name).markerSize) + 2


@dataclass(frozen=True, slots=True)
class RawMarker:
    """One marker found in an image: its dictionary id and corners (4, 2) in pixels."""

    marker_id: int
    corners_px: FloatArray


class MarkerDetector:
    """ArUco / AprilTag detection on grey images.

    Parameters
    ----------
    dictionary_name
        A key of :data:`DICTIONARIES`.
    refine
        Corner refinement method.
    undistort
        Refine in undistorted coordinates when :meth:`detect` is given a calibration with
        distortion (see the module docstring); False: in the raw image, as OpenCV does.
    """

    def __init__(self, dictionary_name: str = "apriltag_36h11", refine: Refine = "contour",
                 undistort: bool = True) -> None:
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = _REFINE[refine]
        # For refine: subpix. OpenCV (>= 4.9) caps the window at relativeCornerRefinmentWinSize
        # cells (default 0.3: about one pixel on a marker 25 px across, too small to fit);
        # half a cell, at most 3 px, measured best on rendered markers (corner RMS 0.22 px
        # against 0.45 px at 0.3); a whole cell reaches the data bits.
        params.cornerRefinementWinSize = 3
        if hasattr(params, "relativeCornerRefinmentWinSize"):
            params.relativeCornerRefinmentWinSize = 0.5
        params.cornerRefinementMaxIterations = 50
        params.cornerRefinementMinAccuracy = 0.01
        self.dictionary_name = dictionary_name
        self.refine = refine
        self.undistort = undistort
        self._detector = cv2.aruco.ArucoDetector(dictionary(dictionary_name), params)

    def detect(self, grey: np.ndarray, calib: Calibration | None = None) -> list[RawMarker]:
        """Markers in a single-channel uint8 image (an id seen twice is kept twice).

        ``calib``: the image's intrinsics; given (and ``undistort``), corners are refined
        again in an undistorted patch around each marker (module docstring). Corners are
        raw-image pixels either way.
        """
        corners, ids, _ = self._detector.detectMarkers(grey)
        if ids is None:
            return []
        found = [RawMarker(int(i), np.asarray(c, dtype=np.float64).reshape(4, 2))
                 for i, c in zip(ids.ravel(), corners, strict=True)]
        if calib is None or not self.undistort:
            return found
        scale = 1 if self.refine == "subpix" else PATCH_SCALE
        return [refine_undistorted(self._detector, grey, m, calib, scale) for m in found]


PATCH_MARGIN = 0.3
"""Margin of the undistorted patch around a marker, in marker edges (its quiet zone and more)."""
PATCH_SCALE = 2
"""Patch pixels per ideal pixel for ``contour``, ``apriltag`` and ``none``: the contour of the
thresholded patch is then traced at half-pixel steps (measured: close-up p50 0.007 ->
0.0024 deg, 10-40 m 0.012 -> 0.0032, docs/detect_distortion.md). ``subpix`` uses 1 (its
window is in pixels; at 2 it measured 2x worse)."""
PATCH_INTERP = cv2.INTER_CUBIC
MAX_PATCH_PX = 2048
"""A marker whose undistorted patch would be larger is kept as found in the raw image."""


def _ideal_px(norm: FloatArray, k: FloatArray) -> FloatArray:
    """Normalised points (n, 2) -> pixels of the ideal pinhole camera K."""
    out: FloatArray = norm @ k[:2, :2].T + k[:2, 2]
    return out


def _distorted_px(norm: FloatArray, calib: Calibration) -> FloatArray:
    """Normalised ideal points (n, 2) -> raw-image pixels through the calibration's lens."""
    pts = np.column_stack([norm, np.ones(len(norm))]).reshape(-1, 1, 3)
    k = np.asarray(calib.camera_matrix, dtype=np.float64)
    d = np.asarray(calib.dist_coeffs, dtype=np.float64)
    if calib.model == "fisheye":
        px, _ = cv2.fisheye.projectPoints(pts, np.zeros((3, 1)), np.zeros((3, 1)), k, d)
    else:
        px, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), k, d)
    out: FloatArray = np.asarray(px, dtype=np.float64).reshape(-1, 2)
    return out


def refine_undistorted(detector: cv2.aruco.ArucoDetector, grey: np.ndarray, marker: RawMarker,
                       calib: Calibration, scale: int = PATCH_SCALE) -> RawMarker:
    """``marker`` detected and refined again in an undistorted patch around it.

    The patch is the ideal pinhole image of the marker's neighbourhood (the calibration's
    K, times ``scale``, shifted to the patch; bicubic resampling of the raw image); the
    marker of the same id nearest to the raw estimate is taken, and its corners mapped
    back to raw pixels. If the patch would be too large or the marker is not found in it
    (or its corners moved more than a fifth of an edge), the raw detection is returned
    unchanged.
    """
    k = np.asarray(calib.camera_matrix, dtype=np.float64)
    ideal = _ideal_px(undistort_normalized(marker.corners_px, calib), k)
    edge = float(np.max(np.linalg.norm(ideal - np.roll(ideal, 1, axis=0), axis=1)))
    if not np.all(np.isfinite(ideal)) or not edge > 0.0:
        return marker
    margin = PATCH_MARGIN * edge + 4.0
    x0, y0 = (math.floor(float(v)) for v in ideal.min(axis=0) - margin)
    x1, y1 = (math.ceil(float(v)) for v in ideal.max(axis=0) + margin)
    sc = scale
    w, h = sc * (x1 - x0), sc * (y1 - y0)
    if max(w, h) > MAX_PATCH_PX:
        return marker
    # Patch pixel (i, j) = ideal pixel (x0 + (i - c) / sc, ...), c = (sc - 1) / 2.
    k_patch = np.array([[sc * k[0, 0], sc * k[0, 1], sc * (k[0, 2] - x0) + 0.5 * (sc - 1)],
                        [0.0, sc * k[1, 1], sc * (k[1, 2] - y0) + 0.5 * (sc - 1)],
                        [0.0, 0.0, 1.0]])
    d = np.asarray(calib.dist_coeffs, dtype=np.float64)
    if calib.model == "fisheye":
        mx, my = cv2.fisheye.initUndistortRectifyMap(k, d, np.eye(3), k_patch, (w, h),
                                                     cv2.CV_32FC1)
    else:
        mx, my = cv2.initUndistortRectifyMap(k, d, None, k_patch, (w, h), cv2.CV_32FC1)
    patch = cv2.remap(grey, mx, my, PATCH_INTERP, borderMode=cv2.BORDER_REPLICATE)
    corners, ids, _ = detector.detectMarkers(patch)
    if ids is None:
        return marker
    k_inv = np.linalg.inv(k_patch)
    best: FloatArray | None = None
    best_d = 0.2 * edge
    for i, c in zip(ids.ravel(), corners, strict=True):
        if int(i) != marker.marker_id:
            continue
        cand = np.asarray(c, dtype=np.float64).reshape(4, 2) @ k_inv[:2, :2].T + k_inv[:2, 2]
        dist = float(np.max(np.linalg.norm(_ideal_px(cand, k) - ideal, axis=1)))
        if dist <= best_d:
            best, best_d = cand, dist
    if best is None:
        return marker
    norm = best
    return RawMarker(marker.marker_id, _distorted_px(norm, calib))
