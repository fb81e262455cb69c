"""The gimbal command near the nadir: hold the yaw instead of following a meaningless azimuth.

Looking straight down, a camera axis has no azimuth: a few centimetres of motion above the
landmarks' centre swing ``atan2(east, north)`` of the aim axis by up to 180 deg between two
commands. A pan-tilt gimbal (ArduPilot's servo mount) follows: its pan servo slews round,
the image spins, and until the gimbal's report and the frame agree again the bearings are
rotated by the swing (measured on ArduCopter SITL's servo mount: bearings 17 deg off, the
tracker gating them out, the companion in HOLD twice a second above home).

So within ``hold_deg`` of the nadir the command is pitch -90 deg (straight down) with the
previous command's yaw: the optical axis is then at most ``hold_deg`` from the one wanted (the
wanted axis is ``hold_deg`` or less from the nadir), and the image does not turn. Outside it
the command is the axis itself (:func:`companion.core.control.axis_to_pitch_yaw`).
"""

from __future__ import annotations

import math

from companion.core.control import axis_to_pitch_yaw
from companion.core.types import FloatArray

HOLD_DEG = 2.0
"""Within this angle of the nadir the yaw is held (deg)."""


def command_pitch_yaw(axis_ned: FloatArray, previous_yaw_rad: float | None,
                      hold_deg: float = HOLD_DEG) -> tuple[float, float]:
    """(pitch, yaw) in rad, earth frame (pitch up +), for the unit aim axis ``axis_ned`` (NED),
    given the yaw last commanded (None: none yet; see the module docstring)."""
    pitch, yaw = axis_to_pitch_yaw(axis_ned)
    if previous_yaw_rad is not None and pitch + math.pi / 2 < math.radians(hold_deg):
        return -math.pi / 2, previous_yaw_rad
    return pitch, yaw
