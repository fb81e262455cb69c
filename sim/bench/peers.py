"""Two homing laws from the literature, as lockstep :class:`~sim.lockstep.engine.Law` peers.

Both are bearing-only and neither knows the camera's FOV. They fly under the
same acceleration law, gains and limits as the navigation field
(:func:`companion.core.control.double_integrator_accel`: a = accel_gain g -
damping v, norm-clamped, braking only above ``max_speed``), with their own
homing direction g in place of the field f:

- **ALV** (Lambrinos et al. 1998, "A mobile robot employing insect
  strategies for navigation", the average landmark vector): with the
  bearings in a common (compass, here NED) frame, ALV(x) = (1/k) sum u_i and
  g = ALV(x) - ALV(x*) = (1/k) sum (u_i - u_i*). To first order
  g = -(1/k) H (x - x*), H the Hessian of lemma (hessian), so it points home.
- **Tron-Daniilidis** (Tron & Daniilidis 2014, "An optimization approach to
  bearing-only visual homing with applications to a 2-D unicycle model",
  arXiv 1402.3584): the negative gradient of the Lyapunov function
  phi(x) = sum_i d_i f(c_i), d_i = |p_i - x|, c_i = u_i.u_i*. Since
  grad d_i = -u_i and grad c_i = -P(u_i) u_i* / d_i, the ranges cancel::

      -grad phi = sum_i f(c_i) u_i + f'(c_i) P(u_i) u_i*

  which needs bearings only. With f(c) = 1 - c it is k times the ALV
  direction (the paper's observation that ALV is a special case). The
  default here is f(c) = arccos(c)^2 / 2, half the squared angle between
  u_i and u_i* (it equals 1 - c to second order at home, so the two laws
  agree near home and differ far from it). Its f'(c) P(u_i) u_i* is
  -theta_i t_i, t_i the unit tangent at u_i toward u_i*, finite for every
  c (0 where u_i = +-u_i*). Our choice within the paper's family (f(1) = 0,
  f decreasing): the exact f of the paper's experiments could not be
  checked here. g = -(1/k) grad phi, so its scale matches ALV's.

Both laws need the diagnostics that the lockstep loop and the arrival test
read (v, the delta_ij, the FOV margin): each step evaluates the mission's
homing law (:class:`companion.core.homing.HomingLaw`, field options as the
mission sets them) on the same tracked subset, keeps its :class:`HomingStep`
(field value, gimbal axis, visibility, the bearing-only arrival condition)
and replaces only the acceleration with the peer's. So the peers also stop
when the field would (fewer than two usable landmarks) and declare arrival
by the same bearing-only test. Unicycle worlds drive the vehicle from
``step.field`` (eq. unicycle), not from the acceleration, so the peers do not
apply there (:func:`applies_to`).

Controllers are named by string in bench files; :func:`law_factory` turns a
peer name (:data:`PEERS`) or a :data:`sim.lockstep.laws.FIELD_PRESETS` name into
a picklable factory for :class:`sim.lockstep.engine.EpisodeSpec`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from companion.core.control import double_integrator_accel
from companion.core.gain_schedule import scaled_gains
from companion.core.homing import HomingLaw, HomingParams, HomingStep
from companion.core.types import FloatArray, TrackedBearings
from sim.lockstep.laws import FIELD_PRESETS, BatchLaw, Law, LawFactory, field_law

CostShape = Literal["angle2", "linear"]


def alv_direction(u: FloatArray, u_star: FloatArray, mask: np.ndarray | None = None) -> FloatArray:
    """ALV(x) - ALV(x*) = (1/k) sum (u_i - u_i*) (Lambrinos et al. 1998).

    Parameters
    ----------
    u, u_star
        Current and home unit bearings, shape (..., k, d), same landmark order, a common frame.
    mask
        (..., k): the rows to use (the tracked landmarks); None: all. A row left out adds
        an exact 0, so a mask gives the value of its rows passed alone.

    Returns
    -------
    FloatArray
        The homing direction, unitless, norm <= 2, shape (..., d); zeros for k = 0.
    """
    u = np.asarray(u, dtype=np.float64)
    u_star = np.asarray(u_star, dtype=np.float64)
    diff = u - u_star
    if mask is None:
        k = np.full(u.shape[:-2], u.shape[-2])
    else:
        diff = np.where(mask[..., None], diff, 0.0)
        k = mask.sum(axis=-1)
    out: FloatArray = diff.sum(axis=-2) / np.maximum(k, 1)[..., None]
    return out


def tron_cost_terms(c: FloatArray, shape: CostShape) -> tuple[FloatArray, FloatArray]:
    """f(c) and the angle theta = arccos(c) for the cost shape (f is per landmark)."""
    c = np.clip(c, -1.0, 1.0)
    theta = np.arccos(c)
    f = 0.5 * theta * theta if shape == "angle2" else 1.0 - c
    return f, theta


def tron_direction(u: FloatArray, u_star: FloatArray, shape: CostShape = "angle2",
                   mask: np.ndarray | None = None) -> FloatArray:
    """-(1/k) grad phi of phi(x) = sum_i d_i f(u_i.u_i*) (Tron & Daniilidis 2014), bearings only.

    Parameters
    ----------
    u, u_star
        Current and home unit bearings, shape (..., k, d), same order, a common frame.
    shape
        ``"angle2"``: f(c) = arccos(c)^2 / 2 (default); ``"linear"``: f(c) = 1 - c
        (then this is exactly :func:`alv_direction`).
    mask
        (..., k): the rows to use; None: all (as :func:`alv_direction`).

    Returns
    -------
    FloatArray
        -(1/k) grad phi in the units of a bearing (phi is in metres, x in metres), shape
        (..., d). Finite for all unit inputs; zeros for k = 0.
    """
    u = np.asarray(u, dtype=np.float64)
    u_star = np.asarray(u_star, dtype=np.float64)
    c = (u * u_star).sum(axis=-1)
    f, theta = tron_cost_terms(c, shape)
    tangent = u_star - np.clip(c, -1.0, 1.0)[..., None] * u  # P(u_i) u_i*, norm sin(theta_i)
    if shape == "linear":
        # f'(c) = -1: f'(c) P(u) u* = -P(u) u*.
        normal_part = -tangent
    else:
        # f'(c) = -theta / sin(theta), so f'(c) P(u) u* = -theta t, t = P(u) u* / sin(theta).
        sin = np.sqrt((tangent * tangent).sum(axis=-1))
        scale = np.where(sin > 1e-12, theta / np.where(sin > 1e-12, sin, 1.0), 0.0)
        normal_part = -scale[..., None] * tangent
    terms = f[..., None] * u + normal_part
    if mask is None:
        k = np.full(u.shape[:-2], u.shape[-2])
    else:
        terms = np.where(mask[..., None], terms, 0.0)
        k = mask.sum(axis=-1)
    out: FloatArray = terms.sum(axis=-2) / np.maximum(k, 1)[..., None]
    return out


def tron_cost(position_m: FloatArray, landmarks_m: FloatArray, u_star: FloatArray,
              shape: CostShape = "angle2") -> float:
    """phi(x) = sum_i d_i f(c_i), metres (needs positions: for tests and plots only)."""
    diff = np.asarray(landmarks_m, dtype=np.float64) - np.asarray(position_m, dtype=np.float64)
    d = np.sqrt(np.einsum("ij,ij->i", diff, diff))
    u = diff / d[:, None]
    f, _ = tron_cost_terms(np.einsum("ij,ij->i", u, u_star), shape)
    return float((d * f).sum())


Direction = Callable[[FloatArray, FloatArray], FloatArray]


class PeerLaw:
    """A peer's homing direction under the field law's control, limits and arrival test.

    Parameters
    ----------
    params
        The mission's homing constants (gains, limits, home bearings, arrival).
    direction
        (u, u_star) -> g, the peer's homing direction on the tracked subset.
    """

    def __init__(self, params: HomingParams, direction: Direction) -> None:
        self.params = params
        self._direction = direction
        self._base = HomingLaw(params)

    def step(self, tracked: TrackedBearings, velocity_m_s: FloatArray, *,
             gain_scale: float = 1.0) -> HomingStep:
        """The mission law's step with its acceleration replaced by the peer's (module docstring);
        ``gain_scale`` a gain schedule's s (:mod:`companion.core.gain_schedule`)."""
        base = self._base.step(tracked, velocity_m_s, gain_scale=gain_scale)
        if base.accel_ned_m_s2 is None:
            return base
        rows, home_rows = self._base.usable(tracked)
        g = self._direction(tracked.bearings_ned[rows], self.params.home_bearings[home_rows])
        accel = double_integrator_accel(g, velocity_m_s, scaled_gains(self.params.gains,
                                                                      gain_scale))
        return replace(base, accel_ned_m_s2=accel)


def _alv_batch(u: FloatArray, u_star: FloatArray, mask: np.ndarray) -> FloatArray:
    return alv_direction(u, u_star, mask)


def _tron_batch(u: FloatArray, u_star: FloatArray, mask: np.ndarray) -> FloatArray:
    return tron_direction(u, u_star, "angle2", mask)


_DIRECTIONS: dict[str, tuple[Direction, Callable[[FloatArray, FloatArray, np.ndarray], FloatArray]]] = {
    "alv": (alv_direction, _alv_batch),
    "tron": (tron_direction, _tron_batch),
}


@dataclass(frozen=True)
class PeerFactory:
    """Factory of a peer law by name (a frozen dataclass, so specs carrying it pickle).

    Calling it builds the scalar :class:`PeerLaw`; :meth:`batch_law` tells the batched
    engine the same thing: the mission's field constants, with the peer's direction.
    """

    name: str

    def __call__(self, params: HomingParams) -> Law:
        return PeerLaw(params, _DIRECTIONS[self.name][0])

    def batch_law(self, params: HomingParams) -> BatchLaw:
        return BatchLaw(params, direction=_DIRECTIONS[self.name][1], name=self.name)


alv_law = PeerFactory("alv")
"""Factory of the ALV peer."""

tron_law = PeerFactory("tron")
"""Factory of the Tron-Daniilidis peer."""


PEERS: dict[str, LawFactory] = {"alv": alv_law, "tron": tron_law}
"""Peer laws by name: ``alv`` (Lambrinos et al. 1998), ``tron`` (Tron & Daniilidis 2014)."""

CONTROLLERS: tuple[str, ...] = (*FIELD_PRESETS, *PEERS)
"""Every controller name :func:`law_factory` resolves."""


def law_factory(name: str) -> LawFactory:
    """The factory for a controller name: a :data:`~sim.lockstep.engine.FIELD_PRESETS` name or a peer.

    Raises
    ------
    KeyError
        Unknown name (the message lists the known ones).
    """
    if name in FIELD_PRESETS:
        return field_law(name)
    peer = PEERS.get(name)
    if peer is None:
        raise KeyError(f"unknown controller {name!r}; known: {', '.join(CONTROLLERS)}")
    return peer


def applies_to(name: str, vehicle_model: str) -> bool:
    """Whether controller ``name`` can fly ``vehicle_model`` (peers: multicopter only)."""
    return name in FIELD_PRESETS or vehicle_model != "unicycle"

