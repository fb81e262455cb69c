"""Fiducial detection with OpenCV's ArUco module (AprilTag 36h11 and the ArUco families).

:class:`MarkerDetector` wraps ``cv2.aruco.ArucoDetector``: a grey image in, the
integer ids and the four corners of every marker found out, corners in pixels in
the ArUco order (top-left, top-right, bottom-right, bottom-left of the marker as
printed, clockwise). Corner refinement (``refine``) is OpenCV's: ``contour`` (lines fitted
to the marker's edges, corners at their intersections; the default here: on rendered
frames it gave the smallest bearing error, p50 0.017 deg and p99 0.087 deg against
0.023 / 0.21 for ``subpix``, and a ``sigma_deg`` that matches the errors, docs/detect.md),
``subpix`` (``cornerSubPix`` at each corner), ``apriltag`` (the AprilTag quad fit) or
``none``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from companion.core.types import FloatArray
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
    """

    def __init__(self, dictionary_name: str = "apriltag_36h11", refine: Refine = "contour") -> None:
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
        self._detector = cv2.aruco.ArucoDetector(dictionary(dictionary_name), params)

    def detect(self, grey: np.ndarray) -> list[RawMarker]:
        """Markers in a single-channel uint8 image (an id seen twice is kept twice)."""
        corners, ids, _ = self._detector.detectMarkers(grey)
        if ids is None:
            return []
        return [RawMarker(int(i), np.asarray(c, dtype=np.float64).reshape(4, 2))
                for i, c in zip(ids.ravel(), corners, strict=True)]
