"""Mission defaults that depend on ``mavlink.autopilot``, and where each value in force came from.

A mission that names its autopilot and nothing else flies what measures best on that autopilot.
:data:`AUTOPILOT_DEFAULTS` lists, per autopilot, the keys whose default differs from the general
one (the :class:`companion.config.MissionFile` field defaults); :func:`apply_autopilot_defaults`
fills them into the raw mapping *before* it is decoded, so that a value the file sets always
wins, and records the origin of every value (``homing check`` prints them).

PX4 (measured against PX4 SITL, SIH quad, and its lockstep twin configs/worlds/px4_sih.yaml;
these were configs/missions/px4.yaml's keys until issue 21):

- ``mavlink.setpoint: accel`` with ``control.velocity_source: bearings_inertial`` (since the
  sixth session of issue 21; velocity setpoints before). PX4's EKF velocity error walks
  0.1-0.4 m/s with a 2 s time constant, and any law that damps on it (acceleration setpoints
  damped on the report) or lets PX4 fly its velocity loop on it (velocity setpoints) moves the
  vehicle at that error near home: on the twin 3-16 of 80 declarations were at 0.2 m/s true or
  faster with velocity setpoints, 18-34 with acceleration setpoints damped on the report, 0 of
  160 with the damping on the true velocity (bench/accel_oracle.py). The inertial velocity
  (companion.core.inertial_velocity: the displacement from home from the bearings, the
  companion's own commanded acceleration as the input, PX4's lag and drag, a bias and the
  range scale as states) stands in for the truth: px4_sih 0 of 160 fast at 0 and 0.5 deg,
  100 % declared, median 9.0-13.8 s (19-28 s before); the PX4 flavour of the standard bench,
  mission row: fast 13 -> 4 and 30 -> 0 of 350 at 0 / 0.5 deg, declared 89 -> 100 %, T/floor
  3.07 -> 1.94; PX4 SITL 5 of 5 in each of 3 series with the final code, 8.5-12.5 s (14-37 s
  before). At the declaration the stop is a velocity setpoint of PX4's estimated error
  (companion.core.arrival_stop), so PX4 holds the vehicle still until it takes over: the
  final error after the hand-over 0.07-0.29 m (0.06-0.34 m with velocity setpoints; 0.12-1.18
  m with a zero-velocity stop). docs/results.md, "PX4 still near home" and the hand-over's
  section after it. The default yields (the reported velocity) where the file sets
  ``mavlink.setpoint: velocity`` or ``control.velocity_correction``
  (:data:`DEPENDENT_DEFAULTS`). Before: with acceleration-only setpoints damped on the report
  the SITL vehicle wandered 1-2 m and never declared; velocity setpoints (the law integrated
  into a velocity reference, the acceleration as feed-forward) let PX4's own velocity loop
  compensate drag and thrust, and declared within 60 s, but moved at the EKF's error.
- ``field.tangential_gain: 6`` (twice the general 3): the tangential pull near home as stiff
  as the normal one at PX4's gains (the lockstep declared 80 of 80 noisy starts with
  ``accel_gain`` 6, 29 of 40 at the general gains).
- ``field.guard: min`` (general: ``switch``, the general form of the field): below the guard
  margin the smaller of the pull and the guard's push, so the field has no spurious rest on the
  margin's boundary near home (companion.core.field). With the gain schedule learning on the
  inertial velocity the PX4 twin no longer rings through home, and with the switch it came to
  rest there instead, 0.04-0.10 m from home with |delta| = the margin, where no arrival is
  declared: the PX4 flavour of the standard bench declared 86.9 % at 0 deg (paper_fig3_3d 32 %,
  four_10m 82 %); with ``min`` 100 % at 0 and 0.5 deg, T/floor unchanged (docs/results.md,
  "The guard's boundary"). On the ArduPilot flavour ``min`` changed no figure that matters
  (100 % declared at 0 and 0.5 deg either way), so the general default stays the general form.
- ``control.accel_gain: 20``, ``control.damping: 4`` (general: 3 and 1.2; 6 and 1.2 until
  the second session of 2026-12-24): with velocity setpoints PX4 flies its velocity loop on
  its own estimate, so the vehicle moves at the reference minus the estimate's error (PX4 SITL
  hovering: 0.15-0.3 m/s per axis, correlated over 3-4 s), and only the companion's loop
  through the bearings takes that error out, below its bandwidth. Near home the loop is
  v_ref' = K (f + I / T_i) - c v_ref with f about -J x (J about 0.3 / m at 15 m from the
  landmarks): at K = 6, c = 1.2 its pole pair sat at about 1.3 rad/s, damped 0.45, and
  amplified the error there; the SITL vehicle kept moving 0.1-0.3 m/s 0.1-0.5 m about home
  and declared 0 of 3 times in 90 s. K = 20, c = 4 keep K / c = 5 m/s (the approach's speed
  per unit field and the low-frequency stiffness) with a loop about twice as fast and better
  damped: on the lockstep twin (configs/worlds/px4_sih.yaml, arrival test off) the true speed
  from 20 to 40 s fell by 25 % on each of 6 starts (RMS 0.15 against 0.20 m/s); on PX4 SITL 5
  of 5 declared, 0.05-0.15 m from home at 0.05-0.17 m/s true (docs/results.md). K = 40, c =
  4 (faster still) rang on SITL: the vehicle swung through home at 0.7 m/s and one of two
  flights declared at 0.34 m/s. The cost: J grows as the landmarks come closer, so close to
  them the same pair is a faster, less damped loop; on the planar paper_fig3_2d world (2-3 m)
  with PX4's errors no start arrives (the gains before: 90-100 %).
- ``control.gain_schedule: range`` (general: ``none``; ``schedule_range_m`` 15 and
  ``schedule_min_scale`` 0.1 as in general): the gains follow the range
  (companion.core.gain_schedule), accel_gain times clamp(r / 15 m, 0.1, 1) with r estimated
  from the bearings' parallax, so the pair above flies as it is with the landmarks 15 m or
  more away (px4_sih in lockstep, 40 + 40 starts: the same figures to the last digit printed)
  and shrinks closer in. On paper_fig3_2d with PX4's errors (bench/range_schedule.py, 20 starts): 100 %
  arrived at 0, 0.5 and 2 deg (0 % with the gains fixed), 0 / 0 / 5 % broke the cone (10 / 5
  / 100 %), T/floor 5.3-6.0 (8-9.5 with the 6 / 1.2 gains before the second session);
  docs/results.md "Gains that follow the range". On PX4 SITL (14.7 m) s stayed within 3 % of
  1; the SITL series there did not meet the 5-of-5 target, with the gains fixed neither.
- The FOV safety filter: the faster approach broke the cone on the narrow-FOV planar worlds
  (11 of 20 starts) without it, 1 of 20 with it. px4.yaml set ``safety.enabled: true``; the
  general default ``auto`` turns it on wherever the margin leaves room at home (on every
  shipped world) and, unlike ``true``, does not refuse a mission whose home leaves none, so it
  is not in the table.
- ``arrival.max_angle_deg: 0.5``: bearings have no scale, so the angle threshold is a lateral
  distance proportional to the range; 1 deg let the companion declare 0.34 m from home at
  20 m up (the shipped default mission sets 0.5 too).
- ``mavlink.url: udpin:127.0.0.1:14540``: PX4's onboard (API) link.
- ``arrival.every_tick: false`` (general: true): the every-tick speed clause does not read
  PX4's report (its estimate walks 0.2 m/s over 2 s: on the twin's unicycle world, which runs
  no inertial filter, 54 / 28 % declared at 0 / 0.5 deg with it, 100 % without). The inertial
  velocity, PX4's default, is tested at every tick whatever this key says, and a tick where it
  falls back on the report is not still (companion.core.arrival.inertial_tick_speed;
  docs/results.md, "Arrival at every tick").
- ``arrival.speed_sigmas: 1`` (general: 0): every tick's speed is the inertial filter's plus one
  of its velocity 1-sigma. The filter lags a vehicle that speeds up near home: on the PX4 flavour
  of the standard bench (25 starts a world, mission row) two declarations at 2 deg were made at
  0.212 / 0.200 m/s true while the filter read 0.184 / 0.148 m/s with a 1-sigma of 0.07 m/s.
  With 1 sigma: 0 declarations over 0.2 m/s at 0, 0.5 and 2 deg (2 at 2 deg without, 1 with
  half a sigma), still 100 % declared at 0 and 0.5 deg (78 / 40 of 350 episodes declared
  later, a median of 0.35 / 1.8 s), 2 deg declared 59.1 -> 50.3 %, farthest declaration 0.282 m
  (docs/results.md, "Arrival: the filter's uncertainty").
- Not a default: ``arrival.max_speed: 0.5`` (the reported-speed clause a gross bound only). With
  velocity setpoints the reported velocity is the truth plus the estimate's error, so the
  general 0.2 m/s holds a still vehicle back: replayed over 45 PX4 SITL flight logs the test
  with 0.5 declared sooner in 24 (86.1 -> 16.4 s, 77.4 -> 51.6 s), 1 of 45 after 60 s instead
  of 4, never above 0.184 m/s true; flown on PX4 SITL 5 of 5 within 0.3 m, under 0.2 m/s and
  60 s. But on the PX4 flavour of the standard bench (20 starts a world, the same episodes) it
  doubled the declarations above 0.2 m/s true (mission row, 0 / 0.5 deg: 10 -> 20 of 249 ->
  258 declared, 22 -> 34 of 250 -> 256): the clause, though biased, still refuses some moving
  vehicles. docs/results.md, "Arrival on PX4: which clause lets the fast declarations through".
- Not a default: ``control.velocity_correction: bearings`` (the estimate's error from the
  bearings, sent with the velocity reference; companion.core.velocity_correction). On the
  lockstep twin it cut the declarations above 0.2 m/s true at 0.5 deg from 11 to 7 of 40
  (twice) and the time to 0.1 m on the PX4 flavour of the standard bench from 13-16 to 10 s,
  but on that bench the fast declarations stayed (13 -> 19 at 0 deg, 30 -> 30 at 0.5 deg, of
  350) and at 2 deg fewer arrived (95 -> 88 %) and more broke the cone (1 -> 7 episodes):
  docs/results.md "Velocity correction from the bearings".
ArduPilot flies the general defaults.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

AUTOPILOT_DEFAULTS: Mapping[str, Mapping[str, Mapping[str, Any]]] = {
    "ardupilot": {},
    "px4": {
        "field": {"tangential_gain": 6.0, "guard": "min"},
        "control": {"accel_gain": 20.0, "damping": 4.0, "gain_schedule": "range",
                    "velocity_source": "bearings_inertial"},
        "arrival": {"max_angle_deg": 0.5, "every_tick": False, "speed_sigmas": 1.0},
        "mavlink": {"url": "udpin:127.0.0.1:14540", "setpoint": "accel"},
    },
}
"""Per autopilot: section -> key -> the default in force for that autopilot (module docstring)."""

DEPENDENT_DEFAULTS: Mapping[str, Mapping[str, Any]] = {
    # The inertial velocity needs acceleration setpoints and replaces the velocity correction:
    # a file that asks for velocity setpoints or the correction keeps the reported velocity.
    "control.velocity_source": {"mavlink.setpoint": "accel", "control.velocity_correction": "none"},
}
"""An autopilot's default for the key on the left is filled in only where the file leaves each
key on the right out or sets it to the value given (else the general default stays)."""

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
            if key not in given and _prerequisites_met(raw, f"{section}.{key}"):
                merged[key] = value
                filled[f"{section}.{key}"] = from_autopilot(autopilot)
        out[section] = merged
    return out, filled


def _prerequisites_met(raw: Mapping[str, Any], dotted: str) -> bool:
    """The file leaves every key :data:`DEPENDENT_DEFAULTS` names for ``dotted`` out, or sets
    it to the value given there."""
    for need, value in DEPENDENT_DEFAULTS.get(dotted, {}).items():
        section, key = need.split(".")
        given = raw.get(section)
        if isinstance(given, Mapping) and key in given and given[key] != value:
            return False
    return True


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


def overridden_defaults(autopilot: str, origins: Mapping[str, str],
                        decoded: Mapping[str, Any]) -> list[tuple[str, Any, Any]]:
    """The keys the file sets to a value other than ``autopilot``'s default for them.

    ``origins`` are :func:`value_origins`' (dotted key -> origin), ``decoded`` the decoded
    mission as builtins. Returns (dotted key, the file's value, the autopilot's default), in
    the table's order: a file written out for another autopilot (configs/missions/default.yaml
    writes the general gains out) flies those values, not the ones measured for this one.
    """
    out: list[tuple[str, Any, Any]] = []
    for section, keys in AUTOPILOT_DEFAULTS.get(autopilot, {}).items():
        for key, default in keys.items():
            dotted = f"{section}.{key}"
            if origins.get(dotted) != FROM_FILE:
                continue
            value = decoded.get(section, {}).get(key)
            if value != default:
                out.append((dotted, value, default))
    return out


def override_warning(source: str, autopilot: str, origins: Mapping[str, str],
                     decoded: Mapping[str, Any]) -> str | None:
    """One line naming every key of ``source`` that overrides ``autopilot``'s default with a
    different value (:func:`overridden_defaults`), or None when there is none."""
    found = overridden_defaults(autopilot, origins, decoded)
    if not found:
        return None
    keys = "; ".join(f"{key}: {value!r} (the {autopilot} default is {default!r})"
                     for key, value, default in found)
    return (f"warning: {source} sets mavlink.autopilot: {autopilot} but also {keys}: the "
            f"file's values fly; remove them to fly the {autopilot} defaults")


def mission_override_warning(mission: Any) -> str | None:
    """:func:`override_warning` for a decoded :class:`companion.config.Mission`."""
    import msgspec  # noqa: PLC0415

    return override_warning(mission.source, mission.mavlink.autopilot, dict(mission.origins),
                            msgspec.to_builtins(mission.file))
