"""Mission file (CONTRACT section 3) -> typed, frozen :class:`Mission`.

The mission is what the companion reads: the landmark ids the camera pipeline
reports, their home bearings u_i* (NED unit vectors), the camera's full FOV
angle, and the field, control, arrival, link and timeout parameters. Every key
but ``landmarks``, ``home.bearings`` and ``fov_deg`` has a default; unknown
keys are errors. Types and ranges are checked by msgspec, the geometry
(FOV, eps bound, coincident bearings) here; every error is one line naming
the file, the key path and the reason.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec
import numpy as np

from companion.autopilot_defaults import apply_autopilot_defaults, value_origins
from companion.core.aim import enclosing_axis_batch
from companion.core.arrival import ArrivalThresholds
from companion.core.control import DoubleIntegratorGains
from companion.core.field import eps_upper_bound
from companion.core.gain_schedule import GainScheduleParams
from companion.core.homing import HomingParams, IntegralParams
from companion.core.inertial_velocity import InertialParams
from companion.core.safety import SafetyParams
from companion.core.types import FloatArray
from companion.core.velocity_correction import VelocityCorrectionParams
from companion.endpoints import check_mavlink, check_zenoh
from companion.filedecode import decode_mapping, fail, read_yaml

Positive = Annotated[float, msgspec.Meta(gt=0)]
NonNegative = Annotated[float, msgspec.Meta(ge=0)]
Probability = Annotated[float, msgspec.Meta(ge=0, le=1)]

BEARING_NORM_TOLERANCE = 0.05
"""A bearing is accepted if its norm is within 1 +- this, then normalised (CONTRACT 3, 5)."""

COINCIDENT_COS = 1.0 - 1e-12
"""Desired bearings with a cosine above this are 'equal' in eq. (chosenpair)."""



class Home(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    bearings: dict[str, list[float]]


class FieldConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    eps: float | Literal["auto"] = "auto"
    terminal: Literal["linear", "paper"] = "linear"
    range_proxy: Literal["mean", "min"] = "mean"
    guard_margin: NonNegative = 0.01
    # Extension: c_t in g_t = min(1, c_t sqrt(1 - v.v*)); 1 is the paper's g_t. Near home
    # g_t ~ c_t theta / sqrt(2): 3 makes the tangential pull as stiff as the normal one is
    # with the ramp (measured: T50 9.6 s against 24.7 s, docs/results.md "Arriving on real autopilots").
    tangential_gain: Positive = 3.0
    # Extension: below the guard margin, s = the guard's push alone (switch, the general
    # form) or min(pull, push) (continuous where the pull repels: no spurious rest on the
    # margin's boundary near home; companion.core.field).
    guard: Literal["switch", "min"] = "switch"


class ControlConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    accel_gain: Positive = 3.0
    damping: NonNegative = 1.2
    max_accel: Positive = 3.0
    max_speed: Positive = 5.0
    rate_hz: Positive = 50.0
    # Unicycle law of eq. (unicycle), for planar ground vehicles in lockstep (extension).
    k_v: Positive = 1.0
    k_w: Positive = 2.0
    # Integral action on the field near home (extension, companion.core.homing.IntegralParams):
    # a = accel_gain (f + I / T_i) - damping v, I the integral of f while |f| < integral_zone.
    # It removes the offset a biased velocity estimate or a thrust error leaves (ArduCopter
    # SITL: at rest 0.18 m from home, never declared). 0 turns it off; it must exceed
    # 1 / damping (stability).
    integral_time_s: NonNegative = 8.0
    integral_max_accel: Positive = 0.6
    integral_zone: Positive = 0.15
    # Gains that follow the landmarks' range (extension, companion.core.gain_schedule):
    # accel_gain times s = clamp(r / schedule_range_m, schedule_min_scale, 1), r estimated
    # from the bearings' parallax and the reported velocity; ``none``: the gains as written.
    gain_schedule: Literal["none", "range"] = "none"
    schedule_range_m: Positive = 15.0
    schedule_min_scale: Annotated[float, msgspec.Meta(gt=0, le=1)] = 0.1
    # The reported velocity's error estimated from the bearings (extension,
    # companion.core.velocity_correction): sent v_ref + n_hat (velocity setpoints) or damped on
    # v - n_hat (acceleration setpoints); ``none``: off.
    velocity_correction: Literal["none", "bearings"] = "none"
    correction_time_s: Positive = 1.0
    correction_max: Positive = 0.5
    # The velocity the law damps on and the arrival test reads (extension,
    # companion.core.inertial_velocity): ``reported`` (the autopilot's) or ``bearings_inertial``
    # (a Kalman filter on the bearings' displacement from home and the commanded acceleration,
    # acceleration setpoints only); the vehicle's drag and lag under acceleration setpoints.
    velocity_source: Literal["reported", "bearings_inertial"] = "reported"
    inertial_drag: NonNegative = 1.0
    inertial_lag_s: NonNegative = 0.15


class ArrivalConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    max_angle_deg: Positive = 1.0
    max_delta: Positive = 0.005
    max_speed: Positive = 0.2
    hold_s: NonNegative = 1.0
    then: Literal["hold", "land", "none"] = "hold"
    # Extension: test the averages over the hold window (default) or each instant.
    smoothing: Literal["window", "none"] = "window"
    # Extension (issue 21): the stillness test again on the window's last third.
    still_now: bool = False
    # Extension (issue 21): the speed under max_speed at every tick of the window, not only
    # the window's mean velocity.
    every_tick: bool = True
    # Extension (issue 21): where the inertial velocity is configured, every tick's speed is the
    # filter's plus this many of its velocity 1-sigma (0: the filter's speed alone).
    speed_sigmas: NonNegative = 0.0
    # Extension: the speed test on the reported velocity minus the velocity correction's
    # estimate of its error (control.velocity_correction: bearings); false: as reported.
    corrected_speed: bool = False


class MavlinkConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    url: str = "udpin:127.0.0.1:14550"
    autopilot: Literal["ardupilot", "px4"] = "ardupilot"
    signing_key_file: str | None = None
    # 1087: acceleration + yaw rate 0 (holds heading); 3135: yaw and yaw rate ignored
    # (ArduPilot turns the nose along the track per WP_YAW_BEHAVIOR). CONTRACT section 6.
    type_mask: Literal[1087, 3135] = 1087
    source_system: Annotated[int, msgspec.Meta(ge=1, le=255)] = 1
    # Extension: accel (the contract's acceleration setpoints, type_mask above) or velocity
    # (the companion integrates its acceleration law into a velocity reference and sends it
    # with the acceleration as feed-forward, mask 1031: the autopilot's own velocity loop,
    # with its integrator, then cancels drag and thrust errors; the law's damping acts on
    # the reference, not on the autopilot's noisy velocity estimate).
    setpoint: Literal["accel", "velocity"] = "accel"


class ZenohTls(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Zenoh TLS (extension, issue 22; docs/security.md): PEM files, paths as given (relative
    to the working directory, like ``mavlink.signing_key_file``). Every endpoint must then be
    a ``tls/`` one. ``mutual``: peers must show a certificate signed by ``ca`` (Zenoh's
    ``enable_mtls``); ``verify_name``: a connecting node checks the listener's certificate
    names (its subject alternative names) against the endpoint's host."""

    ca: str
    cert: str | None = None
    key: str | None = None
    mutual: bool = True
    verify_name: bool = True


class ZenohAuth(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Zenoh user-password authentication (extension, issue 22): ``user``/``password`` is who
    this node is; ``dictionary_file`` (lines ``user:password``) lists the peers it admits."""

    user: str | None = None
    password: str | None = None
    dictionary_file: str | None = None


class ZenohAccessControl(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Who may publish to this node (extension, issue 22): peers named by their certificate's
    common name or their user name. Everything but a put or delete from a peer is allowed;
    puts on ``bearings_key`` only from ``bearings_from``, on ``status_key`` only from
    ``status_from``, on any other key from nobody."""

    bearings_from: list[str] = msgspec.field(default_factory=lambda: ["camera"])
    status_from: list[str] = msgspec.field(default_factory=lambda: ["companion"])


class ZenohConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    mode: Literal["peer", "client"] = "peer"
    connect: list[str] = msgspec.field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    listen: list[str] = msgspec.field(default_factory=list)
    bearings_key: str = "homing/bearings"
    status_key: str = "homing/status"
    # Extension (issue 22, docs/security.md): off by default (the loopback simulator).
    tls: ZenohTls | None = None
    auth: ZenohAuth | None = None
    access_control: ZenohAccessControl | None = None


class TrackerConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    noise_deg: Positive = 0.5
    hold_s: NonNegative = 0.3
    # An extension of CONTRACT section 3: which implementation of the one filter runs.
    # filterpy: a filterpy KalmanFilter step per landmark (the reference); stacked (the
    # default since issue 22): the same filter with all landmarks in one batch of numpy
    # operations (faster at every k, no SciPy import; equal to rounding,
    # tests/unit/core/test_stacked_tracker.py).
    engine: Literal["filterpy", "stacked"] = "stacked"


class GimbalConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    enabled: bool = True
    rate_hz: Annotated[float, msgspec.Meta(gt=0, le=10)] = 10.0
    # Where the camera aims (extension, issue 13: companion.core.aim, docs/safety.md): the
    # centre of the bearings' smallest enclosing cone (the default since issue 21: never less
    # room for the farthest landmark than the mean) or the mean bearing (``mean``).
    aim: Literal["mean", "enclosing"] = "enclosing"
    # Extension (issue 21): how far the camera axis may be from the aim so that a pan-tilt
    # mount's pan stays put (companion.core.pan_aim), at most; the room the landmarks leave in
    # the cone bounds it further. 0: the axis exactly (the yaw held within 2 deg of the nadir).
    pan_tolerance_deg: Annotated[float, msgspec.Meta(ge=0, le=30)] = 10.0
    # The mount's pan range, body frame (ArduPilot: MNT1_YAW_MIN / MNT1_YAW_MAX).
    pan_range_deg: tuple[Annotated[float, msgspec.Meta(ge=-180, le=180)],
                         Annotated[float, msgspec.Meta(ge=-180, le=180)]] = (-180.0, 180.0)


class TimeoutsConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    bearings_s: Positive = 0.5
    autopilot_s: Positive = 3.0
    # Extension (issue 20): a mission landmark unseen this long while others are seen is
    # reported (warning, STATUSTEXT, status `landmarks.missing`, log event), once per id.
    landmark_missing_s: Positive = 3.0


class SafetyConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The FOV safety filter (extension, issue 13: companion.core.safety, docs/safety.md): a
    control barrier function between the law's acceleration and the setpoint that keeps every
    landmark ``margin_deg`` inside the camera cone (``cone``) or every pair ``margin_deg``
    below the FOV (``pairwise``, the paper's model). ``enabled``: ``true`` (on; a margin that
    leaves no room at home is an error), ``false`` (off) or ``auto`` (the default: on where the
    margin leaves room at home, else off, and ``homing check`` says why). On by default since
    it met issue 13's targets: on the harsh bench no guarded law, filtered or not, breaks the
    cone on an episode recoverable on the camera as built, and on the standard bench it keeps
    100 % arrival and the same times (docs/safety.md)."""

    enabled: bool | Literal["auto"] = "auto"
    margin_deg: NonNegative = 2.0
    constraint: Literal["cone", "pairwise"] = "cone"
    reaction_time_s: Positive = 0.3
    gain_per_s: Positive = 2.0
    recovery_gain_per_s: Positive = 20.0
    brake_share: Annotated[float, msgspec.Meta(gt=0, le=1)] = 0.5
    smoothing_deg: Positive = 0.5
    min_range_m: Positive = 1.0
    max_range_m: Positive = 1000.0
    initial_range_m: Positive = 10.0
    velocity_error_m_s: NonNegative = 0.1


class MissionFile(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The mission file exactly as written (CONTRACT section 3)."""

    landmarks: list[str]
    home: Home
    fov_deg: Annotated[float, msgspec.Meta(gt=0)]
    field: FieldConfig = msgspec.field(default_factory=FieldConfig)
    control: ControlConfig = msgspec.field(default_factory=ControlConfig)
    arrival: ArrivalConfig = msgspec.field(default_factory=ArrivalConfig)
    mavlink: MavlinkConfig = msgspec.field(default_factory=MavlinkConfig)
    zenoh: ZenohConfig = msgspec.field(default_factory=ZenohConfig)
    tracker: TrackerConfig = msgspec.field(default_factory=TrackerConfig)
    gimbal: GimbalConfig = msgspec.field(default_factory=GimbalConfig)
    timeouts: TimeoutsConfig = msgspec.field(default_factory=TimeoutsConfig)
    safety: SafetyConfig = msgspec.field(default_factory=SafetyConfig)


@dataclass(frozen=True, slots=True)
class Mission:
    """A validated mission with its derived geometry.

    Attributes
    ----------
    file : MissionFile
        The keys as given (defaults filled in).
    source : str
        Where it came from (file name), for messages.
    landmark_ids : tuple[str, ...]
        Landmark ids in file order; rows of ``home_bearings`` follow it.
    home_bearings : FloatArray
        u_i*, unit rows, shape (k, d), d in {2, 3}.
    fov_rad : float
        phi_FOV, full apex angle of the camera cone.
    eps_bound : float
        min over p != q of u_p*.u_q* - cos(phi_FOV) (section IV-C); eps must be below it.
    eps : float
        The bump / ramp width in use (``eps: auto`` is half the bound).
    safety_on : bool
        Whether the safety filter flies (``safety.enabled`` resolved: ``auto`` is on where the
        margin leaves room at home).
    safety_off_reason : str | None
        Why ``safety.enabled: auto`` resolved to off (None otherwise).
    origins : tuple[tuple[str, str], ...]
        Every value in force (dotted key) and where it came from: ``file``, ``<autopilot>
        defaults`` (companion.autopilot_defaults) or ``default`` (the general default).
    """

    file: MissionFile
    source: str
    landmark_ids: tuple[str, ...]
    home_bearings: FloatArray
    fov_rad: float
    eps_bound: float
    eps: float
    safety_on: bool = False
    safety_off_reason: str | None = None
    origins: tuple[tuple[str, str], ...] = ()

    @property
    def field(self) -> FieldConfig:
        return self.file.field

    @property
    def control(self) -> ControlConfig:
        return self.file.control

    @property
    def arrival(self) -> ArrivalConfig:
        return self.file.arrival

    @property
    def mavlink(self) -> MavlinkConfig:
        return self.file.mavlink

    @property
    def zenoh(self) -> ZenohConfig:
        return self.file.zenoh

    @property
    def tracker(self) -> TrackerConfig:
        return self.file.tracker

    @property
    def gimbal(self) -> GimbalConfig:
        return self.file.gimbal

    @property
    def timeouts(self) -> TimeoutsConfig:
        return self.file.timeouts

    @property
    def safety(self) -> SafetyConfig:
        return self.file.safety

    def home_cone_deg(self) -> float:
        """The widest angle between a home bearing and their mean (the gimbal's aim at
        home), degrees: what the safety filter's cone must contain."""
        s = self.home_bearings.sum(axis=0)
        axis = s / float(np.linalg.norm(s))
        cos = np.clip(self.home_bearings @ axis, -1.0, 1.0)
        return math.degrees(float(np.arccos(cos.min())))

    def home_enclosing_deg(self) -> float:
        """The half-angle of the home bearings' smallest enclosing cone (the gimbal's aim at
        home with ``gimbal.aim: enclosing``), degrees: never above :meth:`home_cone_deg`."""
        _, radius, _ = enclosing_axis_batch(self.home_bearings)
        return math.degrees(float(radius))

    def desired_pair_angles_deg(self) -> dict[tuple[str, str], float]:
        """Angle between u_i* and u_j* for every pair i < j, degrees."""
        cos = np.clip(self.home_bearings @ self.home_bearings.T, -1.0, 1.0)
        ids = self.landmark_ids
        return {
            (ids[i], ids[j]): math.degrees(math.acos(cos[i, j]))
            for i in range(len(ids))
            for j in range(i + 1, len(ids))
        }


def unit_vector(values: list[float], source: str, key: str) -> FloatArray:
    """A finite 2- or 3-vector of norm within 1 +- 0.05, normalised; else ConfigError."""
    vec = np.asarray(values, dtype=np.float64)
    if vec.shape not in ((2,), (3,)):
        fail(source, key, f"a bearing needs 2 or 3 numbers, got {len(values)}")
    if not np.all(np.isfinite(vec)):
        fail(source, key, "bearing components must be finite numbers")
    norm = float(np.linalg.norm(vec))
    if abs(norm - 1.0) > BEARING_NORM_TOLERANCE:
        fail(source, key, f"bearing must be a unit vector (norm within 1 +- 0.05), norm is {norm:.3f}")
    return vec / norm


def build_mission(raw: dict[str, Any], source: str) -> Mission:
    """Validate a raw mapping (from YAML, possibly with overrides) into a Mission.

    Raises
    ------
    ConfigError
        Wrong type, out of range, unknown key, fewer than 2 landmarks, a
        landmark without a home bearing, a non-unit bearing, all desired
        bearings coincident, fov_deg >= 180, eps at or above its bound, or a
        home that already breaks the FOV.
    """
    # The autopilot's defaults go in before decoding, so that a value the file sets wins.
    # (A document that is not a mapping, an empty file among them, goes to the decoder as it
    # is, which reports it.)
    filled_raw, filled = (apply_autopilot_defaults(raw) if isinstance(raw, Mapping)
                          else (raw, {}))
    mf = decode_mapping(filled_raw, MissionFile, source)
    check_mavlink(source, "mavlink.url", mf.mavlink.url)
    check_zenoh(source, "zenoh.connect", mf.zenoh.connect, listen=False)
    check_zenoh(source, "zenoh.listen", mf.zenoh.listen, listen=True)
    origins = tuple(value_origins(raw, msgspec.to_builtins(mf), filled).items())
    ids = tuple(mf.landmarks)
    if len(ids) < 2:
        fail(source, "landmarks", f"at least 2 landmarks are needed, got {len(ids)}")
    if len(set(ids)) != len(ids):
        dup = sorted({i for i in ids if ids.count(i) > 1})
        fail(source, "landmarks", f"duplicate landmark id(s): {', '.join(dup)}")
    for lid in ids:
        if lid not in mf.home.bearings:
            fail(source, f"home.bearings.{lid}", "landmark has no home bearing")
    for lid in mf.home.bearings:
        if lid not in ids:
            fail(source, f"home.bearings.{lid}", "bearing for an id not listed in 'landmarks'")
    rows = [unit_vector(mf.home.bearings[lid], source, f"home.bearings.{lid}") for lid in ids]
    if len({r.shape for r in rows}) != 1:
        fail(source, "home.bearings", "all bearings must have the same dimension (2 or 3)")
    u_star = np.vstack(rows)
    pan = mf.gimbal.pan_range_deg
    if not pan[0] < pan[1]:
        fail(source, "gimbal.pan_range_deg", f"must be [min, max] with min < max, got {list(pan)}")
    if not mf.fov_deg < 180.0:
        fail(source, "fov_deg", f"must be below 180 (a cone), got {mf.fov_deg:g}")
    fov_rad = math.radians(mf.fov_deg)
    cos = u_star @ u_star.T
    off = cos[~np.eye(len(ids), dtype=bool)]
    if np.all(off > COINCIDENT_COS):
        fail(source, "home.bearings", "all desired bearings coincide; the home is not defined")
    widest = math.degrees(math.acos(float(np.clip(off.min(), -1.0, 1.0))))
    if widest >= mf.fov_deg:
        fail(
            source,
            "home.bearings",
            f"home already breaks the FOV: widest desired pairwise angle {widest:.1f} deg "
            f">= fov_deg {mf.fov_deg:g}",
        )
    bound = eps_upper_bound(u_star, fov_rad)
    if mf.field.eps == "auto":
        eps = 0.5 * bound
    else:
        eps = float(mf.field.eps)
        if not math.isfinite(eps) or eps <= 0.0:
            fail(source, "field.eps", f"must be 'auto' or a positive number, got {eps:g}")
        if eps >= bound:
            fail(
                source,
                "field.eps",
                f"{eps:g} is at or above the bound min u_p*.u_q* - cos(fov) = {bound:.6g} "
                "(section IV-C); use a smaller value or 'auto'",
            )
    c = mf.control
    if c.integral_time_s > 0.0 and c.integral_time_s * c.damping <= 1.0:
        fail(source, "control.integral_time_s",
             f"{c.integral_time_s:g} s with damping {c.damping:g}/s is unstable near home "
             f"(it must exceed 1 / damping = {1.0 / c.damping if c.damping else math.inf:.3g} s); "
             "use a longer time or 0 (off)")
    ranged = ("control.gain_schedule: range" if c.gain_schedule == "range" else
              "control.velocity_correction: bearings" if c.velocity_correction == "bearings"
              else "control.velocity_source: bearings_inertial"
              if c.velocity_source == "bearings_inertial" else None)
    if ranged and mf.safety.min_range_m >= mf.safety.max_range_m:
        fail(source, "safety.max_range_m", f"must be above safety.min_range_m "
             f"({mf.safety.min_range_m:g}): {ranged} estimates the range within them")
    if c.velocity_source == "bearings_inertial" and mf.mavlink.setpoint != "accel":
        fail(source, "control.velocity_source", "bearings_inertial needs mavlink.setpoint: "
             "accel (it integrates the acceleration the companion commands)")
    if c.velocity_source == "bearings_inertial" and c.velocity_correction != "none":
        fail(source, "control.velocity_source", "bearings_inertial replaces the reported "
             "velocity; use it without control.velocity_correction")
    if mf.arrival.corrected_speed and c.velocity_correction == "none":
        fail(source, "arrival.corrected_speed", "needs control.velocity_correction: bearings "
             "(the estimate it takes off the reported velocity)")
    sf = mf.safety
    safety_on = sf.enabled is not False
    safety_off_reason = None
    if safety_on:
        if sf.min_range_m >= sf.max_range_m:
            fail(source, "safety.max_range_m", f"must be above safety.min_range_m "
                 f"({sf.min_range_m:g})")
        if not sf.min_range_m <= sf.initial_range_m <= sf.max_range_m:
            fail(source, "safety.initial_range_m", "must lie between min_range_m and max_range_m")
        s = u_star.sum(axis=0)
        norm = float(np.linalg.norm(s))
        if sf.constraint == "cone":
            room = 0.5 * mf.fov_deg - sf.margin_deg
            home = (math.degrees(float(np.arccos(np.clip((u_star @ s / norm).min(), -1.0, 1.0))))
                    if norm > 1e-9 else 180.0)
            what = "a home bearing lies"
            where = "off their mean (the gimbal's aim): the cone the filter keeps, fov/2 - margin"
        else:
            room = mf.fov_deg - sf.margin_deg
            home = widest
            what = "the widest desired pairwise angle is"
            where = "and the filter keeps every pair below fov - margin"
        if room <= 0.0 or home >= room:
            why = (f"{sf.margin_deg:g} deg leaves no room at home: {what} {home:.1f} deg "
                   f"{where} = {room:.1f} deg")
            if sf.enabled is True:
                fail(source, "safety.margin_deg", f"{why}; lower the margin or set "
                     "safety.enabled: false")
            safety_on = False
            safety_off_reason = why
    return Mission(
        file=mf,
        source=source,
        landmark_ids=ids,
        home_bearings=u_star,
        fov_rad=fov_rad,
        eps_bound=bound,
        eps=eps,
        safety_on=safety_on,
        safety_off_reason=safety_off_reason,
        origins=origins,
    )


def load_mission(path: str | Path, overrides: dict[str, Any] | None = None) -> Mission:
    """Load and validate a mission file.

    Parameters
    ----------
    path
        The YAML file.
    overrides
        Top-level keys that replace the file's (the simulator fills
        ``landmarks``, ``home`` and ``fov_deg`` from a world's truth).
    """
    p = Path(path)
    raw = read_yaml(p)
    if overrides:
        raw = {**raw, **overrides}
    return build_mission(raw, str(p))


def homing_params(mission: Mission) -> HomingParams:
    """The pure homing law's constants from a validated mission."""
    c = mission.control
    a = mission.arrival
    return HomingParams(
        landmark_ids=mission.landmark_ids,
        home_bearings=mission.home_bearings,
        fov_rad=mission.fov_rad,
        eps=mission.eps,
        terminal=mission.field.terminal,
        range_proxy=mission.field.range_proxy,
        guard_margin=mission.field.guard_margin,
        tangential_gain=mission.field.tangential_gain,
        guard=mission.field.guard,
        gains=DoubleIntegratorGains(
            accel_gain=c.accel_gain,
            damping_per_s=c.damping,
            max_accel_m_s2=c.max_accel,
            max_speed_m_s=c.max_speed,
        ),
        arrival=ArrivalThresholds(
            max_angle_rad=math.radians(a.max_angle_deg),
            max_delta=a.max_delta,
            max_speed_m_s=a.max_speed,
            hold_s=a.hold_s,
            still_now=a.still_now,
            every_tick=a.every_tick,
        ),
        integral=IntegralParams(time_s=c.integral_time_s, max_accel_m_s2=c.integral_max_accel,
                                zone=c.integral_zone),
        aim=mission.gimbal.aim,
    )


def schedule_params(mission: Mission) -> GainScheduleParams:
    """The gain schedule's settings from a validated mission (its range filter's bounds and
    velocity error are the safety filter's, mission ``safety``)."""
    c = mission.control
    sf = mission.safety
    return GainScheduleParams(
        mode=c.gain_schedule, reference_range_m=c.schedule_range_m,
        min_scale=c.schedule_min_scale, min_range_m=sf.min_range_m, max_range_m=sf.max_range_m,
        velocity_error_m_s=sf.velocity_error_m_s)


def correction_params(mission: Mission) -> VelocityCorrectionParams:
    """The velocity correction's settings from a validated mission."""
    c = mission.control
    return VelocityCorrectionParams(mode=c.velocity_correction,
                                    time_constant_s=c.correction_time_s,
                                    max_correction_m_s=c.correction_max)


def inertial_params(mission: Mission) -> InertialParams:
    """The inertial velocity estimate's settings from a validated mission."""
    c = mission.control
    return InertialParams(source=c.velocity_source, drag_per_s=c.inertial_drag,
                          lag_s=c.inertial_lag_s,
                          bearing_sigma_rad=math.radians(mission.tracker.noise_deg))


def safety_params(mission: Mission) -> SafetyParams:
    """The safety filter's settings from a validated mission (degrees to radians)."""
    sf = mission.safety
    return SafetyParams(
        enabled=mission.safety_on, margin_rad=math.radians(sf.margin_deg),
        constraint=sf.constraint,
        reaction_s=sf.reaction_time_s, gain_per_s=sf.gain_per_s,
        recovery_gain_per_s=sf.recovery_gain_per_s, brake_share=sf.brake_share,
        smoothing_rad=math.radians(sf.smoothing_deg), min_range_m=sf.min_range_m,
        max_range_m=sf.max_range_m, initial_range_m=sf.initial_range_m,
        velocity_error_m_s=sf.velocity_error_m_s)
