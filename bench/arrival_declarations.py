"""Declarations flown in lockstep with and without the arrival test's still-now clause (issue 21).

For each world, random starts (:func:`sim.lockstep.scenarios.random_starts`, the standard
bench's 5-15 m, 5 deg inside the cone) are flown by :func:`sim.bench.batch.run_many` (the
batched engine, the mission as the world names it, the world's autopilot errors on) at each
camera noise, twice: with the clause (the mission's ``arrival.still_now`` set true; it is off
by default) and without it (false: the halves-only test, the default). Printed
per row: declared, the truth speed at declaration (max, p99, how many at or above 0.2 m/s:
metric ``speed_at_declaration_m_s``), the farthest declaration (``error_at_declaration_m``)
and the median time to declare (from the batched recorder).

``--variant NAME:KEY=VALUE[,KEY=VALUE...]`` (repeatable) flies the mission's ``arrival`` keys set
so instead (e.g. ``--variant "px4 candidate:still_now=true,max_speed=0.5"``; ``--variant
"as the mission:"`` for the world's mission as it is), each row beside the others on the same
starts and noise seeds.

Run: ``.venv/bin/python bench/arrival_declarations.py --world px4_sih --starts 40 --seed 7``
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import msgspec
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.bench.batch import run_many  # noqa: E402
from sim.lockstep.engine import EpisodeSpec  # noqa: E402
from sim.lockstep.metrics import BatchRecorder  # noqa: E402
from sim.lockstep.scenarios import random_starts  # noqa: E402
from sim.lockstep.world import World, load_world  # noqa: E402


def _with_declared_time(finish: Any) -> Any:
    """BatchRecorder.finish_rows plus each episode's declaration time (s; not a metric of the
    interface, so the bench reads it from the recorder)."""

    def finish_rows(self: BatchRecorder, rows: np.ndarray) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = finish(self, rows)
        for m, n in zip(out, np.flatnonzero(rows) if rows.dtype == bool else rows, strict=True):
            t = float(self.declared_time_s[n])
            m["declared_time_s"] = None if np.isnan(t) else t
        return out

    return finish_rows


BatchRecorder.finish_rows = _with_declared_time(BatchRecorder.finish_rows)  # type: ignore[method-assign]


def with_still_now(world: World, on: bool) -> World:
    """``world`` with its mission's ``arrival.still_now`` set to ``on``."""
    return with_arrival(world, {"still_now": on})


def with_arrival(world: World, keys: Mapping[str, Any]) -> World:
    """``world`` with its mission's ``arrival`` keys in ``keys`` replaced (the decoded values'
    types: bool, float)."""
    m = world.mission
    arrival = msgspec.structs.replace(m.file.arrival, **keys)
    mission = replace(m, file=msgspec.structs.replace(m.file, arrival=arrival))
    return replace(world, mission=mission)


def parse_variant(text: str) -> tuple[str, dict[str, Any]]:
    """``NAME:KEY=VALUE,...`` -> (NAME, {KEY: value}); values ``true`` / ``false`` or numbers."""
    name, _, body = text.partition(":")
    keys: dict[str, Any] = {}
    for item in filter(None, body.split(",")):
        key, _, value = item.partition("=")
        low = value.strip().lower()
        keys[key.strip()] = low == "true" if low in ("true", "false") else float(value)
    return name, keys


def summary(ms: list[dict[str, Any]]) -> str:
    d = [m for m in ms if m["declared_arrived"]]
    if not d:
        return f"declared 0/{len(ms)}"
    sp = np.array([m["speed_at_declaration_m_s"] for m in d], dtype=float)
    er = np.array([m["error_at_declaration_m"] for m in d], dtype=float)
    tt = np.array([m["declared_time_s"] for m in d], dtype=float)
    return (f"declared {len(d)}/{len(ms)} ({100 * len(d) / len(ms):.1f} %), truth speed max "
            f"{sp.max():.3f} p99 {np.percentile(sp, 99):.3f} m/s, >= 0.2 m/s: "
            f"{int((sp >= 0.2).sum())}, farthest {er.max():.3f} m, median time "
            f"{np.median(tt):.1f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", nargs="+", default=["px4_sih"])
    ap.add_argument("--starts", type=int, default=40)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.5])
    ap.add_argument("--episode-seed", type=int, default=0,
                    help="episode n draws its noise from seed EPISODE_SEED + n (starts with the "
                         "same noise converge to the same flight near home: vary both)")
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--variant", action="append", default=[], metavar="NAME:KEY=VALUE,...",
                    help="fly the mission's arrival keys set so (repeat); default: the still-now "
                         "clause on and off")
    args = ap.parse_args()
    variants = ([parse_variant(v) for v in args.variant] if args.variant else
                [("still-now clause", {"still_now": True}), ("halves only", {"still_now": False})])
    for name in args.world:
        world = load_world(ROOT / "configs" / "worlds" / f"{name}.yaml")
        starts = random_starts(world, args.starts, seed=args.seed)
        for noise in args.noise:
            for label, keys in variants:
                w = with_arrival(world, keys)
                specs = [EpisodeSpec(world=w, seed=args.episode_seed + n, start_m=s,
                                     noise_deg=noise) for n, s in enumerate(starts)]
                out = run_many(specs, processes=args.processes)
                print(f"{name} noise {noise} deg, {args.starts} starts (seed {args.seed}, episodes "
                      f"{args.episode_seed}+), "
                      f"{label:16s}: {summary(out)}", flush=True)


if __name__ == "__main__":
    main()
