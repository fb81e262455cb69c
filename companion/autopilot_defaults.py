"""Mission defaults that depend on ``mavlink.autopilot``, and where each value in force came from.

A mission that names its autopilot and nothing else flies what measures best on that autopilot.
:data:`AUTOPILOT_DEFAULTS` lists, per autopilot, the keys whose default differs from the general
one (the :class:`companion.config.MissionFile` field defaults); :func:`apply_autopilot_defaults`
fills them into the raw mapping *before* it is decoded, so that a value the file sets always
wins, and records the origin of every value (``homing check`` prints them).

PX4 (measured against PX4 SITL, SIH quad, and its lockstep twin configs/worlds/px4_sih.yaml;
these were configs/missions/px4.yaml's keys until issue 21):

- ``mavlink.setpoint: velocity``: with acceleration-only setpoints PX4 does not compensate drag
  or thrust errors and the law damps on an EKF velocity whose error spread was 0.13-0.37 m/s;
  the vehicle wandered 1-2 m and never declared. With velocity setpoints (the law integrated
  into a velocity reference, the acceleration as feed-forward) PX4's own velocity loop does that
  work. A mission with the general defaults and ``autopilot: px4`` declared after 82 s in one
  SITL run and never in 150 s in another.
- ``field.tangential_gain: 6``, ``control.accel_gain: 6`` (twice the general 3): with velocity
  setpoints the vehicle's wander about home is about b / a (b the estimate's error, a = K /
  damping the position loop's bandwidth near home); at twice the stiffness the lockstep declared
  80 of 80 noisy starts (29 of 40 at the general gains), T50 14.5 s (was 38.9 s).
- The FOV safety filter: the faster approach broke the cone on the narrow-FOV planar worlds
  (11 of 20 starts) without it, 1 of 20 with it. px4.yaml set ``safety.enabled: true``; the
  general default ``auto`` turns it on wherever the margin leaves room at home (on every
  shipped world) and, unlike ``true``, does not refuse a mission whose home leaves none, so it
  is not in the table.
- ``arrival.max_angle_deg: 0.5``: bearings have no scale, so the angle threshold is a lateral
  distance proportional to the range; 1 deg let the companion declare 0.34 m from home at
  20 m up (the shipped default mission sets 0.5 too).
- ``mavlink.url: udpin:127.0.0.1:14540``: PX4's onboard (API) link.

ArduPilot flies the general defaults.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

AUTOPILOT_DEFAULTS: Mapping[str, Mapping[str, Mapping[str, Any]]] = {
    "ardupilot": {},
    "px4": {
        "field": {"tangential_gain": 6.0},
        "control": {"accel_gain": 6.0},
        "arrival": {"max_angle_deg": 0.5},
        "mavlink": {"url": "udpin:127.0.0.1:14540", "setpoint": "velocity"},
    },
}
"""Per autopilot: section -> key -> the default in force for that autopilot (module docstring)."""

FROM_FILE = "file"
FROM_DEFAULT = "default"


def from_autopilot(autopilot: str) -> str:
    """The origin label of a value taken from ``autopilot``'s defaults."""
    return f"{autopilot} defaults"


def apply_autopilot_defaults(raw: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, str]]:
    """``raw`` with its autopilot's defaults filled in where the file leaves a key out.

    Returns the new mapping (``raw`` is not changed) and the dotted keys that were filled in,
    each with its origin (:func:`from_autopilot`). A mapping whose ``mavlink.autopilot`` is
    missing takes the general default's (``ardupilot``: nothing to fill); one that is not a
    known autopilot, or a section that is not a mapping, is left as it is for the decoder to
    report.
    """
    out = dict(raw)
    mavlink = raw.get("mavlink")
    autopilot = mavlink.get("autopilot", "ardupilot") if isinstance(mavlink, Mapping) else None
    table = AUTOPILOT_DEFAULTS.get(autopilot) if isinstance(autopilot, str) else None
    filled: dict[str, str] = {}
    if not table:
        return out, filled
    assert isinstance(autopilot, str)
    for section, keys in table.items():
        given = raw.get(section, {})
        if given is None:
            given = {}
        if not isinstance(given, Mapping):
            continue
        merged = dict(given)
        for key, value in keys.items():
            if key not in given:
                merged[key] = value
                filled[f"{section}.{key}"] = from_autopilot(autopilot)
        out[section] = merged
    return out, filled


def value_origins(raw: Mapping[str, Any], decoded: Mapping[str, Any],
                  filled: Mapping[str, str]) -> dict[str, str]:
    """Every value in force (dotted key, in the decoded mission's order) -> where it came from:
    :data:`FROM_FILE` (the file, or an override), an autopilot's defaults (``filled``), or
    :data:`FROM_DEFAULT` (the general default). ``decoded`` is the decoded mission as builtins
    (``msgspec.to_builtins``); a section's keys are its leaves, ``home.bearings`` one value."""
    origins: dict[str, str] = {}
    for name, value in decoded.items():
        section = raw.get(name)
        if isinstance(value, dict) and name != "home":
            given = section if isinstance(section, Mapping) else {}
            for key in value:
                dotted = f"{name}.{key}"
                origins[dotted] = (FROM_FILE if key in given
                                   else filled.get(dotted, FROM_DEFAULT))
        elif name == "home":
            origins["home.bearings"] = FROM_FILE
        else:
            origins[name] = FROM_FILE if name in raw else FROM_DEFAULT
    return origins
