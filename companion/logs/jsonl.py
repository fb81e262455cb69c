"""``--log FILE.jsonl``: one JSON object per line, every control tick and every event.

The first line is the header, an event (``"kind": "event", "event": "header"``) with ``t``,
``landmark_ids``, ``home_bearings`` (NED unit rows, the mission's), ``fov_deg``, ``rate_hz``,
``mission``, ``autopilot``, ``setpoint``. Tick lines (``"kind": "tick"``)::

    {"kind": "tick", "t": 1765540000.12, "state": "HOMING", "action": "accel",
     "visible": ["A", "B", "C"], "velocity": [vn, ve, vd], "accel_cmd": [an, ae, ad],
     "v": [...], "v_star": [...], "delta_min": 0.01, "delta_range": 0.02, "s": 0.3,
     "g_t": 0.1, "f": [...], "angle_to_home_deg": 3.2, "fov_margin_deg": 30.1,
     "frame": true, "loop_ms": 0.4, "safety": {...},
     "measured": {"A": [n, e, d], ...}, "tracked": {"ids": [...], "bearings": [[...]],
     "rate_sigma": [...]}, "axis": [n, e, d], "accel_nominal": [...],
     "accel_filtered": [...], "velocity_setpoint": [...], "gimbal": [pitch, yaw],
     "arrival": {"condition": false, "max_abs_delta": 0.02, "window_s": 0.4,
                 "velocity": [vn, ve, vd], "speed": 0.1, "tick_speed": 0.15,
                 "fallback": false, "velocity_sigma": 0.05}}

``t`` is UNIX seconds; vectors are NED (m/s, m/s^2, unit bearings); ``frame`` says
whether a new camera frame triggered the tick (``measured`` holds its detections);
``loop_ms`` is the time the tick took; ``accel_nominal`` is the law's acceleration,
``accel_filtered`` the safety filter's (the same when it is off), ``accel_cmd`` what was
sent (null when nothing was); ``gimbal`` (pitch, yaw in rad) is present on ticks that sent
a gimbal command; ``arrival`` holds the instantaneous arrival test, how long the held
window spans (s) and what the test read: the velocity it was given, its norm, the every-tick
clause's speed (null with ``fallback`` true where it is infinite, the inertial filter fallen
back on the report) and the inertial filter's velocity 1-sigma (docs/logs.md, "What the
arrival test read"; companion.app_records.arrival_inputs). Field terms are null when there
is no field (fewer than two landmarks).
Event lines (``"kind": "event"``) carry ``event`` (``header``, ``state``, ``mode_request``,
``overrun``, ``handover``, ``send_error``, ``start``, ``stop``) and its details, e.g.
``{"kind": "event", "event": "state", "from": "HOMING", "to": "HOLD", "reason":
"bearings lost"}``. The file is line-buffered: a crash loses at most a line.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import IO, Any

import numpy as np

from companion.logs.guard import WriteGuard


def plain(value: Any) -> Any:
    """``value`` as JSON-ready builtins (numpy arrays to lists, floats rounded to 6
    decimals, non-finite floats to None)."""
    if isinstance(value, np.ndarray):
        return [plain(v) for v in value.tolist()]
    if isinstance(value, float | np.floating):
        f = float(value)
        return round(f, 6) if math.isfinite(f) else None
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


class JsonlSink:
    """Append-only JSONL writer (line-buffered, so a crash loses at most a line)."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._file: IO[str] | None = path.open("w", encoding="utf-8", buffering=1)
        self._guard = WriteGuard(path)

    def write(self, kind: str, record: dict[str, Any]) -> None:
        if self._file is None:
            return
        try:
            line = {"kind": kind, **{k: plain(v) for k, v in record.items()}}
            self._file.write(json.dumps(line, separators=(",", ":")) + "\n")
        except Exception as exc:  # a full disk, or a record it cannot encode: never the flight
            f, self._file = self._file, None
            self._guard.abandon(exc, f)

    def header(self, info: dict[str, Any]) -> None:
        # An event line, so that a script that reads every non-tick line as an event (the
        # format before the header existed) reads this one too.
        self.write("event", {"event": "header", **info})

    def tick(self, record: dict[str, Any]) -> None:
        self.write("tick", record)

    def event(self, event: str, **details: Any) -> None:
        self.write("event", {"event": event, **details})

    def close(self) -> None:
        f, self._file = self._file, None
        self._guard.close(f)
