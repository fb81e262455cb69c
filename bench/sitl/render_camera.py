"""``--camera render``: frames rendered from the SITL's truth, through ``homing detect``.

The whole chain a vehicle runs, with only the world simulated: at ``--rate-hz`` of the wall
clock the truth (ArduCopter SIM_STATE, PX4 HIL_STATE_QUATERNION, :mod:`bench.sitl.truth`),
extrapolated with its velocity to the capture instant, gives the camera position; the
camera attitude is a simulated gimbal's (:func:`aim_pose`: roll-free, aimed at the mean true
bearing of the landmarks, the axis the bearing-level camera of :mod:`bench.sitl.camera`
uses, so the two chains see the same cone; its yaw slews at most
:data:`GIMBAL_YAW_RATE_DEG_S`, :func:`slew_yaw`); the project's renderer
(:class:`sim.camera.render.MarkerRenderer`: markers of ``camera.render`` flat on the ground
at the landmarks, textured ground, noise, motion blur from the velocity and the gimbal's
rate) draws the frame, which goes out as an image message (:mod:`companion.detect.image_codec`,
stamped with the capture time) on the Zenoh image key.

Neither SITL simulates a gimbal whose true attitude the bench can read: ArduCopter's servo
mount (``MNT1_TYPE 1``, ``SERVOn_FUNCTION`` 6/7/8, ``Tools/autotest/default_params/
copter-gimbal.parm``) only reports the body-frame angles it demands
(``AP_Mount_Servo::get_attitude_quaternion``, "no feedback from gimbal"), and PX4 SIH has no
gimbal. So the bench is the gimbal device: :class:`GimbalDevice` sends a 1 Hz HEARTBEAT
(MAV_TYPE_GIMBAL, component 154) and, with each frame, GIMBAL_DEVICE_ATTITUDE_STATUS (pitch and
yaw in the earth frame, the capture time on its boot clock) on the detector's own MAVLink
endpoint, as a MAVLink gimbal does. ``homing detect`` (a separate process,
:class:`DetectProcess`) reads that stream (``attitude.source: gimbal``), detects the markers and
publishes the bearings ``homing fly`` flies on. The companion's own gimbal commands still go
to the autopilot, which refuses them, as with the bearing-level camera.

``--mount servo`` (ArduCopter): the autopilot's own servo gimbal (:mod:`bench.sitl.servo_mount`)
takes the companion's commands; the frame is rendered from the truth attitude composed with
the angles its servo pulses say (through a servo slew and latency model when asked,
:mod:`bench.sitl.servo_lag`), and ``homing detect`` reads ArduCopter's own
GIMBAL_DEVICE_ATTITUDE_STATUS and ATTITUDE on SERIAL2 (:data:`ARDUPILOT_ATTITUDE_URL`).
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from bench.sitl.camera import FrameRecord
from bench.sitl.detect_process import DetectProcess
from bench.sitl.servo_mount import ServoMountState
from bench.sitl.truth import TruthStore
from companion.core.control import gimbal_axis
from companion.core.measurement import bearings_from, in_cone
from companion.core.types import FloatArray
from companion.detect.geometry import q_ned_camera_from_gimbal, quat_from_euler, quat_multiply
from companion.detect.image_codec import encode_image
from companion.io.mavlink_transport import Transport, open_transport
from companion.protocol.bearing_codec import quaternion_from_matrix, quaternion_matrix
from companion.protocol.mavlink_codec import MavlinkCodec
from sim.camera.image_node import angular_velocity, camera_file_for, camera_rotation, render_setup
from sim.camera.render import CameraPose, MarkerRenderer
from sim.lockstep.metrics import fov_margin_deg
from sim.lockstep.world import World

log = logging.getLogger("sitl_flight")

GIMBAL_COMPONENT = 154  # MAV_COMP_ID_GIMBAL
MAV_TYPE_GIMBAL = 26
MAV_AUTOPILOT_INVALID = 8
FLAGS_EARTH_YAW = 16 | 64  # GIMBAL_DEVICE_FLAGS_YAW_LOCK | _YAW_IN_EARTH_FRAME
STALE_TRUTH_S = 0.5
GIMBAL_YAW_RATE_DEG_S = 180.0
"""The simulated gimbal's yaw slew limit (deg/s), a real gimbal motor's order of magnitude.
Aimed at the mean bearing, the yaw is atan2(east, north) of a nearly vertical axis over the
landmarks' centre (home, in the default scenario): passing a few centimetres off that vertical
at 1 m/s it would turn at over 1000 deg/s, the frame's motion blur (the rotation over the
exposure) smearing the markers out of the detector's reach; no gimbal turns that fast, and
near the vertical the yaw hardly moves the axis (:func:`slew_yaw`)."""
BODY_MOUNT_PITCH_DEG = -90.0
"""``--mount body``: the camera bolted to the airframe looking straight down."""
ARDUPILOT_ATTITUDE_URL = "tcp:127.0.0.1:5763"
"""``--mount body``: the detector's own link to ArduCopter SITL (SERIAL2, MAVLink2 by default)."""


@dataclass(frozen=True)
class AimPose:
    """The simulated gimbal at one instant: earth-frame pitch (up +) and yaw (rad), R_ned_cam,
    and the true unit bearings (NED) from the camera to every landmark."""

    pitch_rad: float
    yaw_rad: float
    r_ned_cam: FloatArray
    true_bearings: FloatArray


def aim_pose(position_m: FloatArray, landmarks_m: FloatArray) -> AimPose | None:
    """The roll-free camera at ``position_m`` (NED m) aimed at the mean true bearing.

    The optical axis (camera +z, OpenCV: x right, y down) is the normalised mean of the unit
    bearings to ``landmarks_m``; pitch = asin(-axis_down), yaw = atan2(east, north). None when
    the mean is undefined (the landmarks all around, or the camera on one).
    """
    true_b = bearings_from(np.asarray(position_m, dtype=np.float64), landmarks_m)
    axis = gimbal_axis(true_b)
    if axis is None:
        return None
    pitch = math.asin(max(-1.0, min(1.0, -float(axis[2]))))
    yaw = math.atan2(float(axis[1]), float(axis[0]))
    return AimPose(pitch, yaw, camera_rotation(pitch, yaw), true_b)


def slew_yaw(previous_rad: float, target_rad: float, dt_s: float,
             max_rate_rad_s: float = math.radians(GIMBAL_YAW_RATE_DEG_S)) -> float:
    """The gimbal's yaw (rad, in (-pi, pi]) ``dt_s`` (s) after ``previous_rad``, turning the
    shorter way toward ``target_rad`` at most ``max_rate_rad_s``. The axis then points at
    pitch p and the lagging yaw: at most 2 cos(p) rad from the aim, so the lag only shows near
    the vertical, where cos(p) is small (p is never held back)."""
    err = math.remainder(target_rad - previous_rad, math.tau)
    step = max(-max_rate_rad_s * dt_s, min(max_rate_rad_s * dt_s, err))
    return math.remainder(previous_rad + step, math.tau)


def body_mount_rotation(q_ned_body: FloatArray, q_body_mount: FloatArray) -> FloatArray:
    """R_ned_cam of a camera fixed to the airframe: the body attitude [w, x, y, z] (FRD -> NED)
    composed with the mount's (FRD angles, the camera looking along the mount's x axis), the
    composition ``homing detect`` makes for ``mount: {frame: body}``."""
    q = quat_multiply(np.asarray(q_ned_body, dtype=np.float64) / np.linalg.norm(q_ned_body),
                      q_body_mount)
    return quaternion_matrix(q_ned_camera_from_gimbal(q))


def capture_position(position_m: FloatArray, velocity_m_s: FloatArray, truth_t_s: float,
                     now_s: float) -> FloatArray:
    """The truth extrapolated with its velocity to ``now_s`` (at most 0.1 s ahead)."""
    dt = min(max(now_s - truth_t_s, 0.0), 0.1)
    out: FloatArray = np.asarray(position_m, dtype=np.float64) + np.asarray(velocity_m_s) * dt
    return out


class GimbalDevice:
    """The simulated gimbal's MAVLink side: HEARTBEAT at 1 Hz, attitude on demand (module doc).

    ``url`` is the detector's endpoint seen from here (``udpout:127.0.0.1:PORT``). The boot
    clock starts at construction, on the UNIX clock the capture stamps use.
    """

    def __init__(self, url: str, transport: Transport | None = None) -> None:
        self.transport = transport if transport is not None else open_transport(url)
        self.codec = MavlinkCodec(1, GIMBAL_COMPONENT)
        self.boot_unix_s = time.time()
        self._next_heartbeat = 0.0
        self.sent = 0

    def boot_ms(self, t_unix_s: float) -> int:
        """``t_unix_s`` on this device's boot clock (ms)."""
        return max(0, round(1000.0 * (t_unix_s - self.boot_unix_s)))

    def send(self, t_unix_s: float, pitch_rad: float, yaw_rad: float) -> None:
        """GIMBAL_DEVICE_ATTITUDE_STATUS for ``t_unix_s`` (and the heartbeat when due)."""
        mono = time.monotonic()
        for _ in self.transport.recv(mono):  # the detector's interval requests: not needed
            pass
        if mono >= self._next_heartbeat:
            self._next_heartbeat = mono + 1.0
            self.transport.send(self.codec.heartbeat(MAV_TYPE_GIMBAL, MAV_AUTOPILOT_INVALID,
                                                     0, 0, 4), mono)
        self.transport.send(self.codec.gimbal_device_attitude_status(
            self.boot_ms(t_unix_s), pitch_rad, yaw_rad, FLAGS_EARTH_YAW), mono)
        self.sent += 1

    def close(self) -> None:
        self.transport.close()


class RenderFeed:
    """Frames from the truth at ``rate_hz`` through the renderer, on Zenoh (module docstring).

    Same counters as :class:`bench.sitl.camera.CameraFeed` (``frames``, ``published``,
    ``stale``, ``errors``) so :mod:`bench.sitl.measure` reads either; ``render_s`` is the
    render + encode CPU-time spent in this thread (s).
    """

    def __init__(self, world: World, truth: TruthStore, put: Callable[[bytes], None],
                 gimbal: GimbalDevice | None, rate_hz: float, seed: int, *, start: bool = True,
                 mount: str = "gimbal", servo: ServoMountState | None = None) -> None:
        self.setup = render_setup(world)
        cfg = self.setup.config
        self.renderer = MarkerRenderer(self.setup.camera, self.setup.plates, cfg.dictionary,
                                       np.random.default_rng(seed), noise_grey=cfg.noise_grey,
                                       background=cfg.background)
        self.landmarks_m = np.asarray(world.landmarks_m, dtype=np.float64)
        self.fov_rad = math.radians(world.camera.fov_deg)
        self.exposure_s = cfg.exposure_ms / 1000.0
        self.truth, self.put, self.gimbal = truth, put, gimbal
        self.period_s = 1.0 / rate_hz
        self.mount, self.servo = mount, servo
        self.q_body_mount = quat_from_euler(0.0, math.radians(BODY_MOUNT_PITCH_DEG), 0.0)
        self.frames: list[FrameRecord] = []
        self.stale = self.published = self.errors = 0
        self.render_s = 0.0
        self._seq = 0
        self._prev: tuple[float, FloatArray] | None = None
        self._yaw: tuple[float, float] | None = None
        """The simulated gimbal's last (UNIX s, yaw rad)."""
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="render", daemon=True)
        if start:  # False: the caller calls frame() itself (tests)
            self._thread.start()

    def frame(self, now: float) -> bytes | None:
        """Render the frame captured at ``now`` (UNIX s) and send the gimbal's attitude; None
        without a fresh truth or an aim."""
        truth = self.truth.latest()
        if truth is None or now - truth.t_s > STALE_TRUTH_S:
            self.stale += 1
            return None
        pos = capture_position(truth.position_m, truth.velocity_m_s, truth.t_s, now)
        aim = aim_pose(pos, self.landmarks_m)
        if aim is None:
            return None
        if self.mount == "body":  # the airframe's true attitude, no gimbal
            if truth.q_ned_body is None:
                self.stale += 1
                return None
            aim = AimPose(math.nan, math.nan, body_mount_rotation(truth.q_ned_body, self.q_body_mount),
                          aim.true_bearings)
        elif self.mount == "servo" and self.servo is not None:  # the autopilot's mount
            self.servo.point(now, aim.pitch_rad, aim.yaw_rad)
            r_cam = (self.servo.true_rotation(truth.q_ned_body, now) if truth.q_ned_body is not None
                     else None)
            if r_cam is None:
                self.stale += 1
                return None
            seen = aim.true_bearings[in_cone(aim.true_bearings, r_cam[:, 2], self.fov_rad)]
            self.servo.attitude_error_deg(r_cam, truth.q_ned_body, now, seen)
            aim = AimPose(math.nan, math.nan, r_cam, aim.true_bearings)
        elif self.gimbal is not None:
            if self._yaw is not None:  # the simulated gimbal's yaw slews (GIMBAL_YAW_RATE_DEG_S)
                yaw = slew_yaw(self._yaw[1], aim.yaw_rad, max(0.0, now - self._yaw[0]))
                aim = AimPose(aim.pitch_rad, yaw, camera_rotation(aim.pitch_rad, yaw), aim.true_bearings)
            self._yaw = (now, aim.yaw_rad)
            self.gimbal.send(now, aim.pitch_rad, aim.yaw_rad)
        prev, self._prev = self._prev, (now, aim.r_ned_cam)
        omega = angular_velocity(prev[1], aim.r_ned_cam, now - prev[0]) if prev else np.zeros(3)
        c0 = time.process_time()
        image = self.renderer.render(CameraPose(pos, aim.r_ned_cam, truth.velocity_m_s, omega),
                                     self.exposure_s)
        self._seq += 1
        cfg = self.setup.config
        payload = encode_image(image, now, seq=self._seq, encoding=cfg.encoding,
                               jpeg_quality=cfg.jpeg_quality,
                               q_ned_camera=quaternion_from_matrix(aim.r_ned_cam), position_m=pos)
        self.render_s += time.process_time() - c0
        axis = aim.r_ned_cam[:, 2]
        inside = in_cone(aim.true_bearings, axis, self.fov_rad)
        with self._lock:
            self.frames.append(FrameRecord(now, fov_margin_deg(aim.true_bearings, self.fov_rad),
                                           not bool(inside.all()), int(inside.sum())))
        return payload

    def _run(self) -> None:
        next_t = time.time()
        while not self._stop.is_set():
            now = time.time()
            if now >= next_t:
                next_t = max(next_t + self.period_s, now)
                try:
                    payload = self.frame(now)
                    if payload is not None:
                        self.put(payload)
                        self.published += 1
                except Exception as exc:  # a Zenoh or socket hiccup costs one frame, not the run
                    self.errors += 1
                    if self.errors == 1:
                        log.warning("render feed: %s", exc)
            time.sleep(min(0.005, max(0.0, next_t - time.time())))

    def frame_records(self) -> list[FrameRecord]:
        """Every frame rendered so far."""
        with self._lock:
            return list(self.frames)

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)
        if self.gimbal is not None:
            self.gimbal.close()


def write_camera_file(world: World, path: Path, *, bench_zenoh_port: int, detect_zenoh_port: int,
                      gimbal_port: int, bearings_key: str, rate_hz: float,
                      mount: str = "gimbal", gimbal_frame: str = "body",
                      attitude_sigma_deg: float = 0.0,
                      servo_model: tuple[float, float] | None = None) -> dict[str, Any]:
    """The detector's camera file: the renderer's exact intrinsics and markers, frames from the
    bench's Zenoh image key, bearings on ``bearings_key``, listening on ``detect_zenoh_port``
    (the companion connects there). The attitude: ``gimbal``, the bench's gimbal on
    ``udpin:127.0.0.1:gimbal_port``; ``body``, a camera fixed to the airframe looking down,
    composed with ATTITUDE from ArduCopter's SERIAL2 (:data:`ARDUPILOT_ATTITUDE_URL`);
    ``servo``, ArduCopter's own GIMBAL_DEVICE_ATTITUDE_STATUS (and ATTITUDE) on SERIAL2, read
    with ``attitude.gimbal_frame: gimbal_frame`` and ``attitude.sigma_deg:
    attitude_sigma_deg`` (the report's uncertainty, added to each bearing's sigma) and, with
    ``servo_model`` (slew deg/s, inf: instant; delay ms), ``attitude.servo_slew_deg_s`` /
    ``servo_delay_ms`` (the report through the servos' model)."""
    key = render_setup(world).config.image_key
    body = mount == "body"
    cam = camera_file_for(world, source=f"zenoh:{key}",
                          mavlink_url=ARDUPILOT_ATTITUDE_URL if mount in ("body", "servo")
                          else f"udpin:127.0.0.1:{gimbal_port}",
                          zenoh={"mode": "peer", "connect": [f"tcp/127.0.0.1:{bench_zenoh_port}"],
                                 "listen": [f"tcp/127.0.0.1:{detect_zenoh_port}"],
                                 "bearings_key": bearings_key},
                          attitude_source="mount" if body else "gimbal")
    if body:
        cam["mount"] = {"frame": "body", "roll_deg": 0.0, "pitch_deg": BODY_MOUNT_PITCH_DEG,
                        "yaw_deg": 0.0}
    else:
        cam["attitude"]["request_hz"] = float(rate_hz)
    if mount == "servo":
        cam["attitude"]["gimbal_frame"] = gimbal_frame
        cam["attitude"]["sigma_deg"] = float(attitude_sigma_deg)
        if servo_model is not None:
            slew, delay_ms = servo_model
            cam["attitude"]["servo_slew_deg_s"] = None if math.isinf(slew) else float(slew)
            cam["attitude"]["servo_delay_ms"] = float(delay_ms)
    path.write_text(yaml.safe_dump(cam, sort_keys=False), encoding="utf-8")
    return cam


def add_detect_endpoint(mission: dict[str, Any]) -> tuple[int, int]:
    """Free loopback ports for the detector's Zenoh listener and its gimbal endpoint; the
    mission (as written) is made to connect to the detector too. Returns (zenoh, gimbal)."""
    import socket  # noqa: PLC0415

    from sim.demo import free_port  # noqa: PLC0415

    zen, gimbal = free_port(socket.SOCK_STREAM), free_port(socket.SOCK_DGRAM)
    mission["zenoh"] = {**mission["zenoh"],
                        "connect": [*mission["zenoh"]["connect"], f"tcp/127.0.0.1:{zen}"]}
    return zen, gimbal


def start_render_chain(run: Any, bus: Any, stack: contextlib.ExitStack, bench_zenoh_port: int,
                       timeout_s: float = 40.0) -> RenderFeed:
    """The frames, the gimbal and ``homing detect``, up before the companion starts: returns
    once the detector has published a frame with a marker (SetupError after ``timeout_s``).
    Every stop is registered on ``stack``."""
    from bench.sitl.errors import SetupError  # noqa: PLC0415

    args, world, files = run.args, run.world, run.files
    out = Path(files["out"])
    detect_zen, gimbal_port = args.detect_ports
    zenoh = args.mission_in_force.zenoh
    camera_file = out / "camera.yaml"
    cam = write_camera_file(world, camera_file, bench_zenoh_port=bench_zenoh_port,
                            detect_zenoh_port=detect_zen, gimbal_port=gimbal_port,
                            bearings_key=zenoh.bearings_key,
                            rate_hz=getattr(args, "attitude_hz", None) or args.rate_hz,
                            mount=args.mount, gimbal_frame=getattr(args, "gimbal_frame", "body"),
                            attitude_sigma_deg=getattr(args, "attitude_sigma_deg", 0.0),
                            servo_model=getattr(args, "detect_servo", None))
    files.update(camera_file=str(camera_file), detect_json=str(out / "detect.json"),
                 detect_stderr=str(out / "detect.stderr.txt"))
    detect = DetectProcess(camera_file, out / "detect.json", out / "detect.stderr.txt")
    run.detect = detect
    stack.callback(detect.stop)
    bus.subscribe(cam["zenoh"].get("status_key", "homing/detect/status"), detect.on_status)
    key = render_setup(world).config.image_key
    gimbal = GimbalDevice(f"udpout:127.0.0.1:{gimbal_port}") if args.mount == "gimbal" else None
    feed = RenderFeed(world, run.truth, lambda payload: bus.put(key, payload), gimbal,
                      args.rate_hz, args.seed, mount=args.mount, servo=getattr(run, "servo", None))
    stack.callback(feed.close)
    if not detect.wait_publishing(timeout_s):
        raise SetupError(f"homing detect published no marker within {timeout_s:g} s "
                         f"(exit {detect.proc.poll()}; see {files['detect_stderr']})")
    st = detect.latest() or {}
    log.info("homing detect up: %s frames, %s published, detections %s", st.get("frames"),
             st.get("published"), st.get("detections"))
    return feed


def chain_summary(run: Any) -> dict[str, Any]:
    """The detector's figures over the homing phase (:meth:`DetectProcess.summary`) and the
    renderer's CPU per frame (render + encode, ms)."""
    out: dict[str, Any] = run.detect.summary(run.statuses.first(lambda s: s.state == "HOMING"),
                                             run.homing_end_s)
    feed = run.camera
    if isinstance(feed, RenderFeed) and feed.published:
        out["render_ms_per_frame"] = round(1000.0 * feed.render_s / feed.published, 2)
    if isinstance(feed, RenderFeed) and feed.servo is not None:
        out["servo_mount"] = feed.servo.summary()
    return out
