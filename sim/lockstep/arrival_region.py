"""Where the bearing-only arrival test can pass, in metres, for one world (truth needed).

Bearings have no scale: the test of docs/configuration.md (angle(v, v*) below
``max_angle``, every |delta_ij| below ``max_delta``) bounds a region around home
whose size grows with the range to the landmarks. This module measures it on the
truth, noise-free and at rest, along many directions from home: along each
direction, the distance at which the test first fails (bisection on the field's
own terms). The smallest over the directions is how close a vehicle must come
to be sure of a declaration (``inner_m``); the largest is the farthest a
declaration can be (``outer_m``), which must stay inside the world's
``arrival_radius_m``. ``homing check WORLD`` prints both; a test holds every
shipped world to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.core.field import navigation_field
from companion.core.measurement import bearings_from
from companion.core.types import FloatArray
from sim.lockstep.world import World


@dataclass(frozen=True, slots=True)
class ArrivalRegion:
    """Distances from home, m: the test passes in every direction within ``inner_m`` and in
    none beyond ``outer_m`` (noise-free, at rest); ``worst_direction`` is where ``outer_m`` is."""

    inner_m: float
    outer_m: float
    worst_direction: FloatArray


def _passes(world: World, position_m: FloatArray) -> bool:
    m = world.mission
    u = bearings_from(position_m, world.landmarks_m)
    fv = navigation_field(u, m.home_bearings, m.eps)
    return (fv.angle_to_home_rad < math.radians(m.arrival.max_angle_deg)
            and fv.delta_abs_max < m.arrival.max_delta)


def directions(n: int, dim: int) -> FloatArray:
    """``n`` unit directions spread evenly: a Fibonacci sphere (3-D) or a circle (2-D)."""
    k = np.arange(n) + 0.5
    if dim == 2:
        a = 2.0 * math.pi * k / n
        return np.stack([np.cos(a), np.sin(a)], axis=1)
    z = 1.0 - 2.0 * k / n
    r = np.sqrt(1.0 - z * z)
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def arrival_region(world: World, n_directions: int = 400, max_m: float = 5.0,
                   tol_m: float = 1e-3) -> ArrivalRegion:
    """Measure the arrival test's region around the world's home (module docstring).

    Along each direction the first failure is found by bisection after a coarse march
    (steps of 2 cm), so a region that is not star-shaped is measured to its first edge.
    """
    home = world.home_m
    edges = []
    dirs = directions(n_directions, world.dim)
    for d in dirs:
        t = 0.0
        step = 0.02
        while t < max_m and _passes(world, home + (t + step) * d):
            t += step
        lo, hi = t, min(t + step, max_m)
        while hi - lo > tol_m:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _passes(world, home + mid * d) else (lo, mid)
        edges.append(lo)
    e = np.asarray(edges)
    return ArrivalRegion(inner_m=float(e.min()), outer_m=float(e.max()),
                         worst_direction=dirs[int(e.argmax())])
