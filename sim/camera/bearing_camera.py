"""Pure camera model: truth -> :class:`BearingFrame` in NED.

The camera at position x with optical axis ``axis`` (unit, NED) sees landmark
p_i when angle(u_i, axis) <= phi_FOV / 2, u_i = h(x) of eq. (bearingdef)
(:func:`companion.core.measurement.bearings_from`, the same function the
tracker's model is built on). Each seen landmark is missed with probability
``dropout``; each kept bearing is perturbed by per-axis angular noise
(:func:`companion.core.measurement.add_angular_noise`). A Poisson number of
false detections (mean ``false_rate`` per frame) take a random id of the
landmark set and a random bearing inside the cone; one whose id was detected
replaces that detection (a mis-association), so ids stay unique as the wire
format requires. All randomness comes from the injected Generator.

Latency is not applied here: the frame carries its capture stamp; the caller
delivers it ``latency_s`` later (lockstep queues it, the camera node sleeps).
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass

import numpy as np

from companion.core.measurement import add_angular_noise, bearings_from, in_cone, tangent_basis
from companion.core.types import BearingFrame, Detection, FloatArray


@dataclass(frozen=True, slots=True)
class CameraParams:
    """Camera constants (world file ``camera``), radians and seconds."""

    fov_rad: float
    rate_hz: float = 30.0
    noise_rad: float = math.radians(0.3)
    dropout: float = 0.02
    latency_s: float = 0.02
    false_rate: float = 0.0


def random_bearing_in_cone(
    axis: FloatArray, fov_rad: float, rng: np.random.Generator
) -> FloatArray:
    """A bearing drawn uniformly in angle inside the cone around ``axis``."""
    half = 0.5 * fov_rad
    angle = rng.uniform(0.0, half)
    basis = tangent_basis(axis)
    if basis.shape[0] == 1:
        direction = basis[0] * (1.0 if rng.random() < 0.5 else -1.0)
    else:
        phi = rng.uniform(0.0, 2.0 * math.pi)
        direction = math.cos(phi) * basis[0] + math.sin(phi) * basis[1]
    out: FloatArray = math.cos(angle) * np.asarray(axis, float) + math.sin(angle) * direction
    return out


class Camera:
    """A camera on a gimbal, seeing point landmarks.

    Parameters
    ----------
    params
        FOV, rate, noise, dropout, latency, false rate.
    landmark_ids
        Ids, in the row order of ``landmarks_m``.
    landmarks_m
        Landmark positions, NED metres, shape (k, d).
    rng
        The one Generator all randomness comes from.
    """

    def __init__(
        self,
        params: CameraParams,
        landmark_ids: tuple[str, ...],
        landmarks_m: FloatArray,
        rng: np.random.Generator,
    ) -> None:
        self.params = params
        self.landmark_ids = landmark_ids
        self.landmarks_m = np.asarray(landmarks_m, dtype=np.float64)
        self._rng = rng

    def truth(self, position_m: FloatArray) -> FloatArray:
        """Noise-free bearings to every landmark, shape (k, d)."""
        return bearings_from(position_m, self.landmarks_m)

    def visible(self, position_m: FloatArray, axis: FloatArray) -> np.ndarray:
        """Mask of landmarks inside the cone (before dropouts)."""
        return in_cone(self.truth(position_m), axis, self.params.fov_rad)

    def capture(
        self,
        stamp_s: float,
        position_m: FloatArray,
        axis: FloatArray,
        occluded: Collection[str] = (),
        truth: FloatArray | None = None,
    ) -> BearingFrame:
        """One frame at capture time ``stamp_s`` from ``position_m`` along ``axis``.

        ``occluded`` ids are never detected (a fault injected by a test).
        ``truth``: :meth:`truth` at ``position_m`` if the caller has it already.
        """
        p = self.params
        rng = self._rng
        if truth is None:
            truth = self.truth(position_m)
        seen = in_cone(truth, axis, p.fov_rad)
        keep = seen & (rng.random(len(seen)) >= p.dropout)
        if occluded:
            for idx, lid in enumerate(self.landmark_ids):
                if lid in occluded:
                    keep[idx] = False
        rows = np.flatnonzero(keep)
        noisy = add_angular_noise(truth[rows], p.noise_rad, rng)
        found: dict[str, FloatArray] = {
            self.landmark_ids[r]: noisy[n] for n, r in enumerate(rows)
        }
        if p.false_rate > 0.0:
            for _ in range(int(rng.poisson(p.false_rate))):
                lid = self.landmark_ids[int(rng.integers(len(self.landmark_ids)))]
                found[lid] = random_bearing_in_cone(axis, p.fov_rad, rng)
        detections = tuple(Detection(landmark_id=lid, bearing_ned=b) for lid, b in found.items())
        return BearingFrame(stamp_s=stamp_s, detections=detections)
