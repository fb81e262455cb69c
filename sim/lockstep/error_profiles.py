"""Named autopilot error profiles: the estimation and actuation errors of one autopilot, as
the lockstep vehicle models them, to put on any world (``homing bench``'s ``error_profile``).

A world file sets its vehicle's errors key by key (``vehicle`` in docs/configuration.md); the
shipped worlds carry ArduCopter-like values (:class:`sim.lockstep.world.VehicleConfig`'s
defaults). A profile is the same keys under a name, so a bench can fly its worlds' geometry
with another autopilot's errors without a copy of every world file.
:func:`with_error_profile` replaces exactly the keys of :data:`PROFILE_KEYS`; the world's
geometry, camera, wind, gust, acceleration limit and lag are its own.

Profiles (the measurements behind them: docs/sitl.md, ``bench/sitl_flight.py``):

- ``ardupilot``: the world file's defaults, like ArduCopter SITL hovering still: the velocity
  estimate's bias (measured 0.022 m/s; modelled 0.03, seeded direction) with a slow walk
  (0.01 m/s, 60 s), white noise 0.02 m/s, achieved acceleration 1.05 x the command (SITL: 1.05
  for 1.0) plus 0.05 m/s^2 (seeded direction), drag 0.05 / s.
- ``px4``: PX4 SITL with its SIH quad (PX4 main of 2026-03), the error model of the lockstep
  twin ``configs/worlds/px4_sih.yaml``: hovering still, the reported velocity minus the truth
  had a mean of 0.06-0.13 m/s and a spread of 0.13 (N), 0.32-0.37 (E) and 0.15-0.18 (D) m/s,
  correlated over seconds (an EKF's error, not white noise): a bias of 0.08 m/s (seeded
  direction) walking 0.2 m/s (1 sigma) with a 2 s time constant, plus 0.05 m/s white noise;
  acceleration-only setpoints were not compensated for drag (0.6 m/s^2 for 3 s gave
  0.37-0.55 m/s: linear drag about 1 / s) and let the height sink (vz 0.4 m/s down: a
  0.3 m/s^2 downward offset; on a planar world the offset's first two components, zero, are
  what is flown). With velocity setpoints (PX4's default in a mission, ``mavlink.setpoint:
  velocity``) the autopilot's velocity loop flies the reference on this estimate, so the
  vehicle moves at the reference minus the estimate's error.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import msgspec

from sim.lockstep.world import World

PROFILE_KEYS: tuple[str, ...] = (
    "drag",
    "velocity_noise",
    "velocity_bias_m_s",
    "velocity_bias_walk_m_s",
    "velocity_bias_tau_s",
    "accel_scale",
    "accel_offset_m_s2",
)
"""The ``vehicle`` keys a profile sets (units as in the world file: 1/s, m/s, m/s, m/s, s,
a ratio, m/s^2; a vector key is a magnitude with a seeded direction or 3 numbers, NED)."""

ERROR_PROFILES: Mapping[str, Mapping[str, Any]] = {
    "ardupilot": {
        "drag": 0.05,
        "velocity_noise": 0.02,
        "velocity_bias_m_s": 0.03,
        "velocity_bias_walk_m_s": 0.01,
        "velocity_bias_tau_s": 60.0,
        "accel_scale": 1.05,
        "accel_offset_m_s2": 0.05,
    },
    "px4": {
        "drag": 1.0,
        "velocity_noise": 0.05,
        "velocity_bias_m_s": 0.08,
        "velocity_bias_walk_m_s": 0.2,
        "velocity_bias_tau_s": 2.0,
        "accel_scale": 1.0,
        "accel_offset_m_s2": [0.0, 0.0, 0.3],
    },
}
"""Profile name -> the value of every :data:`PROFILE_KEYS` key (module docstring)."""


def with_error_profile(world: World, name: str) -> World:
    """``world`` with its vehicle's error keys (:data:`PROFILE_KEYS`) replaced by profile
    ``name``'s; everything else as the world sets it.

    Raises
    ------
    KeyError
        ``name`` is not a profile of :data:`ERROR_PROFILES`.
    """
    if name not in ERROR_PROFILES:
        raise KeyError(f"unknown error profile {name!r} (known: {', '.join(ERROR_PROFILES)})")
    values = {key: (list(v) if isinstance(v, list) else v)
              for key, v in ERROR_PROFILES[name].items()}
    vehicle = msgspec.structs.replace(world.vehicle, **values)
    return dataclasses.replace(world, file=msgspec.structs.replace(world.file, vehicle=vehicle))
