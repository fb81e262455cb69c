"""The vehicle models of :mod:`sim.lockstep.vehicle` over a leading episode axis.

The same equations as the scalar reference, written on arrays of shape (N, d)
with one parameter per episode (N,), for the batched lockstep engine
(:mod:`sim.lockstep.batched`); ``tests/unit/sim/lockstep/test_batched.py``
checks the two engines fly the same episodes. Norms are products summed over
the last axis; per-episode constants that need a transcendental function (the
lag's ``1 - exp(-dt / tau)``, the gust's decay) are computed with :mod:`math`
once per episode, as the scalar model computes them.

The terms issue 10 added to the scalar model are one array operation each here:
the achieved acceleration's scale and offset (:func:`step_batch`), the velocity
estimate's bias walk (:func:`walk_step_batch`); the estimate itself (truth + bias +
walk, plus white noise in a report) is formed by the engine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from companion.core.batchops import norm_last
from companion.core.types import FloatArray
from sim.lockstep.vehicle import (
    POSITION_LOOP_GAIN_PER_S,
    VELOCITY_LOOP_GAIN_PER_S,
    VehicleParams,
    VelocityEstimate,
)


@dataclass(frozen=True)
class BatchVehicle:
    """Per-episode vehicle constants, shape (N,) (vectors (N, d)).

    Attributes
    ----------
    alpha
        The lag's step factor 1 - exp(-dt / tau) per physics step; NaN where tau = 0
        (no lag: the achieved acceleration is the clamped command).
    max_accel_m_s2, drag_per_s, wind_m_s, gust_m_s, velocity_noise_m_s
        As :class:`sim.lockstep.vehicle.VehicleParams` and the world's ``vehicle``.
    gust_decay, gust_scale
        The Ornstein-Uhlenbeck gust's a = exp(-dt / tau) and sigma sqrt(1 - a^2).
    accel_scale, accel_offset_m_s2, has_offset
        The achieved acceleration's scale and offset (issue 10; the offset only where
        the scalar model has one).
    bias_m_s, walk_m_s, walk_decay, walk_scale
        The velocity estimate's constant bias, its walk's sigma, a = exp(-dt / tau) and
        sigma sqrt(1 - a^2) (:class:`sim.lockstep.vehicle.VelocityEstimate`).
    ground
        3-D worlds: the ground at z = 0.
    """

    alpha: FloatArray
    max_accel_m_s2: FloatArray
    drag_per_s: FloatArray
    wind_m_s: FloatArray
    gust_m_s: FloatArray
    gust_decay: FloatArray
    gust_scale: FloatArray
    velocity_noise_m_s: FloatArray
    accel_scale: FloatArray
    accel_offset_m_s2: FloatArray
    has_offset: np.ndarray
    bias_m_s: FloatArray
    walk_m_s: FloatArray
    walk_decay: FloatArray
    walk_scale: FloatArray
    ground: bool

    @classmethod
    def build(cls, params: list[VehicleParams], estimates: list[VelocityEstimate],
              wind_m_s: list[FloatArray], gust_m_s: list[float], dt_s: float,
              gust_tau_s: float = 2.0) -> BatchVehicle:
        """Constants for N episodes, each step factor as the scalar model computes it."""
        d = len(wind_m_s[0])
        a = math.exp(-dt_s / gust_tau_s)
        walk_a = [math.exp(-dt_s / e.params.tau_s) for e in estimates]
        return cls(
            alpha=np.array([1.0 - math.exp(-dt_s / p.accel_tau_s) if p.accel_tau_s > 0.0
                            else math.nan for p in params]),
            max_accel_m_s2=np.array([p.max_accel_m_s2 for p in params]),
            drag_per_s=np.array([p.drag_per_s for p in params]),
            wind_m_s=np.array(wind_m_s, dtype=np.float64).reshape(len(params), d),
            gust_m_s=np.array(gust_m_s, dtype=np.float64),
            gust_decay=np.full(len(params), a),
            gust_scale=np.array([s * math.sqrt(1.0 - a * a) for s in gust_m_s]),
            velocity_noise_m_s=np.array([e.noise_m_s for e in estimates]),
            accel_scale=np.array([p.accel_scale for p in params]),
            accel_offset_m_s2=np.array([p.accel_offset_m_s2 if p.accel_offset_m_s2 is not None
                                        else np.zeros(d) for p in params]).reshape(-1, d),
            has_offset=np.array([p.accel_offset_m_s2 is not None for p in params]),
            bias_m_s=np.array([e.params.constant_m_s for e in estimates]).reshape(-1, d),
            walk_m_s=np.array([e.params.walk_m_s for e in estimates]),
            walk_decay=np.array(walk_a),
            walk_scale=np.array([e.params.walk_m_s * math.sqrt(1.0 - w * w)
                                 for e, w in zip(estimates, walk_a, strict=True)]),
            ground=params[0].ground,
        )

    def take(self, rows: np.ndarray) -> BatchVehicle:
        """The constants of the episodes ``rows``."""
        return BatchVehicle(**{f.name: (getattr(self, f.name) if f.name == "ground"
                                        else getattr(self, f.name)[rows]) for f in fields(self)})


def clamp_norm_batch(x: FloatArray, limit: FloatArray) -> FloatArray:
    """Each row of ``x`` (N, d) scaled down to norm ``limit`` (N,) if longer."""
    n = norm_last(x)
    over = (n > limit) & (limit > 0.0)
    if not over.any():
        return x
    out: FloatArray = np.where(over[:, None], x * (limit / np.where(over, n, 1.0))[:, None], x)
    return out


def step_batch(
    position_m: FloatArray,
    velocity_m_s: FloatArray,
    accel_m_s2: FloatArray,
    accel_cmd_m_s2: FloatArray,
    dt_s: float,
    vehicle: BatchVehicle,
    air_m_s: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`sim.lockstep.vehicle.step` for N episodes: (position, velocity, achieved accel).

    ``air_m_s`` (N, d): the wind plus the gust, as the scalar caller passes ``wind + gust``.
    """
    cmd = vehicle.accel_scale[:, None] * accel_cmd_m_s2
    if vehicle.has_offset.any():
        cmd = np.where(vehicle.has_offset[:, None], cmd + vehicle.accel_offset_m_s2, cmd)
    cmd = clamp_norm_batch(cmd, vehicle.max_accel_m_s2)
    lag = np.isfinite(vehicle.alpha)
    accel = np.where(lag[:, None], accel_m_s2 + (cmd - accel_m_s2) * vehicle.alpha[:, None], cmd)
    total = accel - vehicle.drag_per_s[:, None] * (velocity_m_s - air_m_s)
    vel = velocity_m_s + total * dt_s
    pos = position_m + 0.5 * (velocity_m_s + vel) * dt_s
    if vehicle.ground and pos.shape[1] == 3:
        down = pos[:, 2] >= 0.0
        if down.any():
            pos = pos.copy()
            vel = vel.copy()
            pos[down, 2] = 0.0
            vel[down, 2] = np.minimum(vel[down, 2], 0.0)
            rest = down & (vel[:, 2] == 0.0) & (accel[:, 2] >= -1e-9)
            vel[rest, :2] = 0.0  # resting on the ground: no sliding
    return pos, vel, accel


def velocity_hold_accel_batch(velocity_m_s: FloatArray, max_accel_m_s2: FloatArray,
                              gain_per_s: float = VELOCITY_LOOP_GAIN_PER_S) -> FloatArray:
    """:func:`sim.lockstep.vehicle.velocity_hold_accel` for N episodes: -gain v, clamped."""
    return clamp_norm_batch(-gain_per_s * velocity_m_s, max_accel_m_s2)


def position_hold_accel_batch(point_m: FloatArray, position_m: FloatArray,
                              velocity_est_m_s: FloatArray, max_accel_m_s2: FloatArray) -> FloatArray:
    """:func:`sim.lockstep.vehicle.position_hold_accel` for N episodes."""
    desired = POSITION_LOOP_GAIN_PER_S * (point_m - position_m)
    return clamp_norm_batch(VELOCITY_LOOP_GAIN_PER_S * (desired - velocity_est_m_s),
                            max_accel_m_s2)


def gust_step_batch(gust_m_s: FloatArray, vehicle: BatchVehicle, draw: FloatArray) -> FloatArray:
    """:func:`sim.lockstep.vehicle.gust_step` for N episodes, with the standard-normal draws
    (N, d) of this substep (rows of episodes without gust are 0)."""
    out: FloatArray = np.where(
        (vehicle.gust_m_s > 0.0)[:, None],
        vehicle.gust_decay[:, None] * gust_m_s + vehicle.gust_scale[:, None] * draw, 0.0)
    return out


def walk_step_batch(walk_m_s: FloatArray, vehicle: BatchVehicle, draw: FloatArray) -> FloatArray:
    """:meth:`sim.lockstep.vehicle.VelocityEstimate.step` for N episodes (the bias walk), with
    this substep's standard-normal draws (N, d) (0 where there is no walk)."""
    out: FloatArray = np.where(
        (vehicle.walk_m_s > 0.0)[:, None],
        vehicle.walk_decay[:, None] * walk_m_s + vehicle.walk_scale[:, None] * draw, walk_m_s)
    return out


def step_unicycle_batch(position_m: FloatArray, heading_rad: FloatArray, speed_m_s: FloatArray,
                        turn_rate_rad_s: FloatArray, dt_s: float
                        ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`sim.lockstep.vehicle.step_unicycle` for N episodes: (position, velocity, heading)."""
    theta1 = heading_rad + turn_rate_rad_s * dt_s
    mid = 0.5 * (heading_rad + theta1)
    heading = np.stack([np.cos(mid), np.sin(mid)], axis=-1)
    vel = speed_m_s[:, None] * np.stack([np.cos(theta1), np.sin(theta1)], axis=-1)
    pos = position_m + (speed_m_s * dt_s)[:, None] * heading
    return pos, vel, theta1
