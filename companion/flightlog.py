"""``--log FILE.jsonl``: one JSON object per line, every control tick and every event.

Tick lines (``"kind": "tick"``)::

    {"kind": "tick", "t": 1765540000.12, "state": "HOMING", "action": "accel",
     "visible": ["A", "B", "C"], "velocity": [vn, ve, vd], "accel_cmd": [an, ae, ad],
     "v": [...], "v_star": [...], "delta_min": 0.01, "delta_range": 0.02, "s": 0.3,
     "g_t": 0.1, "f": [...], "angle_to_home_deg": 3.2, "fov_margin_deg": 30.1,
     "frame": true, "loop_ms": 0.4}

``t`` is UNIX seconds; ``frame`` says whether a new camera frame triggered the
tick; ``loop_ms`` is the time the tick took. Field terms are null when there
is no field (fewer than two landmarks). Event lines (``"kind": "event"``)
carry ``event`` (``state``, ``mode_request``, ``overrun``, ``start``, ``stop``)
and its details, e.g. ``{"kind": "event", "event": "state", "from": "HOMING",
"to": "HOLD", "reason": "bearings lost"}``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import IO, Any

import numpy as np


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, float | np.floating):
        f = float(value)
        return round(f, 6) if math.isfinite(f) else None
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.integer):
        return int(value)
    return value


class FlightLog:
    """Append-only JSONL writer (line-buffered, so a crash loses at most a line)."""

    def __init__(self, path: Path | None) -> None:
        self._file: IO[str] | None = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file = path.open("w", encoding="utf-8", buffering=1)

    def write(self, kind: str, record: dict[str, Any]) -> None:
        if self._file is None:
            return
        line = {"kind": kind, **{k: _plain(v) for k, v in record.items()}}
        self._file.write(json.dumps(line, separators=(",", ":")) + "\n")

    def tick(self, record: dict[str, Any]) -> None:
        self.write("tick", record)

    def event(self, event: str, **details: Any) -> None:
        self.write("event", {"event": event, **details})

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
