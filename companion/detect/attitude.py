"""The camera's attitude at capture time (pure: receive times are passed in).

Where ``q_ned_camera`` comes from (camera file ``attitude.source``):

- ``gimbal``: GIMBAL_DEVICE_ATTITUDE_STATUS. Its quaternion's roll and pitch are
  always horizon-referenced; its yaw is relative to north (earth frame) or to the
  vehicle's heading (vehicle frame). The MAVLink message definition: the flag
  GIMBAL_DEVICE_FLAGS_YAW_IN_EARTH_FRAME (64) or ..._IN_VEHICLE_FRAME (32) says which;
  with neither, YAW_LOCK (16) means earth frame; and "q_earth = q_delta_yaw *
  q_vehicle", ``delta_yaw`` being the vehicle's yaw (NaN if unknown: then the yaw of
  the last ATTITUDE message at that time is used). The gimbal frame is FRD with x
  along the optical axis (:func:`companion.detect.geometry.q_ned_camera_from_gimbal`).
  With ``gimbal_frame: body`` the quaternion is read as relative to the airframe instead
  (roll, pitch and yaw: what ArduPilot's servo mount, MNT1_TYPE 1, reports whatever its
  flags say: the angles it demands of its servos) and composed with the whole ATTITUDE at
  that time: q = q_ned_body q_status. With a servo model (``servo_slew_deg_s`` /
  ``servo_delay_ms``; body frame only) the report is taken as the servos' DEMANDED angles
  (:mod:`companion.detect.servo_model`): the angles the servos have at the capture time are
  predicted from the reports' history (each servo starts the delay after its demand changes
  and turns at most the slew rate) and composed with ATTITUDE at the capture time.
- ``mount``: a fixed mount from the camera file (roll, pitch, yaw of the camera's FRD
  frame); ``frame: earth`` is constant (a levelled, north-aligned rig), ``frame: body``
  is composed with the vehicle attitude from ATTITUDE: q = q_ned_body q_body_mount.
- ``frame``: the image message's own ``truth.q_ned_camera`` (the simulator's; tests).

With ``fallback: mount`` a gimbal that is silent or stale falls back to the mount.

Time. MAVLink stamps are the autopilot's boot time (``time_boot_ms``); capture stamps
are UNIX time. :class:`ClockOffset` estimates UNIX - boot as the minimum of
(receive time - boot time) over a sliding window: the least-delayed message bounds the
offset from above and the transport delay only adds, so the minimum converges to
offset + the smallest delay (sub-millisecond on loopback, a few ms on a serial link).
The window (10 s) lets it follow a drifting clock; a boot time that jumps back (a
reboot) restarts it; and when every message of the last second says the offset is more
than 50 ms above the window's minimum (the autopilot's clock stepped, as the simulator's
does when it falls behind and re-bases its UNIX stamps), the older samples are dropped,
so it follows within a second instead of ten. A lone late message changes nothing.
Samples are kept on the UNIX axis and interpolated to the capture time (slerp between
the two samples around it); a capture time outside the samples holds the nearest one if
it is at most ``max_age_s`` away, else there is no attitude for that frame.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections import deque
from dataclasses import dataclass
from typing import Literal

import numpy as np

from companion.core.types import FloatArray
from companion.detect.geometry import (
    q_ned_camera_from_gimbal,
    quat_from_euler,
    quat_multiply,
    quat_yaw,
    slerp,
    yaw_of,
)
from companion.detect.servo_model import ServoDynamics, ServoLag, servo_angles

AttitudeSource = Literal["gimbal", "mount", "frame"]
MountFrame = Literal["body", "earth"]
GimbalFrame = Literal["horizon", "body"]

FLAG_YAW_LOCK = 16
FLAG_YAW_IN_VEHICLE_FRAME = 32
FLAG_YAW_IN_EARTH_FRAME = 64
HISTORY = 256
OFFSET_WINDOW_S = 10.0
OFFSET_SETTLE_S = 1.0
OFFSET_STEP_S = 0.05
REBOOT_JUMP_S = 1.0


@dataclass(frozen=True, slots=True)
class GimbalStatus:
    """GIMBAL_DEVICE_ATTITUDE_STATUS as decoded: boot time s, q [w, x, y, z], flags, delta_yaw."""

    boot_s: float
    q: FloatArray
    flags: int
    delta_yaw_rad: float = math.nan


@dataclass(frozen=True, slots=True)
class VehicleAttitude:
    """ATTITUDE as decoded: boot time s, roll, pitch, yaw rad (as q_ned_body)."""

    boot_s: float
    q_ned_body: FloatArray


def yaw_in_earth_frame(flags: int) -> bool:
    """True if a gimbal status with these flags reports yaw from north (see module docstring)."""
    if flags & FLAG_YAW_IN_EARTH_FRAME:
        return True
    if flags & FLAG_YAW_IN_VEHICLE_FRAME:
        return False
    return bool(flags & FLAG_YAW_LOCK)


class ClockOffset:
    """UNIX - boot time of one autopilot (see the module docstring)."""

    def __init__(self, window_s: float = OFFSET_WINDOW_S, settle_s: float = OFFSET_SETTLE_S,
                 step_s: float = OFFSET_STEP_S) -> None:
        self.window_s = window_s
        self.settle_s = settle_s
        self.step_s = step_s
        self._samples: deque[tuple[float, float]] = deque()
        self._last_boot_s = -math.inf
        self.resets = 0
        self.steps = 0
        """Times the estimate followed a step of the offset."""

    def update(self, boot_s: float, received_unix_s: float) -> None:
        """One message of boot time ``boot_s`` received at ``received_unix_s``."""
        if boot_s < self._last_boot_s - REBOOT_JUMP_S:
            self._samples.clear()
            self.resets += 1
        self._last_boot_s = boot_s
        self._samples.append((received_unix_s, received_unix_s - boot_s))
        while self._samples and self._samples[0][0] < received_unix_s - self.window_s:
            self._samples.popleft()
        since = received_unix_s - self.settle_s
        if self._samples[0][0] < since:
            recent = [o for t, o in self._samples if t >= since]
            older = [o for t, o in self._samples if t < since]
            if min(recent) > min(older) + self.step_s:
                while self._samples[0][0] < since:
                    self._samples.popleft()
                self.steps += 1

    @property
    def offset_s(self) -> float | None:
        """The estimate, or None before the first message."""
        return min(o for _, o in self._samples) if self._samples else None


class AttitudeHistory:
    """Quaternions on the UNIX time axis, interpolated (slerp) to a query time."""

    def __init__(self, size: int = HISTORY) -> None:
        self._t: deque[float] = deque(maxlen=size)
        self._q: deque[FloatArray] = deque(maxlen=size)

    def __len__(self) -> int:
        return len(self._t)

    def add(self, t_s: float, q: FloatArray) -> None:
        """A sample; one older than the newest is dropped (out-of-order delivery)."""
        if self._t and t_s <= self._t[-1]:
            return
        self._t.append(t_s)
        self._q.append(np.asarray(q, dtype=np.float64))

    def at(self, t_s: float, max_age_s: float) -> FloatArray | None:
        """The attitude at ``t_s``, or None if no sample is within ``max_age_s`` of it."""
        if not self._t:
            return None
        ts = self._t
        if t_s >= ts[-1]:
            return self._q[-1] if t_s - ts[-1] <= max_age_s else None
        if t_s <= ts[0]:
            return self._q[0] if ts[0] - t_s <= max_age_s else None
        i = bisect_left(ts, t_s)
        t0, t1 = ts[i - 1], ts[i]
        if t1 - t0 > 2.0 * max_age_s and min(t_s - t0, t1 - t_s) > max_age_s:
            return None
        return slerp(self._q[i - 1], self._q[i], (t_s - t0) / (t1 - t0))


@dataclass(frozen=True, slots=True)
class AttitudeConfig:
    """Where the attitude comes from (camera file ``attitude`` and ``mount``)."""

    source: AttitudeSource = "gimbal"
    fallback: Literal["mount", "none"] = "none"
    max_age_s: float = 0.2
    q_mount: FloatArray | None = None
    mount_frame: MountFrame = "body"
    gimbal_frame: GimbalFrame = "horizon"
    servo: ServoDynamics | None = None
    """The servos behind a body-frame report that gives their demanded angles (None: the report
    is where the camera is)."""


class AttitudeEstimator:
    """GIMBAL_DEVICE_ATTITUDE_STATUS and ATTITUDE in, ``q_ned_camera`` at a capture time out."""

    def __init__(self, config: AttitudeConfig) -> None:
        self.config = config
        self.clock = ClockOffset()
        self.gimbal = AttitudeHistory()
        self.vehicle = AttitudeHistory()
        self.gimbal_samples = 0
        self.gimbal_dropped_no_yaw = 0
        self.vehicle_samples = 0
        self.servos = ServoLag(config.servo) if config.servo is not None else None
        """The servo model (``config.servo``), fed with the reports' demanded angles."""
        self.reports = AttitudeHistory()
        """With the servo model: the reports as received (body frame; their times say whether
        one is near enough a capture time)."""
        self._roll_rad = 0.0
        self._report_t_s = -math.inf

    def _unix(self, boot_s: float, received_unix_s: float) -> float:
        self.clock.update(boot_s, received_unix_s)
        offset = self.clock.offset_s
        return boot_s + (offset if offset is not None else received_unix_s - boot_s)

    def on_vehicle(self, msg: VehicleAttitude, received_unix_s: float) -> None:
        """An ATTITUDE message received at ``received_unix_s``."""
        self.vehicle.add(self._unix(msg.boot_s, received_unix_s), msg.q_ned_body)
        self.vehicle_samples += 1

    def on_gimbal(self, msg: GimbalStatus, received_unix_s: float) -> None:
        """A GIMBAL_DEVICE_ATTITUDE_STATUS received at ``received_unix_s``."""
        t = self._unix(msg.boot_s, received_unix_s)
        q = np.asarray(msg.q, dtype=np.float64)
        q = q / np.linalg.norm(q)
        if self.servos is not None:
            if t <= self._report_t_s:
                return  # out of order: the servos had that demand already
            self._report_t_s = t
            angles = servo_angles(q, self._roll_rad)
            self._roll_rad = angles[0]
            self.servos.command(t, angles)
            self.reports.add(t, q)
            self.gimbal_samples += 1
            return
        if self.config.gimbal_frame == "body":
            qb = self.vehicle.at(t, self.config.max_age_s)
            if qb is None:
                self.gimbal_dropped_no_yaw += 1
                return
            q = quat_multiply(qb, q)
        elif not yaw_in_earth_frame(msg.flags):
            yaw = msg.delta_yaw_rad
            if not math.isfinite(yaw):
                qv = self.vehicle.at(t, self.config.max_age_s)
                if qv is None:
                    self.gimbal_dropped_no_yaw += 1
                    return
                yaw = yaw_of(qv)
            q = quat_multiply(quat_yaw(yaw), q)
        self.gimbal.add(t, q)
        self.gimbal_samples += 1

    def _mount(self, t_s: float) -> tuple[FloatArray, str] | None:
        cfg = self.config
        if cfg.q_mount is None:
            return None
        if cfg.mount_frame == "earth":
            return q_ned_camera_from_gimbal(cfg.q_mount), "mount"
        qv = self.vehicle.at(t_s, cfg.max_age_s)
        if qv is None:
            return None
        return q_ned_camera_from_gimbal(quat_multiply(qv, cfg.q_mount)), "mount"

    def q_ned_camera(self, t_s: float, frame_truth: FloatArray | None = None
                     ) -> tuple[FloatArray, str] | None:
        """(``q_ned_camera``, what it came from) at capture time ``t_s``; None if unknown.

        ``frame_truth`` is the image message's true attitude (used by ``source: frame``).
        """
        cfg = self.config
        if cfg.source == "frame":
            return (frame_truth, "frame") if frame_truth is not None else None
        if cfg.source == "mount":
            return self._mount(t_s)
        if self.servos is not None:
            got = self._servo_camera(t_s)
            if got is not None:
                return got, "gimbal"
            return self._mount(t_s) if cfg.fallback == "mount" else None
        q = self.gimbal.at(t_s, cfg.max_age_s)
        if q is not None:
            return q_ned_camera_from_gimbal(q), "gimbal"
        return self._mount(t_s) if cfg.fallback == "mount" else None

    def _servo_camera(self, t_s: float) -> FloatArray | None:
        """``q_ned_camera`` at ``t_s`` from the servo model's angles then and ATTITUDE then;
        None without a report within ``max_age_s`` (as :meth:`AttitudeHistory.at`) or without
        the vehicle's attitude."""
        assert self.servos is not None
        if self.reports.at(t_s, self.config.max_age_s) is None:
            return None
        angles = self.servos.angles_at(t_s)
        qb = self.vehicle.at(t_s, self.config.max_age_s)
        if angles is None or qb is None:
            return None
        return q_ned_camera_from_gimbal(quat_multiply(qb, quat_from_euler(*angles)))
