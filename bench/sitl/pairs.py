"""Paired flights on PX4 SITL: truth bearings against rendered frames, handed over at one boot time.

PX4 SIH seeds its sensor noise once at start (``srand(1234)``), so two flights handed over at the
same time S on the autopilot's boot clock (``bench/sitl_flight.py --engage-at-s S``) meet the
same estimator errors: a truth flight (``--camera truth``) and a render flight (``--camera
render``) at one S are a fair pair. This module runs such pairs and prints them as one table.

``python -m bench.sitl.pairs run OUT --at 130 150 140 [-- SITL_FLIGHT_ARGS...]``: for each S, one
flight of each camera (truth first at the 1st, 3rd, ... S, render first at the others, so a load
drift hits both), each a separate ``bench/sitl_flight.py --runs 1`` process holding ``--lock``
(an exclusive ``flock`` on a file, released between flights so another series can fly), in
``OUT/atS-CAMERA``; a flight whose summary is there already is not flown again (a series can be
resumed). After each flight the arrival test is replayed on its log
(:func:`bench.sitl.declare_wait.replay`). Then, or with ``python -m bench.sitl.pairs table OUT``,
the table.

Per pair the table gives each flight's declaration (error from home, m, and true speed, m/s, at
it; time to declare, s after the first HOMING), the hand-over on the boot clock (s), and for the
render flight the detector's latency during homing (median of its p50, largest p99, ms) and its
CPU (% of one core); then the ratio of the two times to declare (render / truth). The summary
line gives the ratios' mean, median and geometric mean and the ratio of the mean times; the
verdict is on the ratio of the mean times (the render series' mean time to declare within 20 %
of the truth series' over the same pairs: at most 1.2). The mean of the ratios is printed but
not judged: it is asymmetric (a pair twice as slow and one twice as fast average 1.25, not 1),
so it calls two series that are the same flight by flight in distribution "slower". A pair
whose two hand-overs differ by more than :data:`FAIR_HANDOVER_S` on the boot clock (a set-up
that ended after S) is not a fair pair and is left out of the ratios, as is one where either
flight did not declare (no ratio to take).
Pure functions but :func:`run_series` and :func:`main`; a measurement aid, not a test.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import os
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench.sitl import REPO

CAMERAS = ("truth", "render")
FAIR_HANDOVER_S = 1.0
"""Two flights of a pair handed over further apart than this (s, boot clock) are not paired."""
TARGET_RATIO = 1.2
"""Render's time to declare at most 20 % above truth's."""
RADIUS_M = 0.3
"""The declaration target: within this of home (m)."""


@dataclass(frozen=True)
class Side:
    """One flight of a pair, from its summary (None where the flight did not get that far)."""

    declared: bool
    error_m: float | None = None
    speed_m_s: float | None = None
    time_s: float | None = None
    engaged_boot_s: float | None = None
    load_start: float | None = None
    load_end: float | None = None
    detect_p50_ms: float | None = None
    detect_p99_ms: float | None = None
    detect_cpu_percent: float | None = None
    nospeed_time_s: float | None = None
    """The replay's declaration without the reported-speed clause (s), when it found one."""
    note: str = ""


@dataclass(frozen=True)
class Pair:
    """The two flights handed over at ``at_s`` (s, boot clock); ``first`` the camera flown first."""

    at_s: float
    truth: Side | None
    render: Side | None
    first: str = "truth"


def side_from_summary(summary: dict[str, Any], replay: dict[str, Any] | None = None) -> Side:
    """The :class:`Side` of a ``bench/sitl_flight.py`` flight summary (``OUT/run-1/summary.json``)
    and, optionally, its arrival replay (:func:`bench.sitl.declare_wait.replay`)."""
    declared = bool(summary.get("declared"))
    load = summary.get("load_average") or {}
    start, end = load.get("start"), load.get("end")
    det = summary.get("detect") or {}
    lat = det.get("latency_ms_homing") or {}
    if summary.get("error"):
        note = f"{summary.get('phase', 'set-up')}: {summary['error']}"
    else:
        note = "; ".join(summary.get("not_done") or [])
    return Side(declared=declared,
                error_m=summary.get("error_at_declaration_m") if declared else None,
                speed_m_s=summary.get("speed_at_declaration_m_s") if declared else None,
                time_s=summary.get("declared_time_s") if declared else None,
                engaged_boot_s=summary.get("engaged_at_boot_s"),
                load_start=float(start[0]) if start else None,
                load_end=float(end[0]) if end else None,
                detect_p50_ms=lat.get("p50_median"), detect_p99_ms=lat.get("p99_max"),
                detect_cpu_percent=det.get("cpu_percent"),
                nospeed_time_s=(replay or {}).get("declared_without_speed_clause_s"), note=note)


def fair(pair: Pair, tol_s: float = FAIR_HANDOVER_S) -> bool:
    """Both flights handed over within ``tol_s`` (s) of each other on the boot clock."""
    t, r = pair.truth, pair.render
    if t is None or r is None or t.engaged_boot_s is None or r.engaged_boot_s is None:
        return False
    return abs(t.engaged_boot_s - r.engaged_boot_s) <= tol_s


def ratio(pair: Pair, tol_s: float = FAIR_HANDOVER_S) -> float | None:
    """Render's time to declare over truth's, for a fair pair (hand-overs within ``tol_s``, s)
    where both declared (else None)."""
    t, r = pair.truth, pair.render
    if not fair(pair, tol_s) or t is None or r is None or t.time_s is None or r.time_s is None:
        return None
    if t.time_s <= 0.0:
        return None
    return r.time_s / t.time_s


@dataclass(frozen=True)
class Verdict:
    """The series against the targets: the ratios of the fair pairs where both declared, their
    mean, median and geometric mean, the ratio of the two mean times over those pairs, and the render flights
    declared within :data:`RADIUS_M` out of all render flights flown."""

    ratios: list[float]
    mean_ratio: float | None
    median_ratio: float | None
    geometric_mean_ratio: float | None
    """exp of the mean log ratio: a pair twice as slow and one twice as fast cancel."""
    ratio_of_means: float | None
    render_within: int
    render_flown: int
    pairs_compared: int
    pairs: int


def verdict(pairs: list[Pair], tol_s: float = FAIR_HANDOVER_S) -> Verdict:
    """:class:`Verdict` of ``pairs`` (module docstring; fair: hand-overs within ``tol_s``, s)."""
    both = [(p, q) for p in pairs if (q := ratio(p, tol_s)) is not None]
    ratios = [q for _, q in both]
    t_times = [p.truth.time_s for p, _ in both if p.truth is not None and p.truth.time_s is not None]
    r_times = [p.render.time_s for p, _ in both if p.render is not None and p.render.time_s is not None]
    renders = [p.render for p in pairs if p.render is not None]
    within = [r for r in renders if r.declared and r.error_m is not None and r.error_m <= RADIUS_M]
    return Verdict(ratios=ratios,
                   mean_ratio=statistics.fmean(ratios) if ratios else None,
                   median_ratio=statistics.median(ratios) if ratios else None,
                   geometric_mean_ratio=statistics.geometric_mean(ratios) if ratios else None,
                   ratio_of_means=(statistics.fmean(r_times) / statistics.fmean(t_times)
                                   if t_times and r_times else None),
                   render_within=len(within), render_flown=len(renders),
                   pairs_compared=len(ratios), pairs=len(pairs))


def table_lines(pairs: list[Pair], tol_s: float = FAIR_HANDOVER_S) -> list[str]:
    """The pairs as a Markdown table, one line a pair, ready for docs/results.md (fair: hand-overs
    within ``tol_s``, s)."""
    out = ["| S (boot s) | first | truth: declared, error (m), speed (m/s), time (s) "
           "| render: declared, error (m), speed (m/s), time (s) | hand-over truth / render (boot s) "
           "| render / truth | render detect p50 / p99 (ms), CPU (%) "
           "| replay without speed clause: truth / render (s) | load truth / render (1 min, start) |",
           "|---|---|---|---|---|---|---|---|---|"]
    for p in pairs:
        q = ratio(p, tol_s)
        why = "" if q is not None else (" (hand-overs apart)" if p.truth and p.render
                                        and not fair(p, tol_s) else "")
        r = p.render
        det = (f"{_f(r.detect_p50_ms, 1)} / {_f(r.detect_p99_ms, 1)}, {_f(r.detect_cpu_percent, 1)}"
               if r is not None else "-")
        out.append(f"| {p.at_s:g} | {p.first} | {_side(p.truth)} | {_side(p.render)} | "
                   f"{_f(p.truth.engaged_boot_s if p.truth else None, 1)} / "
                   f"{_f(r.engaged_boot_s if r else None, 1)} | {_f(q, 2)}{why} | {det} | "
                   f"{_f(p.truth.nospeed_time_s if p.truth else None, 1)} / "
                   f"{_f(r.nospeed_time_s if r else None, 1)} | "
                   f"{_f(p.truth.load_start if p.truth else None, 1)} / "
                   f"{_f(r.load_start if r else None, 1)} |")
    return out


def summary_line(v: Verdict) -> str:
    """One line: the render flights within the radius, the paired ratios against the target."""
    met = (v.render_within == v.render_flown and v.render_flown > 0 and v.ratio_of_means is not None
           and v.ratio_of_means <= TARGET_RATIO)
    return (f"render declared within {RADIUS_M:g} m: {v.render_within} of {v.render_flown}; render / truth "
            f"time to declare over {v.pairs_compared} of {v.pairs} pairs (fair, both declared): mean "
            f"{_f(v.mean_ratio, 2)}, median {_f(v.median_ratio, 2)}, geometric mean "
            f"{_f(v.geometric_mean_ratio, 2)}, ratio of mean times "
            f"{_f(v.ratio_of_means, 2)} (the verdict's; target <= {TARGET_RATIO:g}): "
            f"{'MET' if met else 'NOT MET'}")


def _side(s: Side | None) -> str:
    if s is None:
        return "not flown"
    if not s.declared:
        return "no" + (f" ({s.note})" if s.note else "")
    return f"yes, {_f(s.error_m, 3)}, {_f(s.speed_m_s, 3)}, {_f(s.time_s, 1)}"


def _f(x: float | None, digits: int) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def first_camera(index: int) -> str:
    """Which camera flies first at the ``index``-th S (from 0): truth, render, truth, ..."""
    return CAMERAS[index % 2]


def flight_dir(out: Path, at_s: float, camera: str) -> Path:
    """Where the flight of ``camera`` at ``at_s`` keeps its files (``--out`` of sitl_flight)."""
    return out / f"at{at_s:g}-{camera}"


def load_pairs(out: Path, ats: list[float] | None = None) -> list[Pair]:
    """The pairs flown in ``out`` (every ``atS-CAMERA`` folder, or those of ``ats`` in order); an S
    with neither flight flown yet is left out."""
    if ats is None:
        found = {float(d.name[2:].rsplit("-", 1)[0]) for d in out.glob("at*-*") if d.is_dir()}
        ats = sorted(found)
    pairs = []
    for at in ats:
        sides: dict[str, Side | None] = {}
        mtimes: dict[str, float] = {}
        for cam in CAMERAS:
            run = flight_dir(out, at, cam) / "run-1"
            summary_path = run / "summary.json"
            if not summary_path.is_file():
                sides[cam] = None
                continue
            mtimes[cam] = summary_path.stat().st_mtime
            summary = json.loads(summary_path.read_text(encoding="utf-8"))
            rep_path = flight_dir(out, at, cam) / "declare_wait.json"
            replay = None
            if rep_path.is_file():
                got = json.loads(rep_path.read_text(encoding="utf-8"))
                replay = got[0] if isinstance(got, list) and got else None
            sides[cam] = side_from_summary(summary, replay)
        if not mtimes:
            continue  # neither flown yet
        first = min(mtimes, key=lambda c: mtimes[c]) if len(mtimes) == 2 else "truth"
        pairs.append(Pair(at_s=at, truth=sides["truth"], render=sides["render"], first=first))
    return pairs


def run_series(out: Path, ats: list[float], lock: Path, flight_args: list[str]) -> None:
    """Fly the pairs of ``ats`` into ``out`` (module docstring), one flight per hold of ``lock``."""
    from bench.sitl.declare_wait import replay  # noqa: PLC0415

    log = out / "series.log"
    out.mkdir(parents=True, exist_ok=True)
    for i, at in enumerate(ats):
        order = CAMERAS if first_camera(i) == "truth" else CAMERAS[::-1]
        for cam in order:
            d = flight_dir(out, at, cam)
            if (d / "run-1" / "summary.json").is_file():
                continue
            d.mkdir(parents=True, exist_ok=True)
            cmd = [sys.executable, str(REPO / "bench" / "sitl_flight.py"), *flight_args, "--runs", "1",
                   "--camera", cam, "--engage-at-s", f"{at:g}", "--out", str(d)]
            with lock.open("a") as fh:
                fcntl.flock(fh, fcntl.LOCK_EX)
                _log(log, f"start at {at:g} {cam}: load {_loadavg()}: {' '.join(cmd)}")
                with (d / "stdout.txt").open("w") as so, (d / "stderr.txt").open("w") as se:
                    code = subprocess.call(cmd, stdout=so, stderr=se, cwd=REPO)
                _log(log, f"end at {at:g} {cam}: exit {code}, load {_loadavg()}")
            if (d / "run-1" / "flight.jsonl").is_file() and (d / "run-1" / "samples.json.gz").is_file():
                try:
                    rep = replay(d / "run-1")
                except (OSError, ValueError, KeyError) as exc:
                    _log(log, f"replay at {at:g} {cam}: {exc}")
                else:
                    (d / "declare_wait.json").write_text(json.dumps([rep], indent=1), encoding="utf-8")
            time.sleep(2.0)


def _loadavg() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _log(path: Path, line: str) -> None:
    stamped = f"{time.strftime('%H:%M:%S', time.gmtime())} UTC {line}"
    print(stamped, flush=True)
    with path.open("a", encoding="utf-8") as fh:
        fh.write(stamped + "\n")


def main(argv: list[str] | None = None) -> int:
    """``run OUT --at S ... [-- ARGS]`` or ``table OUT``: the exit status (0; 2 on bad input)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    flight_args: list[str] = []
    if "--" in argv:
        k = argv.index("--")
        argv, flight_args = argv[:k], argv[k + 1:]
    p = argparse.ArgumentParser(prog="python -m bench.sitl.pairs", description=__doc__.splitlines()[0])
    p.add_argument("action", choices=("run", "table"))
    p.add_argument("out", type=Path, help="the series' folder (OUT/atS-CAMERA for each flight)")
    p.add_argument("--at", type=float, nargs="+", default=None,
                   help="run: the hand-over times S (s on the boot clock), one pair each")
    p.add_argument("--lock", type=Path, default=Path("/tmp/homing-sitl-px4.lock"),
                   help="run: held (flock) for each flight, released between them")
    p.add_argument("--json", type=Path, default=None, help="table: also write the pairs and verdict here")
    p.add_argument("--fair-s", type=float, default=FAIR_HANDOVER_S,
                   help="table: a pair's two hand-overs at most this far apart on the boot clock (s) "
                        "count in the ratios (inf: every pair, as two interleaved series)")
    args = p.parse_args(argv)
    if args.action == "run":
        if not args.at:
            p.error("run needs --at S [S ...]")
        base = flight_args or ["--autopilot", "px4", "--launch", "--renice", "-5", "--max-time-s", "90",
                               "--mission", "configs/missions/px4.yaml"]
        run_series(args.out, args.at, args.lock, base)
    if not args.out.is_dir():
        print(f"pairs: {args.out}: no such folder", file=sys.stderr)
        return 2
    pairs = load_pairs(args.out, args.at)
    v = verdict(pairs, args.fair_s)
    print("\n".join([*table_lines(pairs, args.fair_s), "", summary_line(v)]))
    if args.json is not None:
        from dataclasses import asdict  # noqa: PLC0415

        args.json.write_text(json.dumps({"pairs": [asdict(x) for x in pairs], "verdict": asdict(v)},
                                        indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
