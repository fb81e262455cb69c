"""Pure vehicle dynamics: ``step(state, accel_cmd, dt_s, params, wind) -> state``.

Multicopter under an acceleration-setpoint autopilot, NED:

- achieved acceleration a follows the clamped command with a first-order lag
  tau: a <- a + (clamp(cmd, max_accel) - a) (1 - exp(-dt / tau));
- x'' = a - drag (x' - wind), drag a linear coefficient (1/s);
- ground at z = 0 (NED z is down): the vehicle cannot go below it; touching
  it kills the downward velocity (and, on the ground, the horizontal too).

- the autopilot achieves ``accel_scale`` times the command plus a constant
  ``accel_offset`` (a tilt / thrust-estimate error), before the clamp and lag.

The same function runs in lockstep (simulated time) and inside the mock
autopilot (real time), so both loops fly the same vehicle. The velocity the
autopilot *estimates* (and reports in LOCAL_POSITION_NED, and flies its own
velocity loops on) is the truth plus a bias and noise: :class:`VelocityEstimate`
(a constant bias, a slow random walk with a time constant, white noise), as
measured on ArduCopter and PX4 SITL (docs/interfaces.md). The planar unicycle
of eq. (unicycle) is :func:`step_unicycle`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.core.types import FloatArray


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """Vehicle constants (world file ``vehicle``)."""

    accel_tau_s: float = 0.15
    max_accel_m_s2: float = 5.0
    drag_per_s: float = 0.05
    velocity_noise_m_s: float = 0.02
    ground: bool = True
    accel_scale: float = 1.0
    accel_offset_m_s2: FloatArray | None = None


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Truth: position (m), velocity (m/s), achieved acceleration (m/s^2), NED; heading (rad)."""

    position_m: FloatArray
    velocity_m_s: FloatArray
    accel_m_s2: FloatArray
    heading_rad: float = 0.0

    @staticmethod
    def at_rest(position_m: FloatArray, velocity_m_s: FloatArray | None = None) -> VehicleState:
        p = np.asarray(position_m, dtype=np.float64).copy()
        v = np.zeros_like(p) if velocity_m_s is None else np.asarray(velocity_m_s, float).copy()
        return VehicleState(position_m=p, velocity_m_s=v, accel_m_s2=np.zeros_like(p))


def clamp_norm(x: FloatArray, limit: float) -> FloatArray:
    """``x`` scaled down to norm ``limit`` if longer."""
    n = math.sqrt(float(x @ x))
    return x * (limit / n) if n > limit > 0.0 else x


def step(
    state: VehicleState,
    accel_cmd_m_s2: FloatArray,
    dt_s: float,
    params: VehicleParams,
    wind_m_s: FloatArray | None = None,
) -> VehicleState:
    """Advance the multicopter by ``dt_s`` under a commanded acceleration (NED).

    Parameters
    ----------
    state
        Current truth.
    accel_cmd_m_s2
        Acceleration setpoint the autopilot is tracking, NED m/s^2.
    dt_s
        Time step, s (> 0).
    params
        Lag, clamp, drag.
    wind_m_s
        Air velocity (steady wind plus any gust the caller sampled), NED m/s.
    """
    cmd = np.asarray(accel_cmd_m_s2, dtype=np.float64)
    if params.accel_scale != 1.0:
        cmd = params.accel_scale * cmd
    if params.accel_offset_m_s2 is not None:
        cmd = cmd + params.accel_offset_m_s2
    cmd = clamp_norm(cmd, params.max_accel_m_s2)
    if params.accel_tau_s > 0.0:
        alpha = 1.0 - math.exp(-dt_s / params.accel_tau_s)
        accel = state.accel_m_s2 + (cmd - state.accel_m_s2) * alpha
    else:
        accel = cmd
    air = state.velocity_m_s if wind_m_s is None else state.velocity_m_s - wind_m_s
    total = accel - params.drag_per_s * air
    vel = state.velocity_m_s + total * dt_s
    pos = state.position_m + 0.5 * (state.velocity_m_s + vel) * dt_s
    if params.ground and pos.shape[0] == 3 and pos[2] >= 0.0:
        pos = pos.copy()
        vel = vel.copy()
        pos[2] = 0.0
        vel[2] = min(vel[2], 0.0)
        if vel[2] == 0.0 and accel[2] >= -1e-9:
            vel[:2] = 0.0  # resting on the ground: no sliding
    return VehicleState(position_m=pos, velocity_m_s=vel, accel_m_s2=accel,
                        heading_rad=state.heading_rad)


def reported_velocity(
    state: VehicleState, params: VehicleParams, rng: np.random.Generator
) -> FloatArray:
    """Truth plus white noise of ``velocity_noise_m_s`` (no bias: see :class:`VelocityEstimate`)."""
    if params.velocity_noise_m_s <= 0.0:
        return state.velocity_m_s.copy()
    return state.velocity_m_s + rng.normal(0.0, params.velocity_noise_m_s, state.velocity_m_s.shape)


@dataclass(frozen=True, slots=True)
class VelocityBiasParams:
    """The velocity estimate's bias: ``constant_m_s`` plus an Ornstein-Uhlenbeck walk of
    stationary 1-sigma ``walk_m_s`` per axis and correlation time ``tau_s``.

    Measured hovering still (docs/interfaces.md): ArduCopter SITL 0.022 m/s with the
    position drifting 1 mm in 30 s; PX4 SITL (SIH) a 20 s mean of up to 0.16 m/s, 5 s
    means swinging up to 0.5 m/s.
    """

    constant_m_s: FloatArray
    walk_m_s: float = 0.0
    tau_s: float = 60.0


class VelocityEstimate:
    """The autopilot's velocity estimate: truth + bias(t) + white noise.

    One instance per vehicle, advanced with :meth:`step` on simulated time; the bias is
    what both the reported LOCAL_POSITION_NED velocity and the autopilot's own velocity
    loops see (a real EKF feeds its controllers the same estimate it reports).

    Parameters
    ----------
    bias
        Constant part and random walk.
    noise_m_s
        White noise per axis, 1 sigma, added to each report.
    rng
        Noise source (seeded by the caller).
    """

    def __init__(self, bias: VelocityBiasParams, noise_m_s: float,
                 rng: np.random.Generator) -> None:
        self.params = bias
        self.noise_m_s = noise_m_s
        self._rng = rng
        self.walk_m_s = np.zeros_like(bias.constant_m_s)

    @property
    def bias_m_s(self) -> FloatArray:
        """The bias now (constant + walk), NED m/s."""
        out: FloatArray = self.params.constant_m_s + self.walk_m_s
        return out

    def step(self, dt_s: float) -> None:
        """Advance the random walk by ``dt_s``."""
        p = self.params
        if p.walk_m_s > 0.0:
            self.walk_m_s = gust_step(self.walk_m_s, p.walk_m_s, dt_s, self._rng, p.tau_s)

    def estimate(self, velocity_m_s: FloatArray) -> FloatArray:
        """The estimate of ``velocity_m_s`` now: truth + bias (no noise: the controllers'
        view; the noise is per report, :meth:`report`)."""
        out: FloatArray = np.asarray(velocity_m_s, dtype=np.float64) + self.bias_m_s
        return out

    def report(self, velocity_m_s: FloatArray) -> FloatArray:
        """One LOCAL_POSITION_NED velocity: truth + bias + white noise."""
        est = self.estimate(velocity_m_s)
        if self.noise_m_s > 0.0:
            est = est + self._rng.normal(0.0, self.noise_m_s, est.shape)
        return est


def seeded_vector(value: float | list[float], dim: int, rng: np.random.Generator) -> FloatArray:
    """A world-file vector option: a list of numbers as given (first ``dim``), or a magnitude
    with a direction drawn uniformly on the sphere (circle in 2-D) from ``rng``."""
    if isinstance(value, list):
        return np.asarray(value[:dim], dtype=np.float64)
    if value == 0.0:
        return np.zeros(dim)
    d = rng.normal(size=dim)
    out: FloatArray = float(value) * d / float(np.linalg.norm(d))
    return out


def step_unicycle(
    state: VehicleState, speed_m_s: float, turn_rate_rad_s: float, dt_s: float
) -> VehicleState:
    """Planar unicycle, eq. (unicycle) dynamics: x' = v (cos theta, sin theta), theta' = omega."""
    theta0 = state.heading_rad
    theta1 = theta0 + turn_rate_rad_s * dt_s
    mid = 0.5 * (theta0 + theta1)
    heading = np.array([math.cos(mid), math.sin(mid)])
    vel = speed_m_s * np.array([math.cos(theta1), math.sin(theta1)])
    pos = state.position_m + speed_m_s * dt_s * heading
    return VehicleState(position_m=pos, velocity_m_s=vel, accel_m_s2=np.zeros(2),
                        heading_rad=theta1)


VELOCITY_LOOP_GAIN_PER_S = 2.0
"""The autopilot's velocity loop, reduced to its proportional term (ArduCopter PSC_VELXY_P 2);
the mock autopilot's guidance and the lockstep's setpoint models share it."""


def velocity_loop_accel(velocity_ref_m_s: FloatArray, accel_ff_m_s2: FloatArray,
                        velocity_est_m_s: FloatArray) -> FloatArray:
    """The acceleration an autopilot commands for a velocity setpoint with feed-forward,
    flying on its velocity estimate: gain (v_ref - v_est) + a_ff (m/s^2, NED)."""
    out: FloatArray = VELOCITY_LOOP_GAIN_PER_S * (
        np.asarray(velocity_ref_m_s) - velocity_est_m_s) + accel_ff_m_s2
    return out


POSITION_LOOP_GAIN_PER_S = 1.0
"""The autopilot's position loop (ArduCopter PSC_POSXY_P 1), shared with the mock's guidance."""

def position_hold_accel(point_m: FloatArray, position_m: FloatArray,
                        velocity_est_m_s: FloatArray, max_accel_m_s2: float) -> FloatArray:
    """The acceleration of an autopilot holding ``point_m`` (its Hold / LOITER after the
    companion's hand-over): position loop on the position (GPS-corrected, so the truth here),
    velocity loop on its velocity estimate, clamped."""
    desired = POSITION_LOOP_GAIN_PER_S * (np.asarray(point_m) - position_m)
    return clamp_norm(VELOCITY_LOOP_GAIN_PER_S * (desired - velocity_est_m_s), max_accel_m_s2)


def velocity_hold_accel(
    velocity_m_s: FloatArray, max_accel_m_s2: float, gain_per_s: float = VELOCITY_LOOP_GAIN_PER_S
) -> FloatArray:
    """The acceleration an autopilot's velocity loop applies for a zero-velocity setpoint.

    A P loop on velocity (ArduCopter's PSC velocity controller, reduced to its
    proportional term), clamped: a = -gain v. Used for the companion's stop
    setpoint (mask 1479) in lockstep and for brake-to-hover in the mock.
    """
    return clamp_norm(-gain_per_s * np.asarray(velocity_m_s, dtype=np.float64), max_accel_m_s2)


def gust_step(
    gust_m_s: FloatArray, sigma_m_s: float, dt_s: float, rng: np.random.Generator,
    tau_s: float = 2.0,
) -> FloatArray:
    """Ornstein-Uhlenbeck gust: correlation time ``tau_s``, stationary 1-sigma ``sigma_m_s``."""
    if sigma_m_s <= 0.0:
        return np.zeros_like(gust_m_s)
    a = math.exp(-dt_s / tau_s)
    return a * gust_m_s + sigma_m_s * math.sqrt(1.0 - a * a) * rng.normal(size=gust_m_s.shape)
