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
format requires.

All randomness comes from the injected Generator, split into one stream per
purpose (:class:`CameraStreams`): the dropout draws, the noise draws, the count
of false detections and their ids and bearings. Each stream's draws per frame
have a fixed shape (k uniforms, k x d normals, one Poisson count, three
uniforms per false detection) and are drawn whether the landmark is in view or
not, so the batched lockstep engine can draw a stream's numbers ahead in blocks
and get exactly the numbers one camera draws frame by frame. The detection
maths (:func:`detect`, :func:`false_detection`) broadcast over leading batch
axes and are the functions both engines call.

Latency is not applied here: the frame carries its capture stamp; the caller
delivers it ``latency_s`` later (lockstep queues it, the camera node sleeps).
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass

import numpy as np

from companion.core.measurement import (
    bearings_from,
    cone_cos,
    in_cone,
    perturb_bearings,
    tangent_basis,
)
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


@dataclass(frozen=True)
class CameraStreams:
    """The camera's random streams, one Generator per purpose (module docstring).

    Attributes
    ----------
    dropout
        ``random(k)`` per frame (when ``dropout`` > 0): landmark i is missed when its
        draw is below ``dropout``.
    noise
        ``normal(0, noise_rad, (k, d))`` per frame (when ``noise_rad`` > 0).
    false_count
        ``poisson(false_rate)`` per frame (when ``false_rate`` > 0).
    false_draw
        ``random(3)`` per false detection: its id, its angle off the axis, its azimuth.
    """

    dropout: np.random.Generator
    noise: np.random.Generator
    false_count: np.random.Generator
    false_draw: np.random.Generator

    @classmethod
    def spawn(cls, rng: np.random.Generator) -> CameraStreams:
        """Four independent streams spawned from ``rng`` (its seed sequence's children)."""
        a, b, c, d = rng.spawn(4)
        return cls(dropout=a, noise=b, false_count=c, false_draw=d)


def bearing_in_cone(axis: FloatArray, fov_rad: float | FloatArray,
                    draws: FloatArray) -> FloatArray:
    """A bearing inside the cone around ``axis`` (..., d) from two uniforms in [0, 1).

    ``draws[..., 0]`` sets the angle off the axis (uniform in [0, fov/2)), ``draws[..., 1]``
    the azimuth (uniform in [0, 2 pi); in 2-D: the side, left below 0.5).
    """
    axis = np.asarray(axis, dtype=np.float64)
    angle = (0.5 * np.asarray(fov_rad)) * draws[..., 0]
    basis = tangent_basis(axis)
    if basis.shape[-2] == 1:
        direction = basis[..., 0, :] * np.where(draws[..., 1] < 0.5, 1.0, -1.0)[..., None]
    else:
        phi = (2.0 * math.pi) * draws[..., 1]
        direction = (np.cos(phi)[..., None] * basis[..., 0, :]
                     + np.sin(phi)[..., None] * basis[..., 1, :])
    out: FloatArray = np.cos(angle)[..., None] * axis + np.sin(angle)[..., None] * direction
    return out


def random_bearing_in_cone(
    axis: FloatArray, fov_rad: float, rng: np.random.Generator
) -> FloatArray:
    """A bearing drawn uniformly in angle inside the cone around ``axis`` (two uniforms)."""
    return bearing_in_cone(axis, fov_rad, rng.random(2))


def false_detection(axis: FloatArray, fov_rad: float | FloatArray, draws: FloatArray,
                    k: int) -> tuple[np.ndarray, FloatArray]:
    """A false detection from three uniforms ``draws`` (..., 3): (landmark index, bearing).

    The id is uniform over the k landmarks, the bearing uniform in angle inside the cone.
    """
    index = np.minimum((draws[..., 0] * k).astype(np.int64), k - 1)
    return index, bearing_in_cone(axis, fov_rad, draws[..., 1:])


def detect(
    truth: FloatArray,
    seen: np.ndarray,
    dropout: float | FloatArray,
    dropout_draw: FloatArray | None,
    noise_draw: FloatArray | None,
) -> tuple[FloatArray, np.ndarray]:
    """The detections of one frame from its draws: (bearings (..., k, d), kept (..., k)).

    Parameters
    ----------
    truth
        True bearings, (..., k, d).
    seen
        Inside the cone, (..., k).
    dropout
        Miss probability (per camera: scalar or (...)).
    dropout_draw
        Uniforms (..., k), None for no dropouts: landmark i is missed when its draw is
        below ``dropout``.
    noise_draw
        Isotropic normal draws (..., k, d) of 1-sigma ``noise_rad``, None for no noise
        (:func:`companion.core.measurement.perturb_bearings`).
    """
    keep = seen
    if dropout_draw is not None:
        keep = seen & (dropout_draw >= np.asarray(dropout)[..., None])
    bearings = truth if noise_draw is None else perturb_bearings(truth, noise_draw)
    return bearings, keep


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
        Where all randomness comes from: a Generator (the four streams are spawned from
        it) or the :class:`CameraStreams` themselves.
    """

    def __init__(
        self,
        params: CameraParams,
        landmark_ids: tuple[str, ...],
        landmarks_m: FloatArray,
        rng: np.random.Generator | CameraStreams,
    ) -> None:
        self.params = params
        self.landmark_ids = landmark_ids
        self.landmarks_m = np.asarray(landmarks_m, dtype=np.float64)
        self._streams = rng if isinstance(rng, CameraStreams) else CameraStreams.spawn(rng)
        self._cos_half = cone_cos(params.fov_rad)

    def truth(self, position_m: FloatArray) -> FloatArray:
        """Noise-free bearings to every landmark, shape (k, d)."""
        return bearings_from(position_m, self.landmarks_m)

    def visible(self, position_m: FloatArray, axis: FloatArray) -> np.ndarray:
        """Mask of landmarks inside the cone (before dropouts)."""
        return in_cone(self.truth(position_m), axis, self.params.fov_rad, cos_half=self._cos_half)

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
        r = self._streams
        if truth is None:
            truth = self.truth(position_m)
        k = len(self.landmark_ids)
        seen = in_cone(truth, axis, p.fov_rad, cos_half=self._cos_half)
        bearings, keep = detect(
            truth, seen, p.dropout,
            r.dropout.random(k) if p.dropout > 0.0 else None,
            r.noise.normal(0.0, p.noise_rad, truth.shape) if p.noise_rad > 0.0 else None,
        )
        if occluded:
            keep = keep.copy()
            for idx, lid in enumerate(self.landmark_ids):
                if lid in occluded:
                    keep[idx] = False
        found: dict[str, FloatArray] = {
            self.landmark_ids[n]: bearings[n] for n in np.flatnonzero(keep)
        }
        if p.false_rate > 0.0:
            for _ in range(int(r.false_count.poisson(p.false_rate))):
                index, bearing = false_detection(axis, p.fov_rad, r.false_draw.random(3), k)
                found[self.landmark_ids[int(index)]] = bearing
        detections = tuple(Detection(landmark_id=lid, bearing_ned=b) for lid, b in found.items())
        return BearingFrame(stamp_s=stamp_s, detections=detections)
