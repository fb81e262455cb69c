"""The gimbal command for a pan-tilt mount: a pan that stays put, within a tolerance of the aim.

A pan-tilt gimbal commanded in the earth frame (MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW with
GIMBAL_MANAGER_FLAGS_YAW_LOCK) turns its pan servo to the earth yaw minus the vehicle's heading,
wrapped to +-180 deg and limited to the pan's range (ArduPilot: ``AP_Mount_Backend::
MountTarget::get_bf_yaw`` returns ``wrap_PI(yaw - ahrs yaw)`` and ``AP_Mount_Servo::
update_angle_outputs`` constrains it to MNT1_YAW_MIN/MAX; the tilt is constrained to
MNT1_PITCH_MIN/MAX, -90 deg at the lowest, by ``AP_Mount_Backend::set_angle_target``). Two
things make that pan swing while the aim hardly moves (measured on ArduCopter SITL's servo
mount, docs/results.md):

- near the nadir the aim's azimuth is ill-conditioned: a few centimetres of motion above home
  turn it by 24-167 deg between two commands while the axis is within about 15 deg of straight
  down, and the pan follows;
- with the aim behind the vehicle the pan is near +-180 deg, where a change of the aim's yaw or
  of the heading by a degree flips the demand from +179 to -179 deg: the servo turns 358 deg
  the other way round, for over a second.

During such a swing the image turns about the optical axis, and a servo without feedback is
only known to a few degrees then: the bearings rotate, the tracker gates them, the companion
holds. The camera does not need the aim exactly: every landmark in view is what it needs.
So the command is chosen in the mount's own angles:

- the wanted axis a (NED) has pitch phi and, with the heading psi, the pan p* = wrap(az(a) - psi);
- a pan p (the tilt then the best one for it) leaves the camera axis within ``tolerance`` t
  of a while |wrap(p - p*)| <= w, w = asin(sin t / cos phi) (any pan when cos phi <= sin t:
  the axis within t of the nadir, where looking straight down is close enough); the best tilt
  for a pan off by d is atan2(sin phi, cos phi cos d), straight down when |d| >= 90 deg;
- of the pans in that window and inside the pan's range less ``margin`` at each end (so that a
  heading that moves between two commands cannot carry the demand across +-180 deg), the one
  nearest the previous pan (measured along the servo's travel, not wrapped) is commanded. If
  the window and the range do not meet (only when w < margin, the aim behind the vehicle at a
  shallow pitch) the range's end nearest p* is.

The pan moves only as far as the tolerance forces it, never across the ends of its range, and
not at all while the axis stays within t of the nadir. With t = 0 the command is the axis
itself (the nadir excepted, where the pan is held). The tolerance is the caller's: the room the
landmarks leave in the camera cone (:func:`tolerance_rad`).

The heading is an attitude (ATTITUDE's yaw), never a position: the rule is bearing-only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.core.types import FloatArray

TWO_PI = 2.0 * math.pi

PAN_MARGIN_DEG = 5.0
"""The pan is kept this far inside each end of its range (deg): more than the heading turns
between two gimbal commands."""

KEEP_DEG = 3.0
"""The room in the camera cone the tolerance leaves every landmark (deg)."""


def wrap_pi(angle_rad: float) -> float:
    """``angle_rad`` wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % TWO_PI - math.pi


@dataclass(frozen=True, slots=True)
class PanCommand:
    """One gimbal command: earth-frame pitch (up +) and yaw (from north), the body-frame pan
    it asks of the mount (yaw - heading), and the angle between its axis and the wanted one;
    all rad."""

    pitch_rad: float
    yaw_rad: float
    pan_rad: float
    error_rad: float


def pan_window_rad(pitch_rad: float, tolerance_rad: float) -> float:
    """The half-width w (rad) of the pans that keep the axis within ``tolerance_rad`` of an
    axis at ``pitch_rad`` (module docstring); pi for any pan."""
    c = math.cos(pitch_rad)
    s = math.sin(max(tolerance_rad, 0.0))
    if c <= s:
        return math.pi
    return math.asin(s / c)


def pan_command(axis_ned: FloatArray, heading_rad: float, previous_pan_rad: float | None,
                tolerance_rad: float, pan_range_rad: tuple[float, float] = (-math.pi, math.pi),
                margin_rad: float = math.radians(PAN_MARGIN_DEG)) -> PanCommand:
    """The command for the unit aim axis ``axis_ned`` (NED) with the vehicle's heading
    ``heading_rad`` and the pan commanded last (None: none yet; rad, body frame), keeping the
    axis within ``tolerance_rad`` of the aim and the pan inside ``pan_range_rad`` (min, max,
    rad) less ``margin_rad`` (see the module docstring)."""
    n, e, d = (float(c) for c in axis_ned)
    phi = math.atan2(-d, math.hypot(n, e))
    p_star = wrap_pi(math.atan2(e, n) - heading_rad)
    lo, hi = pan_range_rad[0] + margin_rad, pan_range_rad[1] - margin_rad
    if lo > hi:
        lo = hi = 0.5 * (pan_range_rad[0] + pan_range_rad[1])
    w = pan_window_rad(phi, tolerance_rad)
    ref = p_star if previous_pan_rad is None else previous_pan_rad
    best: float | None = None
    for k in (-2, -1, 0, 1, 2):
        a = max(p_star + k * TWO_PI - w, lo)
        b = min(p_star + k * TWO_PI + w, hi)
        if a > b:
            continue
        p = min(max(ref, a), b)
        if best is None or abs(p - ref) < abs(best - ref):
            best = p
    if best is None:  # the window misses the range: its end nearest the wanted pan
        best = min((lo, hi), key=lambda q: (abs(wrap_pi(q - p_star)), abs(q - ref)))
    off = wrap_pi(p_star - best)
    cphi, sphi = math.cos(phi), math.sin(phi)
    tilt = math.atan2(sphi, max(cphi * math.cos(off), 0.0))
    c = cphi * math.cos(tilt) * math.cos(off) + sphi * math.sin(tilt)
    return PanCommand(tilt, wrap_pi(heading_rad + best), best,
                      math.acos(max(-1.0, min(1.0, c))))


def tolerance_rad(axis_ned: FloatArray, bearings_ned: FloatArray | None, fov_rad: float,
                  cap_rad: float, keep_rad: float = math.radians(KEEP_DEG)) -> float:
    """How far the camera axis may be from the aim ``axis_ned`` (rad): the room the bearings
    (k, 3) leave in the camera cone of apex ``fov_rad``, ``fov / 2 - keep - max_i angle(u_i,
    axis)`` (every landmark then stays ``keep_rad`` inside the cone, by the triangle
    inequality), at most ``cap_rad``, at least 0. No bearings: 0."""
    if bearings_ned is None or len(bearings_ned) == 0 or cap_rad <= 0.0:
        return 0.0
    u = np.asarray(bearings_ned, dtype=np.float64)
    cos = np.clip(u @ np.asarray(axis_ned, dtype=np.float64), -1.0, 1.0)
    widest = math.acos(float(np.min(cos)))
    return max(0.0, min(cap_rad, 0.5 * fov_rad - keep_rad - widest))
