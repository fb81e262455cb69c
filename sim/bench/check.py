"""``homing check BENCH.yaml``: validate a bench file and say what it would run."""

from __future__ import annotations

from pathlib import Path

from sim.bench.command import load_bench
from sim.bench.peers import applies_to


def check_bench(path: Path) -> int:
    """Load ``path`` as ``homing bench`` does (every key, every world, the seeded starts)
    and print its worlds and episode count; exit status 0 (a bad file raises ConfigError)."""
    bench = load_bench(path)
    bf = bench.file
    conditions = len(bf.noise_deg) * len(bf.dropout) * len(bf.vehicle_errors)
    episodes = sum(
        len(starts) * conditions * sum(1 for c in bf.controllers if applies_to(c, world.vehicle.model))
        for world, starts in zip(bench.worlds, bench.starts, strict=True))
    print(f"{path}: bench OK ({len(bench.worlds)} worlds, "
          f"{conditions} conditions, {len(bf.controllers)} controllers: {episodes} episodes)")
    for world, starts in zip(bench.worlds, bench.starts, strict=True):
        print(f"  {world.source}: {len(world.landmark_ids)} landmarks, {world.dim}-D, "
              f"{len(starts)} starts")
    return 0
