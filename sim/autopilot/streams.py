"""Per-link telemetry schedule: which message is due when (MAV_CMD_SET_MESSAGE_INTERVAL).

Defaults are those of a stock ArduCopter link with SRx rates of a few hertz
(SYS_STATUS 1 Hz, ATTITUDE 4 Hz, LOCAL_POSITION_NED and GLOBAL_POSITION_INT 4 Hz,
EXTENDED_SYS_STATE and gimbal status 2 Hz); PX4's onboard link sends EXTENDED_SYS_STATE
at 5 Hz and HOME_POSITION at 0.5 Hz (``mavlink_main.cpp`` ``configure_streams_to_default``,
onboard mode; EXTENDED_SYS_STATE measured on PX4 SITL);
a ground station or the companion changes them per link with command 511
(param2: interval in microseconds, 0 back to the default, -1 stop), as
``GCS_MAVLINK::set_message_interval`` does. HEARTBEAT stays at 1 Hz and is
not in this table.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mav

DEFAULT_INTERVALS_S: dict[int, float] = {
    mav.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_ATTITUDE: 0.25,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.25,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.25,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.5,
    mav.MAVLINK_MSG_ID_GIMBAL_DEVICE_ATTITUDE_STATUS: 0.5,
}
PX4_INTERVALS_S: dict[int, float] = {**DEFAULT_INTERVALS_S,
                                     mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 0.2,
                                     # mavlink_main.cpp, onboard mode: HOME_POSITION 0.5 Hz
                                     mav.MAVLINK_MSG_ID_HOME_POSITION: 2.0}
MIN_INTERVAL_S = 0.001
MAX_INTERVAL_S = 60.0


@dataclass(slots=True)
class StreamTable:
    """Intervals (s, None = off) and next due times of the streamed messages of one link."""

    defaults_s: dict[int, float] = field(default_factory=lambda: dict(DEFAULT_INTERVALS_S))
    intervals_s: dict[int, float | None] = field(default_factory=dict)
    next_due_s: dict[int, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.intervals_s:
            self.intervals_s = dict(self.defaults_s)

    def set_interval(self, msg_id: int, interval_us: float, now_s: float) -> bool:
        """Apply command 511; False if ``msg_id`` is not a streamed message (MAV_RESULT_FAILED)."""
        if msg_id not in self.defaults_s:
            return False
        if interval_us == 0:
            self.intervals_s[msg_id] = self.defaults_s[msg_id]
        elif interval_us < 0:
            self.intervals_s[msg_id] = None
        else:
            self.intervals_s[msg_id] = min(MAX_INTERVAL_S, max(MIN_INTERVAL_S, interval_us * 1e-6))
        self.next_due_s[msg_id] = now_s
        return True

    def due(self, now_s: float) -> list[int]:
        """Message ids due at ``now_s`` (each at most once per call); schedules the next time."""
        out = []
        for msg_id, interval in self.intervals_s.items():
            if interval is None:
                continue
            due = self.next_due_s.get(msg_id, now_s)
            if now_s + 1e-9 >= due:
                out.append(msg_id)
                # Keep the cadence without bursting after a stall.
                self.next_due_s[msg_id] = max(due + interval, now_s)
        return out
