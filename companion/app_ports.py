"""What the companion loop (:class:`companion.app.Companion`) needs from its I/O: the Zenoh
bus and the MAVLink link, as protocols (the real ones are in companion.io; tests pass fakes)."""

from __future__ import annotations

from typing import Protocol

from companion.core.types import BearingFrame, FloatArray, VelocityReport
from companion.protocol.bearing_codec import StatusMessage
from companion.protocol.mavlink_events import Intent


class Received(Protocol):
    @property
    def value(self) -> BearingFrame: ...

    @property
    def seq(self) -> int: ...


class BearingsIn(Protocol):
    """What the loop needs from the Zenoh bus."""

    def wait_bearings(self, after_seq: int, timeout_s: float) -> Received | None: ...

    @property
    def bearings_rejected(self) -> int: ...

    @property
    def bearings_oversized(self) -> int: ...

    @property
    def zenoh_refused(self) -> int: ...

    def publish_status(self, status: StatusMessage) -> None: ...


class AutopilotStatusLike(Protocol):
    @property
    def mode(self) -> str: ...

    @property
    def armed(self) -> bool: ...


class LinkLike(Protocol):
    """What the loop needs from the MAVLink link."""

    @property
    def status(self) -> AutopilotStatusLike | None: ...

    @property
    def setpoints_sent(self) -> int: ...

    @property
    def frames_rejected(self) -> int: ...

    @property
    def bytes_discarded(self) -> int: ...

    @property
    def stale_bytes(self) -> int: ...

    def poll(self, now_s: float) -> object: ...

    def autopilot_alive(self, now_s: float, timeout_s: float = ...) -> bool: ...

    def velocity(self) -> VelocityReport | None: ...

    def velocity_age_s(self, now_s: float) -> float: ...

    def send_accel(self, accel_ned_m_s2: FloatArray) -> None: ...

    def send_velocity(self, velocity_ned_m_s: FloatArray, accel_ned_m_s2: FloatArray) -> None: ...

    def send_stop(self) -> None: ...

    def heading_rad(self, now_s: float) -> float | None: ...

    def send_gimbal(self, pitch_rad: float, yaw_rad: float) -> None: ...

    def send_statustext(self, text: str) -> None: ...

    def request(self, intent: Intent) -> None: ...
