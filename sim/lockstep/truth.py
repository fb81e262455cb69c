"""What the simulator knows at one instant, handed to plugins such as the camera node."""

from __future__ import annotations

from dataclasses import dataclass

from companion.core.types import FloatArray


@dataclass(frozen=True, slots=True)
class SimTruth:
    """Truth at one physics step of the running simulator.

    Attributes
    ----------
    t_s : float
        Simulated time since the start, s.
    stamp_s : float
        The UNIX time this instant corresponds to (stamps on the wire).
    position_m, velocity_m_s : FloatArray
        True position and velocity, NED.
    camera_axis_ned : FloatArray
        The camera's optical axis (unit, NED), from the gimbal model.
    """

    t_s: float
    stamp_s: float
    position_m: FloatArray
    velocity_m_s: FloatArray
    camera_axis_ned: FloatArray
