"""World file (docs/configuration.md) -> typed, frozen :class:`World`.

A world is the simulator's truth: landmark positions, home, start, camera,
vehicle, endpoints. The companion never reads it. The world names a mission
file (companion parameters, path relative to the world file, default
``configs/missions/default.yaml``); the mission's ``landmarks``,
``home.bearings`` and ``fov_deg`` are filled from the truth: the landmark ids,
the bearings from ``home`` (eq. (bearingdef)) and the camera's ``fov_deg``.

Positions are NED metres, 3-vectors; a world whose ``home`` has 2 numbers is
planar (x north, y east) and runs only in lockstep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec
import numpy as np

from companion.config import Mission, ZenohAuth, ZenohTls, build_mission
from companion.core.control import gimbal_axis
from companion.core.measurement import bearings_from
from companion.core.types import FloatArray
from companion.endpoints import check_mavlink, check_zenoh
from companion.errors import ConfigError
from companion.filedecode import decode_mapping, fail, read_yaml
from companion.resources import shipped
from sim.lockstep.vehicle import VehicleParams, VelocityBiasParams, VelocityEstimate, seeded_vector

DEFAULT_MISSION = shipped("missions", "default.yaml")
"""The shipped mission (companion.resources, not a path relative to this file) that a world
without a ``mission`` key flies."""

Positive = Annotated[float, msgspec.Meta(gt=0)]
NonNegative = Annotated[float, msgspec.Meta(ge=0)]
Probability = Annotated[float, msgspec.Meta(ge=0, le=1)]



class RenderConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """``camera.render``: the image-rendering camera (``homing sim --camera render``).

    Focal length from ``fov_deg`` over the short side unless ``focal_px`` is given;
    ``dist_coeffs`` are OpenCV's k1 k2 p1 p2 k3; markers of ``dictionary`` with ids from
    ``marker_ids`` (default: 0, 1, ... in landmark order), ``marker_size_m`` the black
    square's edge, flat facing up (ground or post top) or vertical facing home.
    """

    width: Annotated[int, msgspec.Meta(ge=16, le=4096)] = 640
    height: Annotated[int, msgspec.Meta(ge=16, le=4096)] = 480
    marker_size_m: Positive = 1.0
    exposure_ms: NonNegative = 8.0
    focal_px: Positive | None = None
    dist_coeffs: list[float] = msgspec.field(default_factory=list)
    noise_grey: NonNegative = 2.0
    encoding: Literal["mono8", "jpeg"] = "mono8"
    jpeg_quality: Annotated[int, msgspec.Meta(ge=1, le=100)] = 90
    dictionary: str = "apriltag_36h11"
    marker_ids: dict[str, int] | None = None
    facing: Literal["up", "home"] = "up"
    background: Literal["texture", "flat"] = "texture"
    image_key: str = "homing/camera/image"


class CameraConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    fov_deg: Annotated[float, msgspec.Meta(gt=0, lt=180)] = 90.0
    rate_hz: Positive = 30.0
    noise_deg: NonNegative = 0.3
    dropout: Probability = 0.02
    latency_ms: NonNegative = 20.0
    false_rate: NonNegative = 0.0
    # Extension (issue 14): render images instead of bearings; None: not configured.
    render: RenderConfig | None = None


Magnitude = Annotated[float, msgspec.Meta(ge=0)]


class VehicleConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    accel_tau_s: NonNegative = 0.15
    max_accel: Positive = 5.0
    drag: NonNegative = 0.05
    wind: list[float] = msgspec.field(default_factory=lambda: [0.0, 0.0, 0.0])
    gust: NonNegative = 0.0
    velocity_noise: NonNegative = 0.02
    # Extensions (issue 10): the autopilot's estimation and actuation errors, at values like
    # those measured on ArduCopter SITL by default (a `perfect` world sets them to zero).
    # velocity_bias_m_s: the velocity estimate's constant bias, a 3-vector, or a magnitude
    # with a direction drawn from the seed (ArduCopter SITL hovering still: 0.022 m/s).
    velocity_bias_m_s: Magnitude | list[float] = 0.03
    # ... plus a slow random walk (Ornstein-Uhlenbeck) of this 1-sigma and time constant.
    velocity_bias_walk_m_s: NonNegative = 0.01
    velocity_bias_tau_s: Positive = 60.0
    # Achieved acceleration = accel_scale * command + accel_offset_m_s2 (SITL: 1.05 for 1.0).
    accel_scale: Positive = 1.05
    accel_offset_m_s2: Magnitude | list[float] = 0.05
    # Extensions. model: the planar unicycle of eq. (unicycle) is lockstep-only.
    model: Literal["multicopter", "unicycle"] = "multicopter"
    # Test option: the autopilot reports positions shifted by this (NED m). The homing
    # law never reads a position, so a kilometre of error must not matter.
    position_report_offset_m: list[float] = msgspec.field(default_factory=lambda: [0.0, 0.0, 0.0])


class WorldMavlink(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    url: str = "udpout:127.0.0.1:14550"
    flavour: Literal["ardupilot", "px4"] = "ardupilot"


class AutopilotConfig(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """How the mock autopilot behaves where the real ones differ from an ideal (extension).

    ekf_ready_s: arming is refused before this (ArduCopter SITL: about 42 s until the EKF
    uses GPS). boot_mode_reset_s: on a ground start, this long after the first MAVLink frame
    from a peer the mode resets to STABILIZE (ArduCopter SITL: about 2.5 s; an earlier GUIDED
    request is lost); null: never. offboard_loss_action: what PX4 does when OFFBOARD setpoints
    stop for COM_OF_LOSS_T (measured without RC: rtl). origin: latitude, longitude (deg) and
    altitude (m AMSL) of the local NED origin, for GLOBAL_POSITION_INT (ArduPilot SITL's).
    """

    ekf_ready_s: NonNegative = 5.0
    boot_mode_reset_s: NonNegative | None = 2.5
    offboard_loss_action: Literal["rtl", "hold", "land"] = "rtl"
    origin: list[float] = msgspec.field(default_factory=lambda: [-35.363261, 149.165230, 584.0])


class WorldZenoh(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    listen: list[str] = msgspec.field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    connect: list[str] = msgspec.field(default_factory=list)
    # The simulated camera's own Zenoh security (issue 22, docs/security.md): off by default.
    tls: ZenohTls | None = None
    auth: ZenohAuth | None = None


class Fault(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A fault injected into the running simulator (extension, for end-to-end tests).

    kind: ``camera_off`` (no frames), ``occlude`` (``landmark`` not detected),
    ``link_cut`` (MAVLink datagrams dropped both ways), ``mode`` (the pilot
    switches to ``mode`` and back to GUIDED/OFFBOARD after ``duration_s``),
    ``reboot`` (the autopilot restarts: silent for ``duration_s``, then back with its
    sequence numbers, boot time, message intervals and mode reset, the estimator not ready
    for ``autopilot.ekf_ready_s``; sim.autopilot.reboot), ``zenoh_restart`` (the camera
    simulator's Zenoh session closed for ``duration_s`` and opened again), ``reposition``
    (the vehicle put at rest at ``position``, NED m, the camera on the landmarks: a stand-in
    for a pilot flying it there; ``duration_s`` unused).
    """

    kind: Literal["camera_off", "occlude", "link_cut", "mode", "reboot", "zenoh_restart",
                  "reposition"]
    at_s: NonNegative
    duration_s: Positive
    landmark: str | None = None
    mode: str = "LOITER"
    position: list[float] | None = None


class WorldFile(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The world file exactly as written (docs/configuration.md)."""

    landmarks: dict[str, list[float]]
    home: list[float]
    start: list[float]
    start_velocity: list[float] | None = None
    mission: str | None = None
    camera: CameraConfig = msgspec.field(default_factory=CameraConfig)
    vehicle: VehicleConfig = msgspec.field(default_factory=VehicleConfig)
    mavlink: WorldMavlink = msgspec.field(default_factory=WorldMavlink)
    autopilot: AutopilotConfig = msgspec.field(default_factory=AutopilotConfig)
    zenoh: WorldZenoh = msgspec.field(default_factory=WorldZenoh)
    start_airborne: bool = True
    max_time_s: Positive = 120.0
    arrival_radius_m: Positive = 0.3
    faults: list[Fault] = msgspec.field(default_factory=list)
    # Extension: the seed of the camera and vehicle noise (``--seed`` overrides it).
    seed: int = 0


@dataclass(frozen=True, slots=True)
class World:
    """A validated world with its truth as arrays and the mission it implies.

    Attributes
    ----------
    file : WorldFile
        The keys as given (defaults filled in).
    source : str
        The world file's name.
    dim : int
        2 (planar, lockstep only) or 3.
    landmark_ids : tuple[str, ...]
        Ids in file order (rows of ``landmarks_m``).
    landmarks_m, home_m, start_m, start_velocity_m_s : FloatArray
        Truth, NED metres (and m/s).
    mission : Mission
        The companion's mission with home bearings from the truth.
    mission_path : Path
        The mission file it was built from.
    """

    file: WorldFile
    source: str
    dim: int
    landmark_ids: tuple[str, ...]
    landmarks_m: FloatArray
    home_m: FloatArray
    start_m: FloatArray
    start_velocity_m_s: FloatArray
    mission: Mission
    mission_path: Path

    @property
    def camera(self) -> CameraConfig:
        return self.file.camera

    @property
    def vehicle(self) -> VehicleConfig:
        return self.file.vehicle

    @property
    def wind_m_s(self) -> FloatArray:
        return np.asarray(self.file.vehicle.wind[: self.dim], dtype=np.float64)


def vehicle_model(world: World, rng: np.random.Generator, *,
                  velocity_noise_m_s: float | None = None) -> tuple[VehicleParams, VelocityEstimate]:
    """The world's vehicle: physics constants and the autopilot's velocity estimate.

    The bias and offset directions (when given as magnitudes) are drawn from ``rng`` first,
    so the same seed gives the same vehicle. ``velocity_noise_m_s`` overrides the white noise.
    """
    vc = world.vehicle
    dim = world.dim
    bias = seeded_vector(vc.velocity_bias_m_s, dim, rng)
    offset = seeded_vector(vc.accel_offset_m_s2, dim, rng)
    noise = vc.velocity_noise if velocity_noise_m_s is None else velocity_noise_m_s
    params = VehicleParams(accel_tau_s=vc.accel_tau_s, max_accel_m_s2=vc.max_accel,
                           drag_per_s=vc.drag, velocity_noise_m_s=noise, ground=dim == 3,
                           accel_scale=vc.accel_scale,
                           accel_offset_m_s2=offset if np.any(offset) else None)
    estimate = VelocityEstimate(
        VelocityBiasParams(bias, vc.velocity_bias_walk_m_s, vc.velocity_bias_tau_s), noise, rng)
    return params, estimate


def _vector(values: list[float], dim: int | None, source: str, key: str) -> FloatArray:
    vec = np.asarray(values, dtype=np.float64)
    want = (dim,) if dim is not None else None
    if vec.ndim != 1 or vec.shape[0] not in (2, 3):
        fail(source, key, f"expected 2 or 3 numbers, got {len(values)}")
    if want is not None and vec.shape != want:
        fail(source, key, f"expected {dim} numbers like 'home', got {vec.shape[0]}")
    if not np.all(np.isfinite(vec)):
        fail(source, key, "values must be finite numbers")
    return vec


def mission_overrides(ids: tuple[str, ...], bearings: FloatArray, fov_deg: float) -> dict[str, Any]:
    """The mission keys a world fills from its truth."""
    return {
        "landmarks": list(ids),
        "home": {"bearings": {lid: [float(x) for x in b] for lid, b in zip(ids, bearings, strict=True)}},
        "fov_deg": fov_deg,
    }


def cone_offset(
    position_m: FloatArray, landmarks_m: FloatArray, ids: tuple[str, ...]
) -> tuple[float, str]:
    """The largest angle between a landmark's bearing and the mean bearing (the
    gimbal's aim), radians, and that landmark's id."""
    b = bearings_from(position_m, landmarks_m)
    axis = gimbal_axis(b)
    if axis is None:
        return math.pi, ids[0]
    ang = np.arccos(np.clip(b @ axis, -1.0, 1.0))
    n = int(np.argmax(ang))
    return float(ang[n]), ids[n]


def build_world(raw: dict[str, Any], source: str, base_dir: Path) -> World:
    """Validate a raw mapping into a World (mission loaded relative to ``base_dir``).

    Raises
    ------
    ConfigError
        Any key is wrong (the message names it), or the mission derived
        from the truth is invalid (e.g. the home breaks the camera's FOV).
    """
    wf = decode_mapping(raw, WorldFile, source)
    check_mavlink(source, "mavlink.url", wf.mavlink.url)
    check_zenoh(source, "zenoh.listen", wf.zenoh.listen, listen=True)
    check_zenoh(source, "zenoh.connect", wf.zenoh.connect, listen=False)
    home = _vector(wf.home, None, source, "home")
    dim = home.shape[0]
    start = _vector(wf.start, dim, source, "start")
    vel = (
        _vector(wf.start_velocity, dim, source, "start_velocity")
        if wf.start_velocity is not None
        else np.zeros(dim)
    )
    if len(wf.landmarks) < 2:
        fail(source, "landmarks", f"at least 2 landmarks are needed, got {len(wf.landmarks)}")
    ids = tuple(wf.landmarks)
    lms = np.vstack([_vector(wf.landmarks[i], dim, source, f"landmarks.{i}") for i in ids])
    if len(wf.vehicle.wind) != 3:
        fail(source, "vehicle.wind", f"expected 3 numbers, got {len(wf.vehicle.wind)}")
    if len(wf.vehicle.position_report_offset_m) != 3:
        fail(source, "vehicle.position_report_offset_m", "expected 3 numbers")
    for key in ("velocity_bias_m_s", "accel_offset_m_s2"):
        value = getattr(wf.vehicle, key)
        if isinstance(value, list) and (len(value) != 3 or not all(map(math.isfinite, value))):
            fail(source, f"vehicle.{key}", "expected a magnitude or 3 finite numbers")
    if len(wf.autopilot.origin) != 3 or not -90.0 <= wf.autopilot.origin[0] <= 90.0:
        fail(source, "autopilot.origin", "expected [latitude deg, longitude deg, altitude m]")
    if wf.vehicle.model == "unicycle" and dim != 2:
        fail(source, "vehicle.model", "the unicycle model needs a planar (2-D) world")
    dist = np.linalg.norm(lms - home, axis=1)
    if np.any(dist < 1e-6):
        fail(source, "home", "home coincides with a landmark; its bearing is undefined")
    for fault in wf.faults:
        if fault.kind == "reposition" and (fault.position is None or len(fault.position) != dim
                                           or not all(map(math.isfinite, fault.position))):
            fail(source, "faults.position", f"reposition needs {dim} finite numbers (NED m)")
        if fault.kind == "occlude" and fault.landmark not in ids:
            fail(source, "faults.landmark", f"occlude needs a landmark id of this world, got "
                 f"{fault.landmark!r}")
    if dim == 3 and wf.start[2] > 0.0:
        fail(source, "start", "start is below the ground (NED z must be <= 0)")
    half_fov = 0.5 * math.radians(wf.camera.fov_deg)
    for key, where in (("home", home), ("start", start)):
        worst, lid = cone_offset(where, lms, ids)
        if worst >= half_fov:
            fail(source, key, f"landmark {lid} is {math.degrees(worst):.1f} deg from the mean "
                 f"bearing at {key}, outside the camera cone (half angle "
                 f"{math.degrees(half_fov):.1f} deg) that the gimbal rule centres there")
    try:
        mission_path = (base_dir / wf.mission).resolve() if wf.mission else DEFAULT_MISSION
        mission_raw = read_yaml(mission_path)
    except (ConfigError, ValueError, OSError) as exc:  # missing, unreadable, a NUL byte
        fail(source, "mission", str(exc))
    mission_raw.update(mission_overrides(ids, bearings_from(home, lms), wf.camera.fov_deg))
    try:
        mission = build_mission(mission_raw, str(mission_path))
    except ValueError as exc:
        fail(source, "mission", f"the mission implied by this world is invalid: {exc}")
    return World(
        file=wf,
        source=source,
        dim=dim,
        landmark_ids=ids,
        landmarks_m=lms,
        home_m=home,
        start_m=start,
        start_velocity_m_s=vel,
        mission=mission,
        mission_path=mission_path,
    )


def load_world(path: str | Path, overrides: dict[str, Any] | None = None) -> World:
    """Load and validate a world file; ``overrides`` replace top-level keys."""
    p = Path(path)
    raw = read_yaml(p)
    if overrides:
        raw = {**raw, **overrides}
    return build_world(raw, str(p), p.resolve().parent)
