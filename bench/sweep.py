"""Sweep accel_gain, damping and guard_margin for the default (robust) field and report the
Pareto front of median arrival time against FOV margin (issue 6, part 4).

    .venv/bin/python bench/sweep.py --json bench/results/sweep.json --plot bench/results/sweep.png

Every setting flies the same episodes in lockstep (``sim.bench.batch.run_many``, all cores,
the batched engine unless ``--engine scalar``):
``--worlds`` random worlds (``sim.lockstep.scenarios.random_world``: 3-8 landmarks, home 8-20 m up,
100 deg FOV) x ``--starts`` admissible random starts 5-15 m from home, camera noise
``--noise-deg`` with the worlds' 2 % dropouts, the mission's tracker, limits (max_accel 3 m/s²,
max_speed 5 m/s) and arrival test. Per setting: arrival rate (truth at rest within 0.3 m of
home for 1 s within 120 s), median and p90 time to arrival, and the FOV margin (the field of
view minus the widest pairwise angle the camera saw): the worst over all episodes and the
median of the episodes' minima, and the most margin an episode spent beyond what its two
ends force (the smaller of its margins at the start and at home, minus its minimum): the
start's and home's geometry are the same for every setting, so this is the part the gains
decide. Also the median path length over the straight line, the farthest arrival
declaration from home (truth), and the median over episodes of the peak speed and of the peak
commanded acceleration.

The fronts: among the settings that arrive from at least ``--min-rate`` of the episodes, those
that no other such setting beats on both median time (lower) and a margin measure (the median
of the episodes' minima, the worst, the margin spent beyond the ends).
Prints the tables; asserts nothing.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from companion.core.measurement import bearings_from
from sim.bench.batch import ENGINES, run_many
from sim.bench.command import ProgressLine, machine
from sim.lockstep.engine import EpisodeSpec
from sim.lockstep.laws import TunedField
from sim.lockstep.metrics import fov_margin_deg
from sim.lockstep.scenarios import random_starts, random_world
from sim.lockstep.world import World

Setting = tuple[float, float, float]
"""(accel_gain, damping, guard_margin)."""


def floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x.strip()]


def margin_at_deg(world: World, position_m: np.ndarray) -> float:
    """The FOV margin at a position (a start, home): geometry, whatever the controller does."""
    return fov_margin_deg(bearings_from(position_m, world.landmarks_m), math.radians(world.camera.fov_deg))


def mission_default(world: World) -> Setting:
    """The mission's own (accel_gain, damping, guard_margin): what the worlds fly by default."""
    m = world.mission
    return (m.control.accel_gain, m.control.damping, m.field.guard_margin)


def setting_of(r: dict[str, Any]) -> Setting:
    return (r["accel_gain"], r["damping"], r["guard_margin"])


def summarise(setting: Setting, ms: list[dict[str, Any]],
              start_margins: list[float], home_margins: list[float]) -> dict[str, Any]:
    times = [float(m["time_to_arrival_s"]) for m in ms if m["arrived"]]
    margins = [float(m["min_fov_margin_deg"]) for m in ms if m["min_fov_margin_deg"] is not None]
    # Below the smaller of the start's and home's own margins: what the trajectory spent beyond
    # what its two ends force (an overshoot past home toward the landmarks, a swing sideways).
    excess = [max(0.0, min(s, h) - float(m["min_fov_margin_deg"]))
              for m, s, h in zip(ms, start_margins, home_margins, strict=True)
              if m["min_fov_margin_deg"] is not None]
    declared = [float(m["error_at_declaration_m"]) for m in ms if m["declared_arrived"]]
    paths = [float(m["path_length_m"]) / float(m["straight_line_m"]) for m in ms
             if m["arrived"] and float(m["straight_line_m"]) > 0]
    return {
        "accel_gain": setting[0], "damping": setting[1], "guard_margin": setting[2],
        "n": len(ms), "arrived": len(times), "rate": len(times) / len(ms),
        "t50_s": float(np.median(times)) if times else None,
        "t90_s": float(np.percentile(times, 90)) if times else None,
        "worst_margin_deg": min(margins) if margins else None,
        "median_margin_deg": float(np.median(margins)) if margins else None,
        "max_margin_excess_deg": max(excess) if excess else None,
        "max_declaration_error_m": max(declared) if declared else None,
        "median_path_ratio": float(np.median(paths)) if paths else None,
        "median_peak_speed_m_s": float(np.median([float(m["max_speed_mps"]) for m in ms])),
        "median_peak_accel_cmd_m_s2": float(np.median([float(m["max_accel_cmd_mps2"]) for m in ms])),
        "fov_violating": sum(int(m["fov_violations"]) > 0 for m in ms),
    }


FRONTS = (("median_margin_deg", True, "median of the episodes' smallest FOV margin, deg"),
          ("worst_margin_deg", True, "smallest FOV margin over all episodes, deg"),
          ("max_margin_excess_deg", False, "most margin spent beyond the ends, deg"))
"""The margin measures a front is drawn against: (key, higher is better, axis label)."""


def pareto(rows: list[dict[str, Any]], min_rate: float, key: str = "median_margin_deg",
           higher: bool = True) -> list[dict[str, Any]]:
    """Rows with rate >= min_rate not dominated on (t50 lower, ``key`` better)."""
    ok = [r for r in rows if r["rate"] >= min_rate and r["t50_s"] is not None and r[key] is not None]
    sign = 1.0 if higher else -1.0

    def dominated(r: dict[str, Any]) -> bool:
        return any(o["t50_s"] <= r["t50_s"] and sign * o[key] >= sign * r[key]
                   and (o["t50_s"] < r["t50_s"] or sign * o[key] > sign * r[key]) for o in ok)

    return sorted((r for r in ok if not dominated(r)), key=lambda r: r["t50_s"])


def line(r: dict[str, Any], mark: str = "") -> str:
    def f(x: float | None, d: int = 1) -> str:
        return "-" if x is None else f"{x:.{d}f}"

    return (f"| {r['accel_gain']:g} | {r['damping']:g} | {r['guard_margin']:g} | "
            f"{r['arrived']}/{r['n']} | {f(r['t50_s'])} | {f(r['t90_s'])} | "
            f"{f(r['worst_margin_deg'])} | {f(r['median_margin_deg'])} | {f(r['max_margin_excess_deg'])} | "
            f"{f(r['median_path_ratio'], 2)} | {f(r['max_declaration_error_m'], 2)} | "
            f"{f(r['median_peak_speed_m_s'], 2)} | {f(r['median_peak_accel_cmd_m_s2'], 2)} | "
            f"{r['fov_violating']} |{mark}")


HEADER = ("| accel_gain | damping | guard_margin | arrived | T50 s | T90 s | worst FOV margin deg "
          "| median FOV margin deg | margin spent beyond the ends deg | path/L | max decl. err m "
          "| peak speed m/s | peak accel cmd m/s² | FOV-violating |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")


def plot(rows: list[dict[str, Any]], out: Path, min_rate: float, default: Setting) -> None:
    import matplotlib  # noqa: PLC0415 (only with --plot)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, axes = plt.subplots(1, len(FRONTS), figsize=(6 * len(FRONTS), 5))
    margins = sorted({r["guard_margin"] for r in rows})
    markers = "os^Dv"
    for ax, (key, higher, label) in zip(axes, FRONTS, strict=True):
        for n, gm in enumerate(margins):
            pts = [r for r in rows if r["guard_margin"] == gm and r["t50_s"] is not None]
            good = [r for r in pts if r["rate"] >= min_rate]
            bad = [r for r in pts if r["rate"] < min_rate]
            ax.scatter([r["t50_s"] for r in good], [r[key] for r in good],
                       marker=markers[n % len(markers)], label=f"guard_margin {gm:g}", alpha=0.8)
            ax.scatter([r["t50_s"] for r in bad], [r[key] for r in bad], marker=markers[n % len(markers)],
                       facecolors="none", edgecolors="grey", alpha=0.6)
        front = pareto(rows, min_rate, key, higher)
        ax.plot([r["t50_s"] for r in front], [r[key] for r in front], "k--", lw=1, label="Pareto front")
        for r in front:
            ax.annotate(f"{r['accel_gain']:g}/{r['damping']:g}/{r['guard_margin']:g}",
                        (r["t50_s"], r[key]), fontsize=7, xytext=(4, 3), textcoords="offset points")
        d = [r for r in rows if setting_of(r) == default]
        if d and d[0]["t50_s"] is not None:
            ax.scatter([d[0]["t50_s"]], [d[0][key]], s=160, facecolors="none", edgecolors="red", lw=2,
                       label="mission default {:g}/{:g}/{:g}".format(*default))
        ax.set_xlabel("median time to arrival, s")
        ax.set_ylabel(label + ("" if higher else " (lower is better)"))
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"robust field, accel_gain / damping / guard_margin (hollow grey: arrived < {min_rate:.0%})")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main() -> None:
    p = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    p.add_argument("--worlds", type=int, default=4)
    p.add_argument("--starts", type=int, default=4)
    p.add_argument("--noise-deg", type=float, default=0.5)
    p.add_argument("--start-margin-deg", type=float, default=5.0,
                   help="starts keep every landmark this far inside the cone (1 = near the edge)")
    p.add_argument("--accel-gain", type=floats, default=floats("2,3,4.5"))
    p.add_argument("--damping", type=floats, default=floats("0.8,1.2,1.8"))
    p.add_argument("--guard-margin", type=floats, default=floats("0,0.01,0.03"))
    p.add_argument("--min-rate", type=float, default=0.9)
    p.add_argument("--processes", type=int, default=None)
    p.add_argument("--engine", choices=ENGINES, default="batched",
                   help="batched (default) or scalar (the reference); the same metrics")
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--plot", type=Path, default=None)
    args = p.parse_args()

    episodes = []
    for k in range(args.worlds):
        w = random_world(300 + k, noise_deg=args.noise_deg)
        episodes += [(w, n, s) for n, s in enumerate(
            random_starts(w, args.starts, seed=k, margin_deg=args.start_margin_deg))]
    default = mission_default(episodes[0][0])
    settings = list(itertools.product(args.accel_gain, args.damping, args.guard_margin))
    if default not in settings:
        settings.append(default)
    specs = [EpisodeSpec(world=w, seed=n, start_m=s, noise_deg=args.noise_deg,
                         law=TunedField("robust", accel_gain=g, damping_per_s=c, guard_margin=m))
             for (g, c, m) in settings for (w, n, s) in episodes]
    print(f"{len(settings)} settings x {len(episodes)} episodes = {len(specs)} lockstep episodes",
          flush=True)
    t0 = time.time()
    ms = run_many(specs, processes=args.processes, progress=ProgressLine(label="sweep"),
                  engine=args.engine)
    wall = time.time() - t0
    per = len(episodes)
    starts = [margin_at_deg(w, s) for (w, _, s) in episodes]
    homes = [margin_at_deg(w, w.home_m) for (w, _, _) in episodes]
    rows = [summarise(s, ms[n * per:(n + 1) * per], starts, homes) for n, s in enumerate(settings)]

    print(f"\nAll settings ({per} episodes each, noise {args.noise_deg} deg):\n{HEADER}")
    for r in sorted(rows, key=lambda r: (r["guard_margin"], r["accel_gain"], r["damping"])):
        print(line(r, " default" if setting_of(r) == default else ""))
    fronts = {}
    for key, higher, label in FRONTS:
        fronts[key] = pareto(rows, args.min_rate, key, higher)
        print(f"\nPareto front (arrived >= {args.min_rate:.0%}): median time against {label}:\n{HEADER}")
        for r in fronts[key]:
            print(line(r, " default" if setting_of(r) == default else ""))
    print(f"\n({wall:.0f} s wall, {len(specs)} episodes)")
    if args.json:
        args.json.write_text(json.dumps({"machine": machine(), "args": {
            k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
            "wall_s": round(wall, 1), "rows": rows, "fronts": fronts}, indent=1))
    if args.plot:
        plot(rows, args.plot, args.min_rate, default)


if __name__ == "__main__":
    main()
