"""``homing log FILE``: the text summary of a flight (either format, and the truth if given)."""

from __future__ import annotations

import bisect
import math
from collections import Counter
from typing import Any

from companion.logs.reader import Flight, Series

FAULT_EVENTS = ("overrun", "send_error")


def state_durations(fl: Flight) -> list[tuple[str, float, float]]:
    """(state, start, duration s) in order, from the transitions (the first state from the
    first tick) to the end of the log."""
    end = fl.end_t
    start = fl.start_t
    if end is None or start is None:
        return []
    spans: list[tuple[str, float]] = []
    states = fl.series.get("state")
    first = states.v[0] if states and states.v else (fl.transitions[0][1] if fl.transitions else None)
    if first is not None:
        spans.append((str(first), start))
    for t, _frm, to, _why in fl.transitions:
        spans.append((to, t))
    out = []
    for i, (state, t0) in enumerate(spans):
        t1 = spans[i + 1][1] if i + 1 < len(spans) else end
        out.append((state, t0, max(0.0, t1 - t0)))
    return out


def _at(s: Series, t: float) -> Any:
    """The value of ``s`` nearest in time to ``t`` (None if empty)."""
    if not s.t:
        return None
    i = bisect.bisect_left(s.t, t)
    if i == len(s.t) or (i > 0 and t - s.t[i - 1] < s.t[i] - t):
        i -= 1
    return s.v[i]


def _extreme(s: Series | None, pick: Any, key: Any = float) -> float | None:
    if s is None:
        return None
    values = [key(v) for v in s.v if v is not None]
    return pick(values) if values else None


def summarise(fl: Flight) -> dict[str, Any]:
    """The summary as data (``homing log --json``)."""
    start = fl.start_t
    arrived = next((t for t, _f, to, _w in fl.transitions if to == "ARRIVED"), None)
    out: dict[str, Any] = {
        "files": fl.sources, "ticks": fl.ticks,
        "duration_s": None if start is None or fl.end_t is None else round(fl.end_t - start, 3),
        "states": [{"state": s, "from_s": round(t0 - (start or t0), 3), "duration_s": round(d, 3)}
                   for s, t0, d in state_durations(fl)],
        "arrived": arrived is not None,
        "arrival_after_s": None if arrived is None or start is None else round(arrived - start, 3),
        "final_state": fl.transitions[-1][2] if fl.transitions else None,
        "declaration_error_m": None,
        "min_fov_margin_deg": _extreme(fl.series.get("fov_margin_deg"), min),
        "min_safety_margin_deg": _extreme(fl.series.get("safety_margin_deg"), min),
        "max_speed_m_s": _extreme(fl.series.get("speed"), max),
        "max_accel_m_s2": _extreme(fl.series.get("accel_setpoint"), max,
                                   lambda v: math.sqrt(sum(x * x for x in v))),
        "faults": {}, "truncated": fl.truncated,
    }
    dist = fl.truth.get("distance_m")
    if arrived is not None and dist is not None and dist.t:
        d = _at(dist, arrived)
        out["declaration_error_m"] = None if d is None else round(float(d), 4)
    if dist is not None and dist.t:
        out["final_distance_m"] = round(float(dist.v[-1]), 4)
    counts = Counter(name for _t, name, _d in fl.events)
    faults = {name: counts[name] for name in FAULT_EVENTS if counts[name]}
    aborts = sum(1 for _t, _f, to, _w in fl.transitions if to == "ABORT")
    if aborts:
        faults["abort"] = aborts
    unconfirmed = sum(1 for _t, name, d in fl.events if name == "handover" and "confirmed=False" in d)
    if unconfirmed:
        faults["handover_unconfirmed"] = unconfirmed
    out["faults"] = faults
    return out


def _fmt(x: float | None, unit: str, digits: int = 2) -> str:
    return "-" if x is None else f"{x:.{digits}f} {unit}"


def render(fl: Flight, s: dict[str, Any]) -> str:
    """The summary as the text ``homing log`` prints."""
    ticks = f", {s['ticks']} ticks" if s["ticks"] else ""
    lines = [f"{', '.join(s['files'])}: {_fmt(s['duration_s'], 's', 1)}{ticks}"
             + (f" (landmarks {', '.join(fl.header['landmark_ids'])})"
                if fl.header.get("landmark_ids") else "")]
    if s["truncated"]:
        lines.append(f"  cut short: {s['truncated']}")
    lines.append("  states:")
    for st in s["states"]:
        lines.append(f"    {st['from_s']:8.2f} s  {st['state']:<10} {st['duration_s']:8.2f} s")
    for t, frm, to, why in fl.transitions:
        lines.append(f"    at {t - (fl.start_t or t):8.2f} s  {frm} -> {to} ({why})")
    if s["arrived"]:
        err = s["declaration_error_m"]
        lines.append(f"  arrival declared after {s['arrival_after_s']:.2f} s"
                     + (f"; {err:.3f} m from home (truth)" if err is not None
                        else " (no truth given: error unknown)"))
    else:
        lines.append("  no arrival declared")
    if s.get("final_distance_m") is not None:
        lines.append(f"  final distance to home (truth): {s['final_distance_m']:.3f} m")
    lines.append(f"  min FOV margin {_fmt(s['min_fov_margin_deg'], 'deg')}; min safety margin "
                 f"{_fmt(s['min_safety_margin_deg'], 'deg')}; max speed "
                 f"{_fmt(s['max_speed_m_s'], 'm/s')}; max accel sent {_fmt(s['max_accel_m_s2'], 'm/s^2')}")
    faults = s["faults"]
    lines.append("  faults: " + (", ".join(f"{k} {v}" for k, v in faults.items()) if faults else "none"))
    return "\n".join(lines)
