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

With ``max_yaw_step_rad`` (mission ``gimbal.max_yaw_rate_deg_s`` over ``gimbal.rate_hz``) the
yaw command also turns at most that much from one command to the next, the shorter way round:
an aim axis passing near the nadir swings its azimuth by up to 180 deg in a few commands, and a
slow pan servo, whose angle the gimbal may not report (ArduPilot's servo mount reports its
demand), is then behind its demand. Rate-limited, the pan follows its demand. The price: while
the limit binds the optical axis is off the wanted one by at most 2 sin(e) sin(d / 2) rad for
an axis e from the nadir and a yaw d behind (the limit binds near the nadir, where e is small).
"""

from __future__ import annotations

import math

from companion.core.control import axis_to_pitch_yaw
from companion.core.types import FloatArray

HOLD_DEG = 2.0
"""Within this angle of the nadir the yaw is held (deg)."""


def command_pitch_yaw(axis_ned: FloatArray, previous_yaw_rad: float | None,
                      hold_deg: float = HOLD_DEG, max_yaw_step_rad: float | None = None
                      ) -> tuple[float, float]:
    """(pitch, yaw) in rad, earth frame (pitch up +), for the unit aim axis ``axis_ned`` (NED),
    given the yaw last commanded (None: none yet; see the module docstring) and the largest
    yaw change from it (rad; None: unlimited)."""
    pitch, yaw = axis_to_pitch_yaw(axis_ned)
    if previous_yaw_rad is None:
        return pitch, yaw
    if pitch + math.pi / 2 < math.radians(hold_deg):
        return -math.pi / 2, previous_yaw_rad
    if max_yaw_step_rad is not None:
        step = math.remainder(yaw - previous_yaw_rad, 2.0 * math.pi)
        step = max(-max_yaw_step_rad, min(max_yaw_step_rad, step))
        yaw = math.remainder(previous_yaw_rad + step, 2.0 * math.pi)
    return pitch, yaw
