"""``--runs N``: one row a flight and the verdict against the targets, from the runs' summaries.

A row is read from a flight's summary (:func:`bench.sitl.measure.measure`, plus the exit status
and, on a set-up failure, the error): whether the companion declared arrival, the true distance
from home (m) and the true speed (m/s) at the declaration, the time to declare (s after the
companion's first HOMING, the summary's time 0), the first mode the autopilot reached after
ARRIVED, and the machine's 1-minute load average when the flight began. The targets are the
issue's: every run declared within 0.3 m of home, under 0.2 m/s, within 60 s. Pure functions;
:func:`bench.sitl.cli.main` prints their lines.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Targets:
    """What every run must meet: declared within ``radius_m`` (m) of home, at a true speed under
    ``speed_m_s`` (m/s), within ``time_s`` (s) of the first HOMING."""

    radius_m: float = 0.3
    speed_m_s: float = 0.2
    time_s: float = 60.0


TARGETS = Targets()


@dataclass(frozen=True)
class RunRow:
    """One flight of ``--runs``: its number (from 1), the script's exit status for it, and what
    the summary says (None where the flight did not get that far)."""

    run: int
    exit_status: int
    declared: bool
    error_m: float | None
    speed_m_s: float | None
    time_s: float | None
    handover: str | None
    load_1min: float | None
    note: str = ""
    companion_cpu: float | None = None
    """The companion's CPU while homing, % of one core (summary ``companion.cpu_percent_homing``)."""


def row_from_summary(run: int, exit_status: int, summary: dict[str, Any]) -> RunRow:
    """The row of one flight from its summary dict (see the module docstring)."""
    declared = bool(summary.get("declared"))
    load = summary.get("load_average") or {}
    start = load.get("start") if isinstance(load, dict) else None
    if summary.get("error"):
        note = f"{summary.get('phase', 'set-up')}: {summary['error']}"
    else:
        note = "; ".join(summary.get("not_done") or [])
    return RunRow(run=run, exit_status=exit_status, declared=declared,
                  error_m=summary.get("error_at_declaration_m") if declared else None,
                  speed_m_s=summary.get("speed_at_declaration_m_s") if declared else None,
                  time_s=summary.get("declared_time_s") if declared else None,
                  handover=(summary.get("handover") or {}).get("mode"),
                  load_1min=float(start[0]) if start else None, note=note,
                  companion_cpu=(summary.get("companion") or {}).get("cpu_percent_homing"))


def misses(row: RunRow, targets: Targets = TARGETS) -> list[str]:
    """Why ``row`` misses the targets (empty: it meets them). A figure that is missing (None)
    although the run declared counts as a miss: it cannot be shown to meet the target."""
    if not row.declared:
        return ["not declared"]
    why = []
    if row.error_m is None or row.error_m > targets.radius_m:
        why.append(f"error {_f(row.error_m, 3)} m > {targets.radius_m:g} m")
    if row.speed_m_s is None or row.speed_m_s >= targets.speed_m_s:
        why.append(f"speed {_f(row.speed_m_s, 3)} m/s >= {targets.speed_m_s:g} m/s")
    if row.time_s is None or row.time_s > targets.time_s:
        why.append(f"time {_f(row.time_s, 1)} s > {targets.time_s:g} s")
    return why


def table_lines(rows: list[RunRow], targets: Targets = TARGETS) -> list[str]:
    """The runs as a Markdown table (one line a run), ready to paste into docs/results.md."""
    out = ["| run | declared | error at declaration (m) | truth speed at declaration (m/s) "
           "| time to declare (s) | hand-over mode | companion CPU (%) | load (1 min) | exit "
           "| meets targets |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        why = misses(r, targets)
        verdict = "yes" if not why else "no: " + "; ".join(why)
        if r.note and why:
            verdict += f" ({r.note})"
        out.append(f"| {r.run} | {'yes' if r.declared else 'no'} | {_f(r.error_m, 3)} | "
                   f"{_f(r.speed_m_s, 3)} | {_f(r.time_s, 1)} | {r.handover or '-'} | "
                   f"{_f(r.companion_cpu, 1)} | {_f(r.load_1min, 1)} | {r.exit_status} | "
                   f"{verdict} |")
    return out


def summary_line(rows: list[RunRow], wanted: int, targets: Targets = TARGETS) -> str:
    """One line: how many of the ``wanted`` runs met the targets, and PASS only when all did
    (a run that never flew, e.g. after Ctrl-C, counts as missed)."""
    met = [r for r in rows if not misses(r, targets)]
    declared = [r for r in rows if r.declared]
    ok = len(met) == wanted and len(rows) == wanted
    worst = ""
    if declared:
        errs = [r.error_m for r in declared if r.error_m is not None]
        speeds = [r.speed_m_s for r in declared if r.speed_m_s is not None]
        times = [r.time_s for r in declared if r.time_s is not None]
        worst = (f"; worst declared: {_f(max(errs) if errs else None, 3)} m, "
                 f"{_f(max(speeds) if speeds else None, 3)} m/s, {_f(max(times) if times else None, 1)} s")
    return (f"targets (every run declared within {targets.radius_m:g} m, under {targets.speed_m_s:g} "
            f"m/s, within {targets.time_s:g} s): {len(met)} of {wanted} runs met them, "
            f"{len(declared)} of {wanted} declared{worst}: {'PASS' if ok else 'FAIL'}")


def _f(x: float | None, digits: int) -> str:
    return "-" if x is None else f"{x:.{digits}f}"
