"""Many lockstep episodes on all cores: ``run_many(specs) -> metrics``.

Two engines fly the episodes: ``batched`` (the default,
:func:`sim.lockstep.batched.run_batched`: episodes grouped into batches that
advance together) and ``scalar`` (:func:`sim.lockstep.engine.run_episode`, one
episode at a time, the reference). Both give the same metrics episode by episode
(``tests/unit/sim/lockstep/test_batched.py``).

Work is cut into tasks (:func:`plan_tasks`): with the batched engine a task is one
batch of episodes of one batch key, at most ``batch_size`` of them; with the scalar
engine a task is one episode. The tasks run on worker processes here, or on a Dask
cluster (:mod:`sim.bench.cluster`), with :func:`run_task` as the one task function.
Specs travel to the workers by pickling (worlds are frozen values; controllers are
picklable factories).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from typing import Any, Literal

from sim.lockstep.batched import batch_key, run_batched
from sim.lockstep.engine import EpisodeSpec, run_episode

Engine = Literal["batched", "scalar"]
ENGINES: tuple[Engine, ...] = ("batched", "scalar")

BATCH_SIZE = 512
"""Episodes per batch (one task) by default: wide enough that a tick's array operations
cost about 2 us per episode (``bench/speed.py``), small enough for two dozen tasks on a
standard bench's group."""


def episode_metrics(spec: EpisodeSpec) -> dict[str, Any]:
    """One episode's metrics plus its simulated time (``sim_time_s``), scalar engine."""
    result = run_episode(spec)
    return {**result.metrics, "sim_time_s": round(result.sim_time_s, 3)}


def run_task(specs: Sequence[EpisodeSpec], engine: Engine = "batched") -> list[dict[str, Any]]:
    """The task function: every spec's metrics and ``sim_time_s``, in input order."""
    if engine == "scalar":
        return [episode_metrics(s) for s in specs]
    return [{**r.metrics, "sim_time_s": round(r.sim_time_s, 3)} for r in run_batched(specs)]


def plan_tasks(specs: Sequence[EpisodeSpec], engine: Engine = "batched",
               batch_size: int = BATCH_SIZE) -> list[list[int]]:
    """The tasks: lists of indices into ``specs``, largest first.

    Batched: the specs of one batch key (:func:`sim.lockstep.batched.batch_key`) in
    near-equal chunks of at most ``batch_size``; specs that cannot be batched are tasks
    of one. Scalar: one spec per task.
    """
    if engine == "scalar":
        return [[n] for n in range(len(specs))]
    groups: dict[Any, list[int]] = {}
    singles: list[list[int]] = []
    for n, spec in enumerate(specs):
        key = batch_key(spec)
        if key is None:
            singles.append([n])
        else:
            groups.setdefault(key, []).append(n)
    tasks: list[list[int]] = []
    for members in groups.values():
        parts = -(-len(members) // batch_size)
        size = -(-len(members) // parts)
        tasks += [members[lo:lo + size] for lo in range(0, len(members), size)]
    tasks.sort(key=len, reverse=True)
    return tasks + singles


def run_many(
    specs: Sequence[EpisodeSpec],
    processes: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    engine: Engine = "batched",
    batch_size: int = BATCH_SIZE,
) -> list[dict[str, Any]]:
    """Run every spec, in order of the input, on ``processes`` workers (default: all cores).

    ``progress(done, total)`` is called as tasks finish (episodes done so far).
    """
    n = processes or os.cpu_count() or 1
    total = len(specs)
    tasks = plan_tasks(specs, engine, batch_size)
    results: list[dict[str, Any] | None] = [None] * total
    done = 0
    if n <= 1 or len(tasks) <= 1:
        for task in tasks:
            for idx, metrics in zip(task, run_task([specs[i] for i in task], engine), strict=True):
                results[idx] = metrics
            done += len(task)
            if progress:
                progress(done, total)
        return [r for r in results if r is not None]
    ctx = mp.get_context("fork")
    with ctx.Pool(min(n, len(tasks))) as pool:
        work = [(task, [specs[i] for i in task], engine) for task in tasks]
        for task, out in pool.imap_unordered(_indexed, work, chunksize=1):
            for idx, metrics in zip(task, out, strict=True):
                results[idx] = metrics
            done += len(task)
            if progress:
                progress(done, total)
    return [r for r in results if r is not None]


def _indexed(item: tuple[list[int], list[EpisodeSpec], Engine]) -> tuple[list[int], list[dict[str, Any]]]:
    return item[0], run_task(item[1], item[2])
