"""Bench tasks on a Dask cluster: ``homing bench BENCH --cluster ADDRESS``.

The bench's tasks (:func:`sim.bench.batch.plan_tasks`: batches of episodes, one
batch key each) are submitted to a Dask distributed scheduler as calls of the same
task function the local run uses (:func:`sim.bench.batch.run_task`). Each finished
task's metrics go into their episodes' slots as it arrives (``as_completed``), so
the table and the ``--per-episode`` file are exactly those of an in-process run
(``tests/integration/test_bench_cluster.py``).

Why Dask distributed rather than Ray: what a user of a lab cluster has is a batch
scheduler (SLURM, PBS, SGE) or a few machines reachable by SSH, and a Python
environment. Dask's scheduler and workers are pure-Python packages installed into
that same environment (``pip install 'homing[cluster]'``), started by a job script
(``dask scheduler`` on one node, ``dask worker tcp://HOST:8786`` on the others), by
``dask-jobqueue`` from inside a SLURM/PBS allocation, or by ``dask ssh``; the bench
only needs the scheduler's address. Ray brings its own cluster runtime (a head node
with its object store and GCS, ``ray start`` on every node, its own autoscaler): a
good fit for a cluster run as a Ray cluster, more to set up where there is none.

``ADDRESS`` ``local`` starts a cluster on this machine: ``--processes`` worker
processes (default: all cores) of one thread each, every scheduler, nanny and worker
bound to 127.0.0.1, no dashboards.

Progress and failures: the progress line counts episodes as tasks finish. When a
worker is lost mid-bench (its process killed, its node gone) the scheduler runs its
unfinished tasks again on the other workers (up to ``distributed.scheduler.
allowed-failures`` times, then the bench fails with ``KilledWorker``); the log
names the worker lost. A task's result is taken once, when its future completes, so
a rerun is never counted twice. A task that raises is retried ``retries`` times,
then the bench stops with its error.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Sequence
from typing import IO, Any

from sim.bench.batch import BATCH_SIZE, Engine, plan_tasks, run_task
from sim.lockstep.engine import EpisodeSpec

Task = Callable[[Sequence[EpisodeSpec], Engine], list[dict[str, Any]]]

CONNECT_TIMEOUT_S = 30.0
"""How long to wait for a scheduler and for its first worker."""


class ClusterError(RuntimeError):
    """The cluster could not be reached or the bench could not finish on it."""


def run_on_cluster(
    specs: Sequence[EpisodeSpec],
    address: str,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    engine: Engine = "batched",
    batch_size: int = BATCH_SIZE,
    log: IO[str] | None = None,
    retries: int = 1,
    task: Task = run_task,
) -> tuple[list[dict[str, Any]], int]:
    """Every spec's metrics, in input order, computed on a Dask cluster; and the worker count.

    Parameters
    ----------
    specs
        The episodes.
    address
        A scheduler address (``tcp://HOST:8786``), or ``local`` (module docstring).
    workers
        With ``local``: worker processes (default: all cores).
    progress
        ``progress(done, total)`` as tasks finish.
    engine, batch_size
        As :func:`sim.bench.batch.run_many`.
    log
        Where to say which workers joined and which were lost (None: nowhere).
    retries
        Times a task that raised is submitted again.
    task
        The task function (tests pass one that kills its worker once).

    Raises
    ------
    ClusterError
        Dask is not installed, the scheduler cannot be reached or has no worker, or a
        task failed for good.
    """
    try:
        import distributed  # noqa: PLC0415 (optional dependency)
    except ImportError as exc:
        raise ClusterError("Dask distributed is not installed (pip install 'homing[cluster]')"
                           ) from exc
    dask: Any = distributed  # untyped calls
    cluster: Any = None
    try:
        if address == "local":
            cluster = dask.LocalCluster(
                n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                host="127.0.0.1", scheduler_port=0, dashboard_address=None,
                worker_dashboard_address=None, silence_logs=logging.ERROR)
            client = dask.Client(cluster, timeout=CONNECT_TIMEOUT_S)
        else:
            client = dask.Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        if cluster is not None:
            cluster.close()
        raise ClusterError(f"cannot reach the scheduler: {exc}") from exc
    try:
        try:
            client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
        except TimeoutError as exc:
            raise ClusterError(f"no worker joined within {CONNECT_TIMEOUT_S:g} s") from exc
        return _run(client, dask.as_completed, specs, progress, engine, batch_size, log, retries,
                    task)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _run(client: Any, as_completed: Any, specs: Sequence[EpisodeSpec],
         progress: Callable[[int, int], None] | None, engine: Engine, batch_size: int,
         log: IO[str] | None, retries: int, task: Task) -> tuple[list[dict[str, Any]], int]:
    tasks = plan_tasks(specs, engine, batch_size)
    seen = set(client.scheduler_info()["workers"])
    most = len(seen)
    _say(log, f"cluster: {len(seen)} workers, {len(tasks)} tasks of up to {batch_size} episodes")
    futures = {
        client.submit(task, [specs[i] for i in idxs], engine, key=f"homing-bench-{n}",
                      pure=False, retries=retries): n
        for n, idxs in enumerate(tasks)
    }
    results: list[dict[str, Any] | None] = [None] * len(specs)
    done = 0
    for future in as_completed(futures):
        n = futures[future]
        if future.status != "finished":
            error = future.exception()
            for other in futures:
                other.cancel()
            raise ClusterError(f"task {n} ({len(tasks[n])} episodes) failed: "
                               f"{type(error).__name__}: {error}")
        out = future.result()
        for idx, metrics in zip(tasks[n], out, strict=True):
            if results[idx] is not None:
                raise ClusterError(f"episode {idx} came back twice")
            results[idx] = metrics
        done += len(tasks[n])
        now = set(client.scheduler_info()["workers"])
        for lost in sorted(seen - now):
            _say(log, f"cluster: worker {lost} lost; the scheduler runs its tasks again")
        for joined in sorted(now - seen):
            _say(log, f"cluster: worker {joined} joined")
        seen = now
        most = max(most, len(now))
        if progress:
            progress(done, len(specs))
    return [r for r in results if r is not None], most


def _say(log: IO[str] | None, text: str) -> None:
    if log is not None:
        log.write(f"\r{text}\n")
        log.flush()
