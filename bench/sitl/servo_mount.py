"""``--mount servo``: ArduCopter's own servo gimbal, commanded by the companion, read back from
its servo outputs.

What the autopilot does (ArduPilot 4.7.0-dev, the SITL build of docs/sitl.md):

- The mount is configured by parameters at launch (:func:`mount_params`), as
  ``Tools/autotest/default_params/copter-gimbal.parm`` does: ``MNT1_TYPE 1`` (Servo,
  ``AP_Mount.h`` ``Type::Servo``), ``SERVO5_FUNCTION 8`` (mount roll), ``SERVO6_FUNCTION 7``
  (mount tilt), ``SERVO7_FUNCTION 6`` (mount pan) (``SRV_Channel::k_mount_roll`` / ``_tilt`` /
  ``_pan``), the angle ranges ``MNT1_ROLL_MIN/MAX``, ``MNT1_PITCH_MIN/MAX``,
  ``MNT1_YAW_MIN/MAX`` (deg, ``AP_Mount_Params.cpp``) and the pulse ranges ``SERVOn_MIN/MAX``
  (us, ``SRV_Channel.cpp``: range 800-2200). ``MNT1_TYPE`` is ``@RebootRequired`` and the
  launcher starts the SITL with ``-w`` (a wiped eeprom), so :func:`configure` sets them on the
  GCS link and reboots the SITL (``MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN``; ``HAL_SITL_Class.cpp``
  drops ``-w`` from the re-exec'd command line, so they stay). No RC channel gets a mount
  option (copter-gimbal.parm's ``RC6_OPTION 213``): an RC input change would switch the mount
  to RC_TARGETING (``AP_Mount_Backend::set_rctargeting_on_rcinput_change``).
- MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW (the companion's, ``AP_Mount::
  handle_command_do_gimbal_manager_pitchyaw``) is ACCEPTED: earth-frame pitch and, with
  GIMBAL_MANAGER_FLAGS_YAW_LOCK, earth-frame yaw. ``AP_Mount_Servo::update_angle_outputs``
  turns them into body-frame servo angles with the autopilot's ESTIMATE: pan = yaw -
  AHRS yaw (limited to the yaw range), and, the servo mount needing stabilisation, roll and
  pitch minus the AHRS lean rotated into the pan axis. ``SRV_Channels::move_servo`` writes
  each angle (truncated to 0.1 deg) as a pulse ``SERVOn_MIN + v (SERVOn_MAX - SERVOn_MIN)``,
  v = (angle - ANGLE_MIN) / (ANGLE_MAX - ANGLE_MIN) clamped to [0, 1] (``1 - v`` when
  ``SERVOn_REVERSED``), truncated to a whole microsecond; ``SERVOn_TRIM`` plays no part.
- It reports the same demanded angles (``AP_Mount_Servo::get_attitude_quaternion``, "no
  feedback from gimbal") in GIMBAL_DEVICE_ATTITUDE_STATUS (and MOUNT_STATUS), flags 60 or 44
  (ROLL_LOCK | PITCH_LOCK | YAW_IN_VEHICLE_FRAME, YAW_LOCK when yaw-locked), delta_yaw NaN.
  The flags say roll and pitch are horizon-referenced; for this mount they are the body-frame
  servo angles, so a reader that follows the MAVLink definition (``homing detect``,
  :mod:`companion.detect.attitude`) is wrong by the vehicle's lean while it leans. That, the
  estimate-vs-truth difference and the pulse quantisation are the errors a vehicle with this
  mount sees; the bench measures the total (:meth:`ServoMountState.attitude_error_deg`).

The camera's TRUE attitude (the renderer's): SITL has no servo dynamics, so by default a servo
is where its pulse says (:meth:`ServoAxis.angle_deg`, the inverse of ``move_servo``); with
``--servo-slew-deg-s`` / ``--servo-delay-ms`` it follows its pulse through
:class:`bench.sitl.servo_lag.ServoLag` (:attr:`ServoMountState.lag`) while the report stays the
demanded angles. Every frame's true and reported camera is recorded
(:attr:`ServoMountState.frames`, :mod:`bench.sitl.servo_record`). The gimbal's
chain is pan on the airframe, tilt on the pan, roll on the tilt, the order ArduPilot's own
report (``from_euler(roll, pitch, yaw)``) and its lean correction assume, so
``R_ned_gimbal = R(q_true_body) Rz(pan) Ry(tilt) Rx(roll)`` with the SITL's truth attitude
(SIM_STATE), :func:`camera_rotation`.

Before the companion flies, the pilot points the camera at the landmarks with the same
command (:meth:`ServoMountState.point`, from the GCS link): ``homing detect`` must see a marker
before the companion starts. Once the companion homes, only the companion commands it.
"""

from __future__ import annotations

import contextlib
import io
import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from bench.sitl.errors import SetupError
from bench.sitl.servo_lag import ServoDynamics, ServoLag
from bench.sitl.servo_record import ServoFrames
from companion.core.types import FloatArray
from companion.detect.geometry import (
    q_ned_camera_from_gimbal,
    quat_from_euler,
    quat_multiply,
    quat_yaw,
    yaw_of,
)
from companion.detect.servo_model import servo_angles
from companion.protocol.bearing_codec import quaternion_matrix

GIMBAL_MANAGER_FLAGS_YAW_LOCK = 16
MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW = 1000
MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN = 246
STREAM_HZ = 30.0
"""The rate the bench asks for SERVO_OUTPUT_RAW, the gimbal report and ATTITUDE at (Hz)."""
POINT_EVERY_S = 0.5
"""How often the pilot re-sends its aim before the companion takes over (s)."""


@dataclass(frozen=True)
class ServoAxis:
    """One servo of the mount: SERVO``channel`` with ``function``, its pulse range (us) and the
    mount's angle range for that axis (deg, MNT1_<AXIS>_MIN/MAX)."""

    channel: int
    function: int
    pwm_min: int
    pwm_max: int
    angle_min_deg: float
    angle_max_deg: float
    reversed: bool = False

    def angle_deg(self, pwm: int) -> float:
        """The servo's angle (deg) for a pulse of ``pwm`` us: the inverse of
        ``SRV_Channels::move_servo`` (module docstring); pulses outside the range are clamped."""
        v = (min(max(pwm, self.pwm_min), self.pwm_max) - self.pwm_min) / (self.pwm_max - self.pwm_min)
        if self.reversed:
            v = 1.0 - v
        return self.angle_min_deg + v * (self.angle_max_deg - self.angle_min_deg)

    def step_deg(self) -> float:
        """One microsecond of pulse, in degrees (the quantisation of this axis)."""
        return (self.angle_max_deg - self.angle_min_deg) / (self.pwm_max - self.pwm_min)


@dataclass(frozen=True)
class ServoMount:
    """The three servos (roll, tilt, pan) of MNT1."""

    roll: ServoAxis
    tilt: ServoAxis
    pan: ServoAxis

    def angles_rad(self, pwm_by_channel: dict[int, int]) -> tuple[float, float, float]:
        """(roll, tilt, pan) in rad from the pulses of SERVO_OUTPUT_RAW (channel -> us)."""
        return tuple(math.radians(a.angle_deg(pwm_by_channel[a.channel]))  # type: ignore[return-value]
                     for a in (self.roll, self.tilt, self.pan))


MOUNT = ServoMount(
    roll=ServoAxis(5, 8, 800, 2200, -30.0, 30.0),
    tilt=ServoAxis(6, 7, 800, 2200, -90.0, 20.0),
    pan=ServoAxis(7, 6, 800, 2200, -180.0, 180.0),
)
"""The mount flown: copter-gimbal.parm's channels, the widest pulse range the parameters allow
(800-2200 us: 0.26 deg/us of pan, 0.079 deg/us of tilt, 0.043 deg/us of roll), the default
pitch range (-90 to 20 deg) and a pan all the way round (the aim's yaw is anywhere)."""


def mount_params(mount: ServoMount = MOUNT) -> dict[str, float]:
    """The parameters that make ``mount`` ArduCopter's MNT1 (names from ``AP_Mount_Params.cpp``
    and ``SRV_Channel.cpp``)."""
    out: dict[str, float] = {"MNT1_TYPE": 1}
    for axis, a in (("ROLL", mount.roll), ("PITCH", mount.tilt), ("YAW", mount.pan)):
        out[f"MNT1_{axis}_MIN"] = a.angle_min_deg
        out[f"MNT1_{axis}_MAX"] = a.angle_max_deg
        out[f"SERVO{a.channel}_FUNCTION"] = a.function
        out[f"SERVO{a.channel}_MIN"] = a.pwm_min
        out[f"SERVO{a.channel}_MAX"] = a.pwm_max
        out[f"SERVO{a.channel}_TRIM"] = (a.pwm_min + a.pwm_max) // 2
        out[f"SERVO{a.channel}_REVERSED"] = int(a.reversed)
    return out


def camera_rotation(q_ned_body: FloatArray, roll_rad: float, tilt_rad: float,
                    pan_rad: float) -> FloatArray:
    """R_ned_cam (OpenCV optical frame -> NED) of the camera on the mount: the airframe's
    attitude [w, x, y, z] (FRD -> NED) composed with pan, then tilt, then roll (module doc)."""
    q_body = np.asarray(q_ned_body, dtype=np.float64)
    q = quat_multiply(q_body / np.linalg.norm(q_body), quat_from_euler(roll_rad, tilt_rad, pan_rad))
    return quaternion_matrix(q_ned_camera_from_gimbal(q))


def reported_rotation(q_status: FloatArray, q_vehicle: FloatArray, gimbal_frame: str) -> FloatArray:
    """R_ned_cam as ``homing detect`` makes it from ArduCopter's report and ATTITUDE
    (``q_vehicle``, [w, x, y, z]): ``gimbal_frame`` ``horizon``, the MAVLink definition for
    these flags (roll and pitch from the horizon, yaw from the vehicle's heading: composed with
    ATTITUDE's yaw only); ``body``, the servo angles relative to the airframe, composed with the
    whole ATTITUDE."""
    q = np.asarray(q_status, dtype=np.float64)
    q = q / np.linalg.norm(q)
    qv = np.asarray(q_vehicle, dtype=np.float64)
    q = quat_multiply(qv if gimbal_frame == "body" else quat_yaw(yaw_of(qv)), q)
    return quaternion_matrix(q_ned_camera_from_gimbal(q))


def rotation_angle_deg(r_a: FloatArray, r_b: FloatArray) -> float:
    """The angle of the rotation between two rotation matrices (deg)."""
    c = (float(np.trace(r_a.T @ r_b)) - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


class ServoMountState:
    """The mount as the bench sees it on the GCS link: the newest SERVO_OUTPUT_RAW,
    GIMBAL_DEVICE_ATTITUDE_STATUS and ATTITUDE (fed by :meth:`tap`), the pilot's pointing, and
    the attitude errors measured at each frame."""

    def __init__(self, link: Any, mount: ServoMount = MOUNT, gimbal_frame: str = "body",
                 dynamics: ServoDynamics | None = None,
                 model: ServoDynamics | None = None, stream_hz: float = STREAM_HZ) -> None:
        self.link = link
        self.stream_hz = stream_hz
        self.mount = mount
        self.gimbal_frame = gimbal_frame
        self._lock = threading.Lock()
        self.dynamics = dynamics if dynamics is not None else ServoDynamics()
        self.lag = ServoLag(self.dynamics)
        """The servos' motion (:mod:`bench.sitl.servo_lag`), fed with the commanded angles."""
        self.model = ServoLag(model) if model is not None else None
        """``--detect-servo-model``: the detector's servo model run on the report here too, so
        the summary has its camera against the true one (``model_vs_true_deg``)."""
        self._model_roll = 0.0
        self.model_errors_deg: list[float] = []
        self.frames = ServoFrames()
        self.pwm: dict[int, int] | None = None
        self.pwm_t_s = -math.inf
        self.status_q: FloatArray | None = None
        self.status_flags = 0
        self.q_vehicle: FloatArray | None = None
        self.pilot_points = True
        self._next_point_s = 0.0
        self.points_sent = 0
        self.errors_deg: list[float] = []
        self.ekf_errors_deg: list[float] = []

    def tap(self, msg: Any, now: float) -> None:
        """A message of the GCS link (see :meth:`bench.sitl.link.AutopilotLink.taps`)."""
        kind = msg.get_type()
        with self._lock:
            if kind == "SERVO_OUTPUT_RAW" and int(msg.port) == 0:
                self.pwm = {a.channel: int(getattr(msg, f"servo{a.channel}_raw"))
                            for a in (self.mount.roll, self.mount.tilt, self.mount.pan)}
                self.pwm_t_s = now
                if all(p > 0 for p in self.pwm.values()):
                    self.lag.command(now, self.mount.angles_rad(self.pwm))
            elif kind == "GIMBAL_DEVICE_ATTITUDE_STATUS":
                self.status_q = np.asarray(msg.q, dtype=np.float64)
                self.status_flags = int(msg.flags)
                if self.model is not None:
                    angles = servo_angles(self.status_q, self._model_roll)
                    self._model_roll = angles[0]
                    self.model.command(now, angles)
            elif kind == "ATTITUDE":
                self.q_vehicle = quat_from_euler(float(msg.roll), float(msg.pitch), float(msg.yaw))

    def streams(self, rate_hz: float) -> None:
        """Ask for the three messages on the GCS link at ``rate_hz``."""
        for name in ("SERVO_OUTPUT_RAW", "GIMBAL_DEVICE_ATTITUDE_STATUS", "ATTITUDE"):
            self.link.message_interval(name, rate_hz)

    def wait_up(self, timeout_s: float) -> None:
        """Until the servo outputs and the gimbal status come (SetupError: the mount is not
        configured, e.g. the reboot did not keep the parameters)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                pwm, q = self.pwm, self.status_q
            if pwm is not None and q is not None and all(p > 0 for p in pwm.values()):
                return
            self.streams(self.stream_hz)
            time.sleep(0.5)
        raise SetupError(f"ArduCopter's servo mount did not come up within {timeout_s:.0f} s "
                         f"(servo outputs {self.pwm}, gimbal status {self.status_q is not None})")

    def servo_angles_rad(self, now_s: float | None = None
                         ) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
        """(commanded, true) (roll, tilt, pan) in rad: the newest pulses, and where the servos
        are at ``now_s`` through :attr:`lag` (None: the newest pulses, the instant servo).
        None before any pulse."""
        with self._lock:
            pwm = self.pwm
            if pwm is None:
                return None
            cmd = self.mount.angles_rad(pwm)
            true = self.lag.angles_at(now_s) if now_s is not None else cmd
        return cmd, (true if true is not None else cmd)

    def true_rotation(self, q_ned_body: FloatArray, now_s: float | None = None) -> FloatArray | None:
        """R_ned_cam from the truth attitude and the servos' angles at ``now_s``
        (:meth:`servo_angles_rad`; None before any pulse)."""
        got = self.servo_angles_rad(now_s)
        return None if got is None else camera_rotation(q_ned_body, *got[1])

    def attitude_error_deg(self, r_true: FloatArray, q_true_body: FloatArray | None = None,
                           now_s: float | None = None, bearings: FloatArray | None = None
                           ) -> float | None:
        """The angle between ``r_true`` and the attitude ArduCopter's newest report implies
        as ``homing detect`` reads it (:func:`reported_rotation`; the two newest messages, up
        to a frame apart); recorded, and with ``now_s`` the frame goes to :attr:`frames`
        (``bearings``: the true unit bearings in view, NED rows). None before a report."""
        with self._lock:
            q, qv = self.status_q, self.q_vehicle
        if q is None or qv is None:
            return None
        r_rep = reported_rotation(q, qv, self.gimbal_frame)
        err = rotation_angle_deg(r_true, r_rep)
        if self.model is not None and now_s is not None:
            with self._lock:
                got = self.model.angles_at(now_s)
            if got is not None:
                err_model = rotation_angle_deg(r_true, camera_rotation(qv, *got))
                with self._lock:
                    self.model_errors_deg.append(err_model)
        if now_s is not None:
            angles = self.servo_angles_rad(now_s)
            if angles is not None:
                self.frames.add(now_s, r_true, r_rep, err, q_true_body, qv, angles[0], angles[1],
                                bearings)
        with self._lock:
            self.errors_deg.append(err)
            if q_true_body is not None:  # ATTITUDE (the EKF) against SIM_STATE (the truth)
                self.ekf_errors_deg.append(rotation_angle_deg(
                    quaternion_matrix(np.asarray(q_true_body, dtype=np.float64)
                                      / np.linalg.norm(q_true_body)), quaternion_matrix(qv)))
        return err

    def point(self, now_s: float, pitch_rad: float, yaw_rad: float) -> None:
        """The pilot's aim (earth-frame pitch up +, yaw), every :data:`POINT_EVERY_S`, until
        ``pilot_points`` is cleared (the companion homes)."""
        if not self.pilot_points or now_s < self._next_point_s or not math.isfinite(pitch_rad):
            return
        self._next_point_s = now_s + POINT_EVERY_S
        p, y = math.degrees(pitch_rad), math.degrees(yaw_rad)
        nan = float("nan")
        self.link.send(lambda mav: mav.command_long_send(
            1, 1, MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 0, p, y, nan, nan,
            GIMBAL_MANAGER_FLAGS_YAW_LOCK, 0, 0))
        self.points_sent += 1

    def summary(self) -> dict[str, Any]:
        """The report's error over the frames (deg: p50, p95, max), ATTITUDE's against the truth
        (the EKF's share of it) and the pulse quantisation."""
        with self._lock:
            err = np.asarray(self.errors_deg, dtype=np.float64)
            ekf = np.asarray(self.ekf_errors_deg, dtype=np.float64)
            model = np.asarray(self.model_errors_deg, dtype=np.float64)
        out: dict[str, Any] = {"frames_compared": int(err.size),
                               "pwm_step_deg": {"roll": round(self.mount.roll.step_deg(), 4),
                                                "tilt": round(self.mount.tilt.step_deg(), 4),
                                                "pan": round(self.mount.pan.step_deg(), 4)},
                               "pilot_points_sent": self.points_sent,
                               "servo_dynamics": self.dynamics.describe(),
                               **self.frames.summary()}
        if err.size:
            out["reported_vs_true_deg"] = {"p50": round(float(np.percentile(err, 50)), 3),
                                           "p95": round(float(np.percentile(err, 95)), 3),
                                           "max": round(float(err.max()), 3)}
        if model.size:  # the detector's servo model (--detect-servo-model) against the truth
            out["model_vs_true_deg"] = {"p50": round(float(np.percentile(model, 50)), 3),
                                        "p95": round(float(np.percentile(model, 95)), 3),
                                        "max": round(float(model.max()), 3)}
        if ekf.size:
            out["ekf_vs_true_deg"] = {"p50": round(float(np.percentile(ekf, 50)), 3),
                                      "p95": round(float(np.percentile(ekf, 95)), 3),
                                      "max": round(float(ekf.max()), 3)}
        return out


def configure(url: str, timeout_s: float = 60.0, mount: ServoMount = MOUNT) -> dict[str, float]:
    """Set :func:`mount_params` on a freshly launched ArduCopter SITL and reboot it (module
    docstring); returns the parameters as the autopilot echoed them. The connection is closed
    once the SITL has gone down for the reboot, so the GCS link that follows meets the new
    process. SetupError if a parameter is not taken or the reboot is refused."""
    from bench.sitl.link import _connect  # noqa: PLC0415

    wanted = mount_params(mount)
    conn = _connect(url, 191, timeout_s)
    try:
        if conn.wait_heartbeat(timeout=timeout_s) is None:
            raise SetupError(f"no heartbeat on {url} within {timeout_s:.0f} s")
        echoed: dict[str, float] = {}
        for attempt in range(3):
            for name, value in wanted.items():
                if name not in echoed:
                    conn.mav.param_set_send(1, 1, name.encode(), float(value), 9)  # REAL32
            deadline = time.monotonic() + 3.0
            while len(echoed) < len(wanted) and time.monotonic() < deadline:
                msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
                if msg is not None and str(msg.param_id) in wanted:
                    name = str(msg.param_id)
                    if math.isclose(float(msg.param_value), float(wanted[name]), abs_tol=1e-3):
                        echoed[name] = float(msg.param_value)
            if len(echoed) == len(wanted):
                break
            if attempt == 2:
                missing = sorted(set(wanted) - set(echoed))
                raise SetupError(f"ArduCopter did not take the mount parameters {missing}")
        conn.mav.command_long_send(1, 1, MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0, 1, 0, 0, 0, 0, 0, 0)
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=5.0)
        if ack is None or int(ack.command) != MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN or int(ack.result) != 0:
            raise SetupError(f"ArduCopter refused the reboot that applies MNT1_TYPE ({ack})")
        # Until the old process has closed the socket (reads fail or go silent for 2 s);
        # pymavlink prints a line per read of a closed TCP socket: kept off the output.
        deadline, quiet_since = time.monotonic() + 15.0, time.monotonic()
        with contextlib.redirect_stdout(io.StringIO()):
            while time.monotonic() < deadline and time.monotonic() - quiet_since < 2.0:
                try:
                    if conn.recv_match(blocking=True, timeout=0.2) is not None:
                        quiet_since = time.monotonic()
                except (OSError, ValueError):
                    break
                time.sleep(0.01)
        return echoed
    finally:
        conn.close()
