"""Seeded random worlds and random starts, for tests and benchmarks.

A start is *admissible* for a world when it is 5-15 m from home (by
default), above the ground, and every landmark lies within
``fov_deg / 2 - margin_deg`` of the mean bearing there: the camera, aimed by
the gimbal rule, sees all of them with margin. (In 3-D a pairwise angle
below the FOV does not put three bearings inside one cone, so the test is on
the cone, not on pairs.)

A random world has 3-8 landmarks on or near the ground, home 8-20 m up,
and every landmark within ``fov_deg / 2 - 10 deg`` of the mean home bearing.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from companion.core.types import FloatArray
from sim.lockstep.world import DEFAULT_MISSION, World, build_world, cone_offset


def admissible(world: World, start_m: FloatArray, margin_deg: float) -> bool:
    """Every landmark within fov/2 - margin of the mean bearing at ``start_m``."""
    if world.dim == 3 and start_m[2] > -1.0:
        return False
    if np.any(np.linalg.norm(world.landmarks_m - start_m, axis=1) < 1.0):
        return False
    worst, _ = cone_offset(start_m, world.landmarks_m, world.landmark_ids)
    return worst <= math.radians(0.5 * world.camera.fov_deg - margin_deg)


def random_starts(
    world: World,
    n: int,
    seed: int,
    min_dist_m: float = 5.0,
    max_dist_m: float = 15.0,
    margin_deg: float = 5.0,
    max_tries: int = 200_000,
) -> list[FloatArray]:
    """``n`` admissible starts, uniform in direction and in distance from home.

    Raises
    ------
    RuntimeError
        Fewer than ``n`` admissible starts found in ``max_tries`` draws.
    """
    rng = np.random.default_rng(seed)
    out: list[FloatArray] = []
    for _ in range(max_tries):
        direction = rng.normal(size=world.dim)
        direction /= np.linalg.norm(direction)
        start = world.home_m + rng.uniform(min_dist_m, max_dist_m) * direction
        if admissible(world, start, margin_deg):
            out.append(start)
            if len(out) == n:
                return out
    raise RuntimeError(f"{world.source}: only {len(out)} of {n} admissible starts found")


def edge_starts(
    world: World,
    n: int,
    seed: int,
    min_dist_m: float,
    max_dist_m: float,
    edge_deg: tuple[float, float],
    max_tries: int = 400_000,
) -> list[FloatArray]:
    """``n`` starts near the camera cone's edge: drawn as :func:`random_starts` draws them
    (uniform in direction and distance from home, above the ground, 1 m from every
    landmark), kept when the worst landmark lies between ``edge_deg[0]`` and ``edge_deg[1]``
    degrees inside the edge of the cone the gimbal rule centres there (the harsh bench).

    Raises
    ------
    RuntimeError
        Fewer than ``n`` such starts found in ``max_tries`` draws.
    """
    lo, hi = edge_deg
    half = 0.5 * world.camera.fov_deg
    rng = np.random.default_rng(seed)
    out: list[FloatArray] = []
    for _ in range(max_tries):
        direction = rng.normal(size=world.dim)
        direction /= np.linalg.norm(direction)
        start = world.home_m + rng.uniform(min_dist_m, max_dist_m) * direction
        if not admissible(world, start, lo):
            continue
        worst, _ = cone_offset(start, world.landmarks_m, world.landmark_ids)
        if half - math.degrees(worst) <= hi:
            out.append(start)
            if len(out) == n:
                return out
    raise RuntimeError(f"{world.source}: only {len(out)} of {n} starts {lo:g}-{hi:g} deg inside "
                       "the cone's edge found")


def start_velocity(world: World, position_m: FloatArray, speed_m_s: float, direction: str,
                   rng: np.random.Generator) -> FloatArray:
    """A start velocity of ``speed_m_s``: along :func:`widening_direction` (``widening``, toward
    the FOV constraint's obstacle set) or uniform on the sphere (``random``, drawn from ``rng``)."""
    if direction == "widening":
        unit = widening_direction(world, position_m)
    elif direction == "random":
        unit = rng.normal(size=world.dim)
        unit /= np.linalg.norm(unit)
    else:
        raise ValueError(f"unknown start direction {direction!r} (widening or random)")
    out: FloatArray = speed_m_s * unit
    return out


def widening_direction(world: World, position_m: FloatArray, step_m: float = 1e-4) -> FloatArray:
    """The unit direction that widens the landmarks' cone fastest at ``position_m``: the
    gradient (central differences) of the worst landmark's angle from the mean bearing, so
    a velocity along it heads for the FOV constraint's obstacle set."""
    x = np.asarray(position_m, dtype=np.float64)
    grad = np.zeros(world.dim)
    for k in range(world.dim):
        e = np.zeros(world.dim)
        e[k] = step_m
        up, _ = cone_offset(x + e, world.landmarks_m, world.landmark_ids)
        down, _ = cone_offset(x - e, world.landmarks_m, world.landmark_ids)
        grad[k] = (up - down) / (2.0 * step_m)
    out: FloatArray = grad / np.linalg.norm(grad)
    return out


def random_world_raw(
    seed: int,
    k_range: tuple[int, int] = (3, 8),
    altitude_range_m: tuple[float, float] = (8.0, 20.0),
    fov_deg: float = 100.0,
    margin_deg: float = 10.0,
    noise_deg: float = 0.3,
    mission: Path = DEFAULT_MISSION,
) -> dict[str, Any]:
    """A random world as the mapping a world file would hold (see module docstring)."""
    rng = np.random.default_rng(seed)
    limit = math.radians(0.5 * fov_deg - margin_deg)
    for _ in range(10_000):
        k = int(rng.integers(k_range[0], k_range[1] + 1))
        alt = float(rng.uniform(*altitude_range_m))
        home = np.array([0.0, 0.0, -alt])
        radius = alt * math.tan(limit) * np.sqrt(rng.uniform(0.05, 1.0, k))
        angle = rng.uniform(0.0, 2.0 * math.pi, k)
        heights = -rng.uniform(0.0, 2.0, k)
        lms = np.column_stack([radius * np.cos(angle), radius * np.sin(angle), heights])
        ids = tuple(f"L{n}" for n in range(k))
        worst, _ = cone_offset(home, lms, ids)
        if worst > limit:
            continue
        cos = (lms - home) @ (lms - home).T
        norms = np.linalg.norm(lms - home, axis=1)
        cos /= np.outer(norms, norms)
        if np.min(np.arccos(np.clip(cos[np.triu_indices(k, 1)], -1, 1))) < math.radians(3.0):
            continue
        return {
            "landmarks": {lid: [round(float(c), 3) for c in p] for lid, p in zip(ids, lms, strict=True)},
            "home": [float(c) for c in home],
            "start": [float(c) for c in home + np.array([0.0, 0.0, -5.0])],
            "mission": str(mission),
            "camera": {"fov_deg": fov_deg, "noise_deg": noise_deg},
        }
    raise RuntimeError(f"no random world found for seed {seed}")


def random_world(seed: int, **kwargs: Any) -> World:
    """:func:`random_world_raw` validated into a World."""
    raw = random_world_raw(seed, **kwargs)
    return build_world(raw, f"<random world {seed}>", Path.cwd())
