"""Read a flight log of either format (and the simulator's truth) into one :class:`Flight`.

JSONL (``--log FILE.jsonl``) gives every tick; MCAP (``--log FILE.mcap``) the channels at
their logged rates (companion.logs.mcap_sink). An MCAP file is read in order, record by
record, so that a file cut short (a SIGKILLed companion: no summary, a partial last chunk)
reads up to its last complete chunk; :attr:`Flight.truncated` says so. Channels under
``/truth`` (``homing demo``'s truth file) fill :attr:`Flight.truth`.
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from companion.errors import ConfigError
from companion.logs.sink import log_format


@dataclass
class Series:
    """One quantity over time: UNIX seconds and values (None where undefined)."""

    t: list[float] = field(default_factory=list)
    v: list[Any] = field(default_factory=list)

    def add(self, t: float, value: Any) -> None:
        self.t.append(t)
        self.v.append(value)


@dataclass
class Flight:
    """What ``homing log`` summarises and plots.

    ``series`` keys: ``state`` (str), ``angle_to_home_deg``, ``delta_min``,
    ``fov_margin_deg``, ``safety_margin_deg``, ``accel_setpoint`` ((n, e, d) or None),
    ``accel_nominal``, ``speed`` (m/s); truth (``truth`` keys): ``distance_m``,
    ``position`` ((n, e, d) m), ``cone_margin_deg``.
    """

    sources: list[str] = field(default_factory=list)
    header: dict[str, Any] = field(default_factory=dict)
    transitions: list[tuple[float, str, str, str]] = field(default_factory=list)
    events: list[tuple[float, str, str]] = field(default_factory=list)
    series: dict[str, Series] = field(default_factory=dict)
    truth: dict[str, Series] = field(default_factory=dict)
    truncated: str | None = None
    ticks: int = 0
    """Control ticks logged (JSONL; an MCAP log keeps the state at 5 Hz, not every tick)."""

    def s(self, name: str) -> Series:
        return self.series.setdefault(name, Series())

    def truth_s(self, name: str) -> Series:
        return self.truth.setdefault(name, Series())

    @property
    def start_t(self) -> float | None:
        ts = [s.t[0] for s in self.series.values() if s.t] + [e[0] for e in self.events]
        return min(ts) if ts else None

    @property
    def end_t(self) -> float | None:
        ts = [s.t[-1] for s in self.series.values() if s.t] + [e[0] for e in self.events]
        return max(ts) if ts else None


def _xyz(v: Any) -> tuple[float, float, float] | None:
    if v is None:
        return None
    if isinstance(v, dict):
        return (float(v["x"]), float(v["y"]), float(v["z"]))
    z = float(v[2]) if len(v) > 2 else 0.0
    return (float(v[0]), float(v[1]), z)


def _norm(v: tuple[float, float, float] | None) -> float | None:
    return None if v is None else math.sqrt(sum(x * x for x in v))


def read_flight(paths: list[Path]) -> Flight:
    """One :class:`Flight` from every file given (a flight log, and optionally a truth log)."""
    flight = Flight()
    for path in paths:
        if not path.is_file():
            raise ConfigError(f"{path}: no such file")
        flight.sources.append(str(path))
        if log_format(path, "log") == "jsonl":
            _read_jsonl(path, flight)
        else:
            _read_mcap(path, flight)
    for s in (*flight.series.values(), *flight.truth.values()):
        order = sorted(range(len(s.t)), key=s.t.__getitem__)
        s.t[:] = [s.t[i] for i in order]
        s.v[:] = [s.v[i] for i in order]
    flight.transitions.sort()
    flight.events.sort()
    return flight


def iter_jsonl(path: Path) -> Any:
    """The records of a JSONL log (a torn last line is skipped)."""
    with path.open(encoding="utf-8") as f:
        for n, line in enumerate(f, 1):
            try:
                yield json.loads(line)
            except json.JSONDecodeError as exc:
                if line.endswith("\n"):
                    raise ConfigError(f"{path}: line {n}: not JSON ({exc.msg})") from exc
                return  # the last line of a killed writer


def _read_jsonl(path: Path, fl: Flight) -> None:
    for r in iter_jsonl(path):
        kind = r.get("kind")
        t = float(r.get("t") or 0.0)
        if kind == "header" or (kind == "event" and r.get("event") == "header"):
            fl.header.update({k: v for k, v in r.items() if k not in ("kind", "event", "t")})
        elif kind == "event":
            name = str(r.get("event"))
            if name == "state":
                fl.transitions.append((t, str(r.get("from")), str(r.get("to")), str(r.get("reason"))))
            details = " ".join(f"{k}={v}" for k, v in r.items() if k not in ("kind", "event", "t"))
            fl.events.append((t, name, details))
        elif kind == "tick":
            fl.ticks += 1
            fl.s("state").add(t, r.get("state"))
            for key in ("angle_to_home_deg", "delta_min", "fov_margin_deg"):
                fl.s(key).add(t, r.get(key))
            fl.s("accel_setpoint").add(t, _xyz(r.get("accel_cmd")))
            fl.s("accel_nominal").add(t, _xyz(r.get("accel_nominal")))
            fl.s("speed").add(t, _norm(_xyz(r.get("velocity"))))
            sf = r.get("safety")
            if sf:
                fl.s("safety_margin_deg").add(t, sf.get("margin_deg"))


def _read_mcap(path: Path, fl: Flight) -> None:
    from mcap.exceptions import McapError  # noqa: PLC0415
    from mcap.reader import NonSeekingReader  # noqa: PLC0415

    with path.open("rb") as f:
        reader = NonSeekingReader(f)
        try:
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                _on_message(fl, channel.topic, message.log_time / 1e9, json.loads(message.data))
        except (McapError, EOFError, ValueError, OSError, struct.error) as exc:
            fl.truncated = (f"{path}: the file ends without its summary; read up to the last "
                            f"complete chunk ({exc or type(exc).__name__})")
    if not fl.header:
        _read_header(path, fl)


def _read_header(path: Path, fl: Flight) -> None:
    """The ``homing`` metadata record (the mission's ids, home bearings, FOV)."""
    from mcap.exceptions import McapError  # noqa: PLC0415
    from mcap.records import Metadata  # noqa: PLC0415
    from mcap.stream_reader import StreamReader  # noqa: PLC0415

    with path.open("rb") as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Metadata) and record.name == "homing":
                    for k, v in record.metadata.items():
                        try:
                            fl.header[k] = json.loads(v)
                        except json.JSONDecodeError:
                            fl.header[k] = v
                    return
        except (McapError, EOFError, ValueError, OSError, struct.error):
            return


def _on_message(fl: Flight, topic: str, t: float, m: dict[str, Any]) -> None:
    if topic == "/homing/state":
        fl.s("state").add(t, m.get("state"))
    elif topic == "/homing/transitions":
        fl.transitions.append((t, str(m.get("from")), str(m.get("to")), str(m.get("reason"))))
    elif topic == "/homing/events":
        name = str(m.get("name"))
        fl.events.append((t, name, str(m.get("message"))))
    elif topic == "/homing/field":
        for key in ("angle_to_home_deg", "delta_min", "fov_margin_deg"):
            fl.s(key).add(t, m.get(key))
    elif topic == "/homing/accel":
        fl.s("accel_setpoint").add(t, _xyz(m.get("setpoint")))
        fl.s("accel_nominal").add(t, _xyz(m.get("nominal")))
    elif topic == "/homing/velocity":
        fl.s("speed").add(t, m.get("speed"))
    elif topic == "/homing/safety":
        fl.s("safety_margin_deg").add(t, m.get("margin_deg"))
    elif topic == "/truth/pose":
        p = m["pose"]["position"]
        fl.truth_s("position").add(t, (float(p["x"]), float(p["y"]), float(p["z"])))
    elif topic == "/truth/margin":
        fl.truth_s("distance_m").add(t, m.get("distance_m"))
        fl.truth_s("cone_margin_deg").add(t, m.get("cone_margin_deg"))
