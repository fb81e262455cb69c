"""The camera's measurement model, shared by the simulator and the tracker.

One copy of the geometry (Stone Soup's rule: the simulator and the filter use
the same measurement model):

- h(x) = u(x, p_i) = (p_i - x) / |p_i - x|, eq. (bearingdef): the bearing
  from the camera at x to landmark p_i, NED.
- the camera cone: a landmark is in view when angle(u_i, axis) <= phi_FOV / 2.
- angular noise: a bearing is perturbed by a small rotation, per-axis 1-sigma
  ``sigma_rad`` in the plane orthogonal to u; its covariance on the unit
  sphere's tangent plane is sigma² P(u) (what the tracker uses as R).
"""

from __future__ import annotations

import math

import numpy as np

from companion.core.types import FloatArray


def bearings_from(position_m: FloatArray, landmarks_m: FloatArray) -> FloatArray:
    """Unit bearings from ``position_m`` (d,) to each row of ``landmarks_m`` (k, d).

    A landmark at the position itself has no bearing; its row is returned as
    zeros (the caller treats it as not visible).
    """
    diff = np.asarray(landmarks_m, dtype=np.float64) - np.asarray(position_m, dtype=np.float64)
    # sqrt(add.reduce(x * x)) along rows: what np.linalg.norm(axis=1) computes.
    norm = np.sqrt((diff * diff).sum(axis=1, keepdims=True))
    if bool((norm > 1e-9).all()):
        direct: FloatArray = diff / norm
        return direct
    out = np.zeros_like(diff)
    ok = norm[:, 0] > 1e-9
    out[ok] = diff[ok] / norm[ok]
    return out


def in_cone(bearings: FloatArray, axis: FloatArray, fov_rad: float) -> np.ndarray:
    """Boolean mask: which unit bearings lie inside the cone of full angle ``fov_rad``.

    ``axis`` is the camera's optical axis (unit, NED). Zero rows are never inside.
    """
    cos_half = math.cos(0.5 * fov_rad)
    dots = np.asarray(bearings, dtype=np.float64) @ np.asarray(axis, dtype=np.float64)
    nonzero = np.any(bearings != 0.0, axis=1)
    mask: np.ndarray = (dots >= cos_half) & nonzero
    return mask


def mean_bearing(bearings: FloatArray) -> FloatArray:
    """v: the normalised sum of bearings (the gimbal's aim point); zeros if undefined."""
    s = np.asarray(bearings, dtype=np.float64).sum(axis=0)
    n = float(np.linalg.norm(s))
    return s / n if n > 1e-12 else np.zeros_like(s)


def tangent_basis(u: FloatArray) -> FloatArray:
    """Rows spanning the plane orthogonal to unit ``u``: shape (d-1, d)."""
    u = np.asarray(u, dtype=np.float64)
    if u.shape[0] == 2:
        return np.array([[-u[1], u[0]]])
    helper = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(u, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    return np.vstack([e1, e2])


def add_angular_noise(
    u: FloatArray, sigma_rad: float, rng: np.random.Generator
) -> FloatArray:
    """Perturb unit bearings (k, d) by per-axis angular noise of 1-sigma ``sigma_rad``.

    Each row moves by the tangent-plane projection P(u) n of an isotropic
    N(0, sigma² I) draw n (so independent N(0, sigma²) along every tangent
    axis, covariance sigma² P(u)), then is renormalised: a small rotation.
    """
    u = np.asarray(u, dtype=np.float64)
    if sigma_rad <= 0.0 or u.shape[0] == 0:
        return u.copy()
    n = rng.normal(0.0, sigma_rad, size=u.shape)
    n -= u * np.sum(n * u, axis=1, keepdims=True)
    w = u + n
    out: FloatArray = w / np.sqrt(np.sum(w * w, axis=1, keepdims=True))
    return out


def angular_noise_cov(u: FloatArray, sigma_rad: float) -> FloatArray:
    """Covariance of :func:`add_angular_noise` on the bearing vector: sigma² P(u)."""
    u = np.asarray(u, dtype=np.float64)
    d = u.shape[0]
    return (sigma_rad**2) * (np.eye(d) - np.outer(u, u))
