"""Many lockstep episodes on all cores: ``run_many(specs) -> metrics``.

The episode function is :func:`sim.lockstep.engine.run_episode`, unchanged, so a
cluster engine could map it the same way. Specs travel to worker processes
by pickling (worlds are frozen values; controllers are named by string).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from typing import Any

from sim.lockstep.engine import EpisodeSpec, run_episode


def episode_metrics(spec: EpisodeSpec) -> dict[str, Any]:
    """One episode's metrics plus its simulated time (``sim_time_s``)."""
    result = run_episode(spec)
    return {**result.metrics, "sim_time_s": round(result.sim_time_s, 3)}


def run_many(
    specs: Sequence[EpisodeSpec],
    processes: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every spec, in order of the input, on ``processes`` workers (default: all cores).

    ``progress(done, total)`` is called as episodes finish.
    """
    n = processes or os.cpu_count() or 1
    total = len(specs)
    if n <= 1 or total <= 1:
        out = []
        for k, spec in enumerate(specs):
            out.append(episode_metrics(spec))
            if progress:
                progress(k + 1, total)
        return out
    results: list[dict[str, Any] | None] = [None] * total
    ctx = mp.get_context("fork")
    with ctx.Pool(n) as pool:
        for done, (idx, metrics) in enumerate(
            pool.imap_unordered(_indexed, list(enumerate(specs)), chunksize=1), start=1
        ):
            results[idx] = metrics
            if progress:
                progress(done, total)
    return [r for r in results if r is not None]


def _indexed(item: tuple[int, EpisodeSpec]) -> tuple[int, dict[str, Any]]:
    return item[0], episode_metrics(item[1])
