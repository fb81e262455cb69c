"""The flight's channels, built once for every output: the MCAP file and the live view.

:class:`ChannelSink` is a :class:`~companion.logs.sink.LogSink` that turns the companion's
tick and event records into the messages of :data:`TOPICS` (JSON, with the JSON schemas of
:mod:`companion.logs.schemas`), each periodic channel thinned to :data:`PERIODS_S` of log
time. Where the messages go is its subclass's: :class:`companion.logs.mcap_sink.McapSink`
(a file), :class:`companion.logs.live.LiveSink` (a Foxglove WebSocket server). Any error
in building or writing ends that output with one warning on the ``homing.fly`` logger
(:class:`~companion.logs.guard.WriteGuard`); the flight goes on.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from companion.logs import scene
from companion.logs.guard import WriteGuard
from companion.logs.jsonl import plain
from companion.logs.scene import stamp, vec

TOPICS: dict[str, str] = {
    "/homing/state": "homing.State",
    "/homing/transitions": "homing.Transition",
    "/homing/events": "foxglove.Log",
    "/homing/bearings/measured": "homing.Bearings",
    "/homing/bearings/tracked": "homing.Bearings",
    "/homing/bearings/home": "homing.Bearings",
    "/homing/field": "homing.Field",
    "/homing/accel": "homing.Accel",
    "/homing/safety": "homing.Safety",
    "/homing/velocity": "homing.Velocity",
    "/homing/gimbal": "homing.Gimbal",
    "/homing/arrival": "homing.Arrival",
    "/homing/scene": "foxglove.SceneUpdate",
    "/homing/scene/home": "foxglove.SceneUpdate",
    "/tf": "foxglove.FrameTransform",
}

PERIODS_S: dict[str, float] = {
    "/homing/state": 0.2, "/homing/bearings/measured": 0.2, "/homing/bearings/tracked": 0.2,
    "/homing/field": 0.2, "/homing/accel": 0.2, "/homing/safety": 0.2, "/homing/velocity": 0.2,
    "/homing/arrival": 0.2, "/homing/gimbal": 0.2,
    "/homing/scene": 0.5, "/tf": 1.0, "/homing/bearings/home": 10.0, "/homing/scene/home": 10.0,
}
"""Minimum spacing of each periodic channel's messages, s of log time (0: every tick).
Event-like channels (transitions, events) carry every one; the gimbal channel the commands
sent, at most 5 Hz; the JSONL log (``--log FILE.jsonl``) keeps every tick."""

LEVELS = {"overrun": 3, "send_error": 4, "handover": 2, "state": 2, "mavlink_backlog_dropped": 3,
          "zenoh_refused": 3}
EVENT_DETAILS_SKIP = ("t",)


class ChannelSink:
    """The channels of :data:`TOPICS` (or ``topics``) from tick and event records; a
    subclass says where a message goes (:meth:`_open`, :meth:`_write`, :meth:`_finish`)."""

    def __init__(self, where: Path, periods_s: dict[str, float] | None = None,
                 topics: dict[str, str] | None = None) -> None:
        self.path = where
        self.topics = TOPICS if topics is None else topics
        self._guard = WriteGuard(where)
        self._periods = {**PERIODS_S, **(periods_s or {})}
        self._next: dict[str, float] = {}
        self._info: dict[str, Any] = {}
        self._open_ok = True
        self.messages = 0

    # -- what a subclass provides -----------------------------------------------------------

    def _write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        """Send one message (JSON bytes) on ``topic``."""
        raise NotImplementedError

    def _wanted(self, topic: str) -> bool:
        """Whether anyone takes ``topic`` now (a live view with no subscriber: no)."""
        return True

    def _maybe_flush(self, t: float) -> None:
        """After a tick or event at log time ``t`` (s): an MCAP file may close a chunk."""
        return None

    def _finish(self) -> None:
        """End the output (close the file, stop the server)."""
        return None

    def _abandon(self) -> None:
        """The output failed (already warned): release it, quietly."""
        return None

    # -- the sink interface -------------------------------------------------------------

    def header(self, info: dict[str, Any]) -> None:
        self._info = {k: v for k, v in plain(info).items() if k != "t"}

    def tick(self, record: dict[str, Any]) -> None:
        self._run(lambda: self._tick(record))

    def event(self, event: str, **details: Any) -> None:
        self._run(lambda: self._event(event, details))

    def close(self) -> None:
        if not self._open_ok:
            return
        self._open_ok = False
        try:
            self._finish()
        except Exception as exc:  # the log ends; the flight (or the conversion) does not
            self._guard.fail(exc)
            self._guard.quietly(self._abandon)

    @property
    def failed(self) -> str | None:
        """Why the output ended early (None while it is fine)."""
        return self._guard.failed

    # -- internals ------------------------------------------------------------------------

    def _run(self, action: Callable[[], object]) -> None:
        if not self._open_ok:
            return
        try:
            action()
        except Exception as exc:  # a flight recorder (or a viewer) must never end the flight
            self._open_ok = False
            self._guard.fail(exc)
            self._guard.quietly(self._abandon)

    def _due(self, topic: str, t: float) -> bool:
        """Whether a periodic channel takes a message at log time ``t`` (s)."""
        nxt = self._next.get(topic)
        return (nxt is None or t + 1e-6 >= nxt) and self._wanted(topic)

    def _taken(self, topic: str, t: float) -> None:
        """A message went out at ``t``: the next is due a period later, on the grid
        t0 + k period (50 Hz ticks give exactly 10 Hz at 0.1 s) unless a gap broke it."""
        period = self._periods.get(topic, 0.0)
        if period <= 0.0:
            return
        nxt = self._next.get(topic)
        self._next[topic] = t + period if nxt is None or t >= nxt + period else nxt + period

    def _put(self, topic: str, t: float, message: dict[str, Any]) -> None:
        self._write(topic, round(t * 1e9), json.dumps(message, separators=(",", ":")).encode())
        self.messages += 1

    def _tick(self, record: dict[str, Any]) -> None:
        r: dict[str, Any] = plain(record)
        t = float(r["t"])
        ts = stamp(t)
        for topic, build in _BUILDERS:
            if not self._due(topic, t):
                continue
            msg = build(self, r)
            if msg is not None:
                self._taken(topic, t)
                # Foxglove's schemas carry their timestamp; the homing.* messages have the
                # record's log time only (the same instant; 0.9 MB an hour less).
                self._put(topic, t, {"timestamp": ts, **msg} if topic == "/tf" else msg)
        self._maybe_flush(t)

    def _event(self, event: str, details: dict[str, Any]) -> None:
        t = float(details.get("t", 0.0))
        d = {k: plain(v) for k, v in details.items() if k not in EVENT_DETAILS_SKIP}
        if event == "state" and self._wanted("/homing/transitions"):
            self._put("/homing/transitions", t, {"from": d.get("from", ""),
                                                 "to": d.get("to", ""),
                                                 "reason": str(d.get("reason") or "")})
        if event == "state":
            text = f"{d.get('from')} -> {d.get('to')} ({d.get('reason')})"
        else:
            text = event + (" " + " ".join(f"{k}={v}" for k, v in d.items()) if d else "")
        if self._wanted("/homing/events"):
            self._put("/homing/events", t, {"timestamp": stamp(t), "level": LEVELS.get(event, 2),
                                            "message": text, "name": event, "file": "",
                                            "line": 0})
        self._maybe_flush(t)

    # -- one builder per periodic channel --------------------------------------------------

    def _home(self, r: dict[str, Any]) -> dict[str, Any] | None:
        ids, home = self._info.get("landmark_ids"), self._info.get("home_bearings")
        if not ids or not home:
            return None
        return {"ids": ids, "bearings": [vec(b, 4) for b in home], "sigma": []}


def _num(x: Any, digits: int = 6) -> float | None:
    if x is None:
        return None
    f = float(x)
    return round(f, digits) if math.isfinite(f) else None


def _state(s: ChannelSink, r: dict[str, Any]) -> dict[str, Any]:
    return {"state": r.get("state"), "action": r.get("action"), "visible": list(r.get("visible") or []),
            "frame": bool(r.get("frame")), "loop_ms": _num(r.get("loop_ms"), 2)}


def _measured(s: ChannelSink, r: dict[str, Any]) -> dict[str, Any] | None:
    m = r.get("measured")
    if not m:
        return None
    ids = list(m)
    sig = r.get("measured_sigma") or {}
    return {"ids": ids, "bearings": [vec(m[i], 4) for i in ids], "sigma": [_num(sig.get(i), 4) for i in ids]}


def _tracked(s: ChannelSink, r: dict[str, Any]) -> dict[str, Any] | None:
    tr = r.get("tracked")
    if not tr:
        return None
    sig = tr.get("rate_sigma")
    return {"ids": list(tr["ids"]), "bearings": [vec(b, 4) for b in tr["bearings"]],
            "sigma": [_num(x, 4) for x in sig] if sig is not None else []}


def _field(s: ChannelSink, r: dict[str, Any]) -> dict[str, Any]:
    v, vs = r.get("v"), r.get("v_star")
    dot = (sum(float(a) * float(b) for a, b in zip(v, vs, strict=True))
           if v is not None and vs is not None else None)
    return {"v_dot_v_star": _num(dot, 7), "delta_min": _num(r.get("delta_min"), 5),
            "delta_range": _num(r.get("delta_range"), 5), "g_t": _num(r.get("g_t"), 4),
            "s": _num(r.get("s"), 4), "f": vec(r.get("f"), 4),
            "angle_to_home_deg": _num(r.get("angle_to_home_deg"), 4),
            "fov_margin_deg": _num(r.get("fov_margin_deg"), 3)}


def _accel(s: ChannelSink, r: dict[str, Any]) -> dict[str, Any]:
    return {"nominal": vec(r.get("accel_nominal"), 3), "filtered": vec(r.get("accel_filtered"), 3),
            "setpoint": vec(r.get("accel_cmd"), 3),
            "velocity_setpoint": vec(r.get("velocity_setpoint"), 3)}


def _safety(s: ChannelSink, r: dict[str, Any]) -> dict[str, Any] | None:
    sf = r.get("safety")
    if not sf:
        return None
    return {"active": bool(sf.get("active")), "infeasible": bool(sf.get("infeasible")),
            "correction_m_s2": _num(sf.get("correction_m_s2"), 4) or 0.0,
            "barrier_deg": _num(sf.get("barrier_deg"), 3), "margin_deg": _num(sf.get("margin_deg"), 3),
            "worst": sf.get("worst")}


def _velocity(s: ChannelSink, r: dict[str, Any]) -> dict[str, Any] | None:
    """The reported velocity; none where the tick has none, or where a component was not
    finite (the JSONL writes NaN as null: a message with a null component would not fit
    homing.Velocity, and the conversion would stop there)."""
    v = r.get("velocity")
    if v is None or None in v:
        return None
    return {"velocity": vec(v, 3), "speed": _num(math.sqrt(sum(float(x) ** 2 for x in v)), 3)}


def _gimbal(s: ChannelSink, r: dict[str, Any]) -> dict[str, Any] | None:
    g = r.get("gimbal")
    if g is None:
        return None
    return {"pitch_deg": _num(math.degrees(float(g[0])), 2), "yaw_deg": _num(math.degrees(float(g[1])), 2)}


def _arrival(s: ChannelSink, r: dict[str, Any]) -> dict[str, Any]:
    """The arrival test this tick and what it read (companion.app_records.arrival_inputs); a
    log from before the latter were recorded has them null (``fallback`` too: not known)."""
    a = r.get("arrival") or {}
    v = a.get("velocity")
    fallback = a.get("fallback")
    return {"condition": bool(a.get("condition")), "max_abs_delta": _num(a.get("max_abs_delta")),
            "window_s": _num(a.get("window_s"), 3) or 0.0,
            "velocity": vec(v, 4) if v is not None and None not in v else None,
            "speed": _num(a.get("speed"), 4), "tick_speed": _num(a.get("tick_speed"), 4),
            "fallback": None if fallback is None else bool(fallback),
            "velocity_sigma": _num(a.get("velocity_sigma"), 4)}


def _scene(s: ChannelSink, r: dict[str, Any]) -> dict[str, Any]:
    t = float(r["t"])
    entities = []
    axis = r.get("axis")
    fov = s._info.get("fov_deg")
    if axis is not None and fov is not None:
        entities.append(scene.cone(t, axis, float(fov)))
    tr = r.get("tracked")
    if tr:
        entities.append(scene.rays("tracked", t, tr["ids"], tr["bearings"], labels=False))
    return {"deletions": [], "entities": entities}


def _scene_home(s: ChannelSink, r: dict[str, Any]) -> dict[str, Any] | None:
    """The home rays: static, so sent rarely (an entity stays until replaced)."""
    ids, home = s._info.get("landmark_ids"), s._info.get("home_bearings")
    if not ids or not home:
        return None
    return {"deletions": [], "entities": [scene.rays("home", float(r["t"]), ids, home)]}


def _tf(s: ChannelSink, r: dict[str, Any]) -> dict[str, Any]:
    tf = scene.frame_transform(float(r["t"]))
    del tf["timestamp"]  # added back by _tick
    return tf


_BUILDERS: list[tuple[str, Any]] = [
    ("/tf", _tf),
    ("/homing/bearings/home", ChannelSink._home),
    ("/homing/state", _state),
    ("/homing/bearings/measured", _measured),
    ("/homing/bearings/tracked", _tracked),
    ("/homing/field", _field),
    ("/homing/accel", _accel),
    ("/homing/safety", _safety),
    ("/homing/velocity", _velocity),
    ("/homing/gimbal", _gimbal),
    ("/homing/arrival", _arrival),
    ("/homing/scene", _scene),
    ("/homing/scene/home", _scene_home),
]
