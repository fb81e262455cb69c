"""One image -> the bearings of the mapped markers, optical frame (pure: no I/O, no clock).

:class:`BearingPipeline` checks the frame against the calibration (size, type),
detects the markers, maps their ids to landmark ids, and turns each marker's corners
into a unit ray through its centre with a 1-sigma angle
(:func:`companion.detect.geometry.marker_ray`). What it cannot use is reported, not
raised: a frame of the wrong size raises :class:`FrameError` (nothing is published for
it); a marker whose id is not in the map, a landmark seen twice in one frame
(ambiguous: both copies are dropped) and a degenerate quadrilateral are listed in
:attr:`FrameBearings.rejected` with their reason, and the other markers of the frame
are kept: one stray tag in view must not blind the vehicle.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import cv2
import numpy as np

from companion.core.types import FloatArray
from companion.detect.geometry import Calibration, marker_ray
from companion.detect.markers import MarkerDetector, RawMarker


class FrameError(ValueError):
    """A frame the pipeline cannot use at all; ``reason`` is a short counter name."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True, slots=True)
class LandmarkRay:
    """A mapped marker: landmark id, marker id, unit ray (optical frame), sigma, corners."""

    landmark_id: str
    marker_id: int
    ray_cam: FloatArray
    sigma_rad: float
    corners_px: FloatArray


@dataclass(frozen=True, slots=True)
class FrameBearings:
    """What one frame gave: the usable rays and (reason, marker id) for every marker dropped."""

    rays: tuple[LandmarkRay, ...]
    rejected: tuple[tuple[str, int], ...] = field(default_factory=tuple)


def to_grey(image: np.ndarray) -> np.ndarray:
    """A single-channel uint8 view or copy of a mono, BGR or BGRA uint8 image.

    Raises
    ------
    FrameError
        Not a 2-D or 3-D uint8 array with 1, 3 or 4 channels.
    """
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        raise FrameError("decode", "frame is not an 8-bit image")
    if image.ndim == 2:
        return image
    if image.ndim == 3 and image.shape[2] == 1:
        return image[:, :, 0]
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
    raise FrameError("decode", f"frame of shape {image.shape} is not a mono or colour image")


class BearingPipeline:
    """Detection and calibrated bearings for one camera.

    Parameters
    ----------
    calib
        Intrinsics; frames must have its size.
    marker_ids
        Dictionary id -> landmark id.
    detector
        The marker detector (its dictionary must be the one the markers are printed from).
    min_corner_sigma_px
        Floor of the per-detection corner noise estimate.
    """

    def __init__(self, calib: Calibration, marker_ids: dict[int, str], detector: MarkerDetector,
                 min_corner_sigma_px: float = 0.1) -> None:
        self.calib = calib
        self.marker_ids = dict(marker_ids)
        self.detector = detector
        self.min_corner_sigma_px = min_corner_sigma_px

    def process(self, image: np.ndarray) -> FrameBearings:
        """Detect, map and measure (see the module docstring).

        Raises
        ------
        FrameError
            ``decode`` (not an image) or ``size`` (not the calibration's size).
        """
        grey = to_grey(image)
        h, w = grey.shape
        if (w, h) != (self.calib.width_px, self.calib.height_px):
            raise FrameError("size", f"frame is {w}x{h} but the calibration "
                           f"({self.calib.source}) is for {self.calib.width_px}x"
                           f"{self.calib.height_px}")
        return self.measure(self.detector.detect(grey, self.calib))

    def measure(self, markers: list[RawMarker]) -> FrameBearings:
        """Map and measure already detected markers."""
        rejected: list[tuple[str, int]] = []
        mapped: list[RawMarker] = []
        for m in markers:
            if m.marker_id in self.marker_ids:
                mapped.append(m)
            else:
                rejected.append(("unknown_id", m.marker_id))
        twice = {lid for lid, n in Counter(self.marker_ids[m.marker_id] for m in mapped).items()
                 if n > 1}
        rays: list[LandmarkRay] = []
        for m in mapped:
            lid = self.marker_ids[m.marker_id]
            if lid in twice:
                rejected.append(("duplicate", m.marker_id))
                continue
            try:
                mr = marker_ray(m.corners_px, self.calib, self.min_corner_sigma_px)
            except ValueError:
                rejected.append(("degenerate", m.marker_id))
                continue
            if not math.isfinite(mr.sigma_rad) or not np.all(np.isfinite(mr.ray_cam)):
                rejected.append(("degenerate", m.marker_id))
                continue
            rays.append(LandmarkRay(lid, m.marker_id, mr.ray_cam, mr.sigma_rad, m.corners_px))
        return FrameBearings(tuple(rays), tuple(rejected))
