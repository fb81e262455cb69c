"""Declarations per world and camera noise, from a ``homing bench --json OUT --per-episode`` file.

    .venv/bin/python bench/declarations.py bench/results/standard_mission_px4_2026-12-24_part*.json.gz \\
        [--controller mission] [--radius 0.3] [--speed 0.2]

(several files: the parts of one run, ``homing bench --first-start``, taken together)

One line per (world, noise): episodes, arrived, declared, the farthest and fastest declaration
(truth: ``error_at_declaration_m``, ``speed_at_declaration_m_s``), how many declarations were
farther than ``--radius`` m or faster than ``--speed`` m/s, and the episodes with a FOV
violation; then the same over every world per noise. Issue 21's targets for the declaration:
none farther than 0.3 m or faster than 0.2 m/s, >= 99.5 % declared at 0 and 0.5 deg.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

from sim.bench.merge import read_result


def _row(eps: list[dict[str, Any]], radius: float, speed: float) -> str:
    declared = [e for e in eps if e["declared_arrived"]]
    errs = [float(e["error_at_declaration_m"] or 0.0) for e in declared]
    speeds = [float(e["speed_at_declaration_m_s"] or 0.0) for e in declared]
    n = len(eps)
    arrived = sum(bool(e["arrived"]) for e in eps)
    fov = sum(int(e["fov_violations"]) > 0 for e in eps)
    far = f"{max(errs):.3f}" if errs else "-"
    fast = f"{max(speeds):.3f}" if speeds else "-"
    return (f"{n:5d} {100 * arrived / n:7.1f}% {100 * len(declared) / n:7.1f}% {far:>7} "
            f"{fast:>7} {sum(x > radius for x in errs):5d} {sum(x > speed for x in speeds):5d} "
            f"{fov:5d}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("json", type=Path, nargs="+",
                   help="homing bench --json OUT --per-episode files (.gz ok), one run's parts")
    p.add_argument("--controller", default="mission", help="the row's controller (mission)")
    p.add_argument("--radius", type=float, default=0.3, help="farthest allowed declaration, m")
    p.add_argument("--speed", type=float, default=0.2, help="fastest allowed declaration, m/s")
    args = p.parse_args(argv)
    results = [read_result(path) for path in args.json]
    result = results[0]
    eps = [e for r in results for e in r.get("per_episode", [])
           if e["controller"] == args.controller]
    if not eps:
        print(f"{args.json[0]}: no per-episode records of controller {args.controller!r}",
              file=sys.stderr)
        return 2
    groups: dict[tuple[str, float], list[dict[str, Any]]] = defaultdict(list)
    for e in eps:
        groups[(Path(e["world"]).name, float(e["noise_deg"]))].append(e)
        groups[("all worlds", float(e["noise_deg"]))].append(e)
    print(f"# {result['bench']}, controller {args.controller}: far > {args.radius:g} m, "
          f"fast > {args.speed:g} m/s (truth at the declaration)")
    print(f"{'world':26} {'noise':>5} {'n':>5} {'arrived':>8} {'declared':>8} {'farthest':>7} "
          f"{'fastest':>7} {'far':>5} {'fast':>5} {'FOV':>5}")
    keys = sorted(groups, key=lambda k: (k[0] == "all worlds", k[0], k[1]))
    for world, noise in keys:
        print(f"{world:26} {noise:5g} {_row(groups[(world, noise)], args.radius, args.speed)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
