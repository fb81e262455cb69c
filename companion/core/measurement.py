"""The camera's measurement model, shared by the simulator and the tracker.

One copy of the geometry (Stone Soup's rule: the simulator and the filter use
the same measurement model):

- h(x) = u(x, p_i) = (p_i - x) / |p_i - x|, eq. (bearingdef): the bearing
  from the camera at x to landmark p_i, NED.
- the camera cone: a landmark is in view when angle(u_i, axis) <= phi_FOV / 2.
- angular noise: a bearing is perturbed by a small rotation, per-axis 1-sigma
  ``sigma_rad`` in the plane orthogonal to u; its covariance on the unit
  sphere's tangent plane is sigma² P(u) (what the tracker uses as R).

Every function broadcasts over leading batch axes (shapes ``(..., k, d)``), so the
batched lockstep engine (:mod:`sim.lockstep.batched`) runs the same geometry on many
episodes at once; dot products are written as elementwise products summed over the
last axis, one formula for one episode and for many (a BLAS dot rounds differently).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from companion.core.batchops import any_last, dot_last, norm_last
from companion.core.types import FloatArray


def bearings_from(position_m: FloatArray, landmarks_m: FloatArray) -> FloatArray:
    """Unit bearings from ``position_m`` (..., d) to each row of ``landmarks_m`` (..., k, d).

    A landmark at the position itself has no bearing; its row is returned as
    zeros (the caller treats it as not visible).
    """
    diff = (np.asarray(landmarks_m, dtype=np.float64)
            - np.asarray(position_m, dtype=np.float64)[..., None, :])
    # sqrt(add.reduce(x * x)) along rows: what np.linalg.norm(axis=-1) computes.
    norm = norm_last(diff)[..., None]
    if bool((norm > 1e-9).all()):
        direct: FloatArray = diff / norm
        return direct
    ok = norm > 1e-9
    out: FloatArray = np.where(ok, diff / np.where(ok, norm, 1.0), 0.0)
    return out


def cone_cos(fov_rad: float) -> float:
    """cos(phi_FOV / 2): a unit bearing b is inside the cone around ``axis`` when
    b.axis >= this (computed once per camera with :func:`math.cos`)."""
    return math.cos(0.5 * fov_rad)


def in_cone(bearings: FloatArray, axis: FloatArray, fov_rad: float | FloatArray,
            *, cos_half: float | FloatArray | None = None) -> np.ndarray:
    """Boolean mask: which unit bearings (..., k, d) lie inside the cone of full angle ``fov_rad``.

    ``axis`` (..., d) is the camera's optical axis (unit, NED). Zero rows are never inside.
    ``cos_half``: :func:`cone_cos` of ``fov_rad`` if the caller has it already (a batch of
    cameras passes one per episode, shape (...)).
    """
    if cos_half is None:
        cos_half = (cone_cos(float(fov_rad)) if np.ndim(fov_rad) == 0
                    else np.array([cone_cos(f) for f in np.ravel(fov_rad)]).reshape(np.shape(fov_rad)))
    b = np.asarray(bearings, dtype=np.float64)
    dots = dot_last(b, np.asarray(axis, dtype=np.float64)[..., None, :])
    nonzero = any_last(b != 0.0)
    mask: np.ndarray = (dots >= np.asarray(cos_half)[..., None]) & nonzero
    return mask


def mean_bearing(bearings: FloatArray) -> FloatArray:
    """v: the normalised sum of bearings (the gimbal's aim point); zeros if undefined."""
    s = np.asarray(bearings, dtype=np.float64).sum(axis=0)
    n = float(np.linalg.norm(s))
    out: FloatArray = s / n if n > 1e-12 else np.zeros_like(s)
    return out


def angle_between(a: FloatArray | Sequence[float], b: FloatArray | Sequence[float]) -> float:
    """Angle (rad, in [0, pi]) between two 2-D or 3-D vectors; pi if either is zero (norm <= 1e-12).

    ``atan2(|a x b|, a . b)``, in plain floats: exact to rounding over the whole range (an
    ``acos`` of the normalised dot product loses half its digits near 0 and pi, and its
    rounding depends on the BLAS kernel that computes the dot), exactly 0 for parallel and
    exactly pi for opposite vectors (each product of the cross term then cancels exactly).
    """
    ax, ay, *az = (float(x) for x in a)
    bx, by, *bz = (float(x) for x in b)
    if az:
        a3, b3 = az[0], bz[0]
        cx, cy, cz = ay * b3 - a3 * by, a3 * bx - ax * b3, ax * by - ay * bx
        cross = math.sqrt(cx * cx + cy * cy + cz * cz)
        dot = ax * bx + ay * by + a3 * b3
        na2, nb2 = ax * ax + ay * ay + a3 * a3, bx * bx + by * by + b3 * b3
    else:
        cross = abs(ax * by - ay * bx)
        dot = ax * bx + ay * by
        na2, nb2 = ax * ax + ay * ay, bx * bx + by * by
    return math.pi if na2 <= 1e-24 or nb2 <= 1e-24 else math.atan2(cross, dot)


def tangent_basis(u: FloatArray) -> FloatArray:
    """Rows spanning the plane orthogonal to unit ``u`` (..., d): shape (..., d-1, d)."""
    u = np.asarray(u, dtype=np.float64)
    if u.shape[-1] == 2:
        return np.stack([-u[..., 1], u[..., 0]], axis=-1)[..., None, :]
    helper = np.where((np.abs(u[..., 0]) < 0.9)[..., None], np.array([1.0, 0.0, 0.0]),
                      np.array([0.0, 1.0, 0.0]))
    e1 = np.cross(u, helper)
    e1 = e1 / norm_last(e1)[..., None]
    e2 = np.cross(u, e1)
    return np.stack([e1, e2], axis=-2)


def perturb_bearings(u: FloatArray, draw: FloatArray) -> FloatArray:
    """Unit bearings (..., k, d) rotated by a noise draw of the same shape (see
    :func:`add_angular_noise`): u + P(u) n, renormalised."""
    u = np.asarray(u, dtype=np.float64)
    n = draw - u * dot_last(draw, u)[..., None]
    w = u + n
    out: FloatArray = w / norm_last(w)[..., None]
    return out


def add_angular_noise(
    u: FloatArray, sigma_rad: float, rng: np.random.Generator
) -> FloatArray:
    """Perturb unit bearings (..., k, d) by per-axis angular noise of 1-sigma ``sigma_rad``.

    Each row moves by the tangent-plane projection P(u) n of an isotropic
    N(0, sigma² I) draw n (so independent N(0, sigma²) along every tangent
    axis, covariance sigma² P(u)), then is renormalised: a small rotation.
    The draw is ``rng.normal(0, sigma_rad, u.shape)``; nothing is drawn when
    ``sigma_rad`` is 0.
    """
    u = np.asarray(u, dtype=np.float64)
    if sigma_rad <= 0.0 or u.shape[-2] == 0:
        return u.copy()
    return perturb_bearings(u, rng.normal(0.0, sigma_rad, size=u.shape))


def angular_noise_cov(u: FloatArray, sigma_rad: float) -> FloatArray:
    """Covariance of :func:`add_angular_noise` on the bearing vector: sigma² P(u)."""
    u = np.asarray(u, dtype=np.float64)
    d = u.shape[0]
    return (sigma_rad**2) * (np.eye(d) - np.outer(u, u))
