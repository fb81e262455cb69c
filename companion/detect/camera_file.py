"""The camera file of ``homing detect CAMERA.yaml`` -> typed, validated :class:`CameraSetup`.

Decoded with msgspec like the mission file (:mod:`companion.config`): unknown keys
are errors, every error is one line naming the file, the key and the reason::

    source: /dev/video0               # a V4L2 device, a device index (0), a video file, an
                                      # rtsp:// URL, a GStreamer pipeline ending in appsink,
                                      # or zenoh:KEY (the simulator's image key)
    source_latency_ms: 0              # live sources without a driver timestamp: capture =
                                      # read time - this
    realtime: true                    # video files: play at their frame rate (false: as fast
                                      # as frames decode)
    calibration:                      # a file (OpenCV FileStorage or ROS camera_info) ...
      file: calib.yaml                # relative to this file
      format: auto                    # auto | opencv | ros
      model: null                     # force pinhole | fisheye (FileStorage files without
                                      # fisheye_model)
    # ... or inline: {model: pinhole, width: 640, height: 480,
    #                 camera_matrix: [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], dist_coeffs: [...]}
    markers:
      dictionary: apriltag_36h11
      size_m: 0.5                     # printed black-square edge (for the record: a bearing
                                      # needs no size)
      refine: contour                 # contour | subpix | apriltag | none (each done in an
                                      # undistorted patch around the marker)
      ids: {0: A, 1: B, 2: C}         # marker id -> landmark id (the mission's landmarks)
      min_corner_sigma_px: 0.1
    attitude:
      source: gimbal                  # gimbal | mount | frame (simulator truth, tests only)
      mavlink_url: udpin:127.0.0.1:14560   # a second autopilot endpoint or a router port
      fallback: none                  # mount: use the fixed mount while the gimbal is silent
      max_age_s: 0.2                  # attitude further than this from the capture time: none
      sigma_deg: 0.0                  # attitude uncertainty, added to each sigma_deg
      request_hz: 50                  # GIMBAL_DEVICE_ATTITUDE_STATUS / ATTITUDE rate asked for
      gimbal_frame: horizon           # body: the gimbal's angles are relative to the airframe
                                      # (ArduPilot's servo mount), composed with ATTITUDE
      servo_slew_deg_s: null          # body frame, a servo gimbal without feedback: the
                                      # report is the demanded angles and the servos turn at
                                      # most this fast (deg/s; null: at once)
      servo_delay_ms: 0               # ... and start this long after the demand changes (ms)
    mount: {frame: body, roll_deg: 0, pitch_deg: -90, yaw_deg: 0}   # camera FRD angles
    publish_frame: camera             # camera (with q_ned_camera) | ned
    zenoh:
      mode: peer
      connect: [tcp/127.0.0.1:7447]
      listen: []
      bearings_key: homing/bearings
      tls: {ca: ca.pem, cert: camera.pem, key: camera.key}   # optional (docs/security.md)
      auth: {user: camera, password: ...}                     # optional
      status_key: homing/detect/status
      status_hz: 2
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec

from companion.config import ZenohAuth, ZenohConfig, ZenohTls
from companion.detect.attitude import AttitudeConfig
from companion.detect.calibration import load_calibration, make_calibration
from companion.detect.geometry import Calibration, Model, quat_from_euler
from companion.detect.markers import DICTIONARIES, Refine
from companion.detect.servo_model import ServoDynamics
from companion.errors import ConfigError
from companion.filedecode import decode_mapping, fail, one_line, read_yaml

Positive = Annotated[float, msgspec.Meta(gt=0)]
NonNegative = Annotated[float, msgspec.Meta(ge=0)]
MAX_IMAGE_PX = 100_000
"""Largest image side accepted, pixels."""


class CalibrationSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    file: str | None = None
    format: Literal["auto", "opencv", "ros"] = "auto"
    model: Model | None = None
    # Bounded: a width of 10**400 pixels overflowed the float conversion of the geometry.
    width: Annotated[int, msgspec.Meta(gt=0, le=MAX_IMAGE_PX)] | None = None
    height: Annotated[int, msgspec.Meta(gt=0, le=MAX_IMAGE_PX)] | None = None
    camera_matrix: list[list[float]] | None = None
    dist_coeffs: list[float] = msgspec.field(default_factory=list)


class MarkersSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    ids: dict[int, str]
    dictionary: str = "apriltag_36h11"
    size_m: Positive | None = None
    refine: Refine = "contour"
    min_corner_sigma_px: Positive = 0.1


class AttitudeSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    source: Literal["gimbal", "mount", "frame"] = "gimbal"
    mavlink_url: str | None = None
    fallback: Literal["mount", "none"] = "none"
    max_age_s: Positive = 0.2
    sigma_deg: NonNegative = 0.0
    request_hz: Annotated[float, msgspec.Meta(gt=0, le=200)] = 50.0
    signing_key_file: str | None = None
    gimbal_frame: Literal["horizon", "body"] = "horizon"
    servo_slew_deg_s: Positive | None = None
    servo_delay_ms: NonNegative = 0.0


class MountSpec(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    frame: Literal["body", "earth"] = "body"
    roll_deg: float = 0.0
    pitch_deg: float = -90.0
    yaw_deg: float = 0.0


class DetectZenoh(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    mode: Literal["peer", "client"] = "peer"
    connect: list[str] = msgspec.field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    listen: list[str] = msgspec.field(default_factory=list)
    bearings_key: str = "homing/bearings"
    status_key: str = "homing/detect/status"
    status_hz: Annotated[float, msgspec.Meta(gt=0, le=50)] = 2.0
    # Extension (issue 22, docs/security.md): the mission's tls and auth keys, this node's own
    # certificate / user (the companion's access_control names it, e.g. camera).
    tls: ZenohTls | None = None
    auth: ZenohAuth | None = None


class CameraFile(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The camera file exactly as written."""

    source: str
    calibration: CalibrationSpec
    markers: MarkersSpec
    source_latency_ms: NonNegative = 0.0
    realtime: bool = True
    attitude: AttitudeSpec = msgspec.field(default_factory=AttitudeSpec)
    mount: MountSpec | None = None
    publish_frame: Literal["camera", "ned"] = "camera"
    zenoh: DetectZenoh = msgspec.field(default_factory=DetectZenoh)


@dataclass(frozen=True, slots=True)
class CameraSetup:
    """A validated camera file with its calibration loaded and its attitude settings built."""

    file: CameraFile
    source: str
    calibration: Calibration
    marker_ids: dict[int, str]
    attitude: AttitudeConfig

    @property
    def zenoh(self) -> ZenohConfig:
        """The Zenoh session settings in the companion's type (status key is detect's)."""
        z = self.file.zenoh
        return ZenohConfig(mode=z.mode, connect=list(z.connect), listen=list(z.listen),
                           bearings_key=z.bearings_key, status_key=z.status_key,
                           tls=z.tls, auth=z.auth)


def _calibration(spec: CalibrationSpec, base: Path, source: str) -> Calibration:
    inline = spec.camera_matrix is not None
    if spec.file is not None and inline:
        fail(source, "calibration", "give either file or an inline camera_matrix, not both")
    if spec.file is not None:
        path = Path(spec.file)
        path = path if path.is_absolute() else base / path
        return load_calibration(path, spec.format, spec.model)
    if not inline:
        fail(source, "calibration", "needs file: PATH or an inline camera_matrix")
    if spec.width is None or spec.height is None:
        fail(source, "calibration", "an inline calibration needs width and height")
    return make_calibration(spec.model or "pinhole", spec.width, spec.height,
                            spec.camera_matrix, spec.dist_coeffs, f"{source}: calibration")


def build_camera(raw: dict[str, Any], source: str, base_dir: Path) -> CameraSetup:
    """Validate a camera mapping (see the module docstring).

    Raises
    ------
    ConfigError
        Any key wrong, an unknown dictionary, a marker id out of the dictionary, two
        markers on one landmark, a calibration that does not load, or an attitude source
        without what it needs (a MAVLink endpoint, a mount).
    """
    cf = decode_mapping(raw, CameraFile, source)
    if not cf.source.strip():
        fail(source, "source", "must name a camera, a file, a pipeline or zenoh:KEY")
    m = cf.markers
    if m.dictionary not in DICTIONARIES:
        fail(source, "markers.dictionary",
             f"{m.dictionary!r} unknown (use one of {', '.join(DICTIONARIES)})")
    if not m.ids:
        fail(source, "markers.ids", "map at least one marker id to a landmark id")
    from companion.detect.markers import dictionary  # noqa: PLC0415 (cv2 object)

    count = int(dictionary(m.dictionary).bytesList.shape[0])
    for mid, lid in m.ids.items():
        if not 0 <= mid < count:
            fail(source, f"markers.ids.{mid}", f"{m.dictionary} has ids 0..{count - 1}")
        if not lid:
            fail(source, f"markers.ids.{mid}", "landmark id must be a non-empty string")
    lids = list(m.ids.values())
    dup = sorted({x for x in lids if lids.count(x) > 1})
    if dup:
        fail(source, "markers.ids", f"landmark(s) {', '.join(dup)} mapped from two markers")
    a = cf.attitude
    needs_link = a.source == "gimbal" or (
        cf.mount is not None and cf.mount.frame == "body"
        and (a.source == "mount" or a.fallback == "mount"))
    if needs_link and a.mavlink_url is None:
        what = "gimbal" if a.source == "gimbal" else "vehicle (mount frame: body)"
        fail(source, "attitude.mavlink_url", f"attitude from the {what} needs a MAVLink endpoint")
    if (a.source == "mount" or a.fallback == "mount") and cf.mount is None:
        fail(source, "mount", "attitude from the mount needs a mount: {frame, roll_deg, "
             "pitch_deg, yaw_deg}")
    servo = _servo_dynamics(a, source)
    q_mount = None
    if cf.mount is not None:
        mt = cf.mount
        if not all(math.isfinite(x) for x in (mt.roll_deg, mt.pitch_deg, mt.yaw_deg)):
            fail(source, "mount", "angles must be finite")
        q_mount = quat_from_euler(math.radians(mt.roll_deg), math.radians(mt.pitch_deg),
                                  math.radians(mt.yaw_deg))
    calib = _calibration(cf.calibration, base_dir, source)
    return CameraSetup(
        file=cf, source=source, calibration=calib, marker_ids=dict(m.ids),
        attitude=AttitudeConfig(source=a.source, fallback=a.fallback, max_age_s=a.max_age_s,
                                q_mount=q_mount,
                                mount_frame=cf.mount.frame if cf.mount else "body",
                                gimbal_frame=a.gimbal_frame, servo=servo),
    )


def _servo_dynamics(a: AttitudeSpec, source: str) -> ServoDynamics | None:
    """The servo model of ``attitude.servo_slew_deg_s`` / ``servo_delay_ms`` (None: off, the
    default); only for a body-frame gimbal report, the servos' demanded angles."""
    if a.servo_slew_deg_s is None and a.servo_delay_ms == 0.0:
        return None
    key = "attitude.servo_slew_deg_s" if a.servo_slew_deg_s is not None else "attitude.servo_delay_ms"
    if a.source != "gimbal" or a.gimbal_frame != "body":
        fail(source, key, "the servo model needs source: gimbal and gimbal_frame: body (a report "
             "of the servos' demanded angles relative to the airframe)")
    slew = a.servo_slew_deg_s if a.servo_slew_deg_s is not None else math.inf
    return ServoDynamics(slew_deg_s=slew, delay_s=a.servo_delay_ms / 1000.0)


def load_camera(path: str | Path) -> CameraSetup:
    """Load and validate a camera file (paths in it are relative to it)."""
    p = Path(path)
    try:
        return build_camera(read_yaml(p), str(p), p.resolve().parent)
    except ConfigError:
        raise
    except (ValueError, OverflowError) as exc:  # a msgspec or numpy complaint not caught above
        raise ConfigError(one_line(f"{p}: {exc}")) from None
