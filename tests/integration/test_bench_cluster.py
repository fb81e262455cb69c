"""``homing bench --cluster``: a local multi-process Dask cluster gives exactly the rows and
episodes of the in-process bench, and a worker killed mid-bench costs a rerun, not a
double count.

Each test starts its own LocalCluster (two worker processes, everything on
127.0.0.1, no dashboard) through ``run_on_cluster``, which closes it when the bench
ends.
"""

from __future__ import annotations

import io
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("distributed")

import cloudpickle

from sim.bench.batch import Engine, run_many, run_task
from sim.bench.cluster import run_on_cluster
from sim.bench.command import load_bench, run_bench
from sim.lockstep.engine import EpisodeSpec

QUICK = Path(__file__).resolve().parents[2] / "configs" / "bench" / "quick.yaml"
MARKER_ENV = "HOMING_TEST_KILL_MARKER"

# The workers unpickle the task function below by value (they cannot import tests/).
cloudpickle.register_pickle_by_value(sys.modules[__name__])


def small_bench() -> Any:
    bench = load_bench(QUICK, starts_override=1)
    import msgspec  # noqa: PLC0415

    return type(bench)(file=msgspec.structs.replace(bench.file, max_time_s=4.0),
                       source=bench.source, worlds=bench.worlds, starts=bench.starts)


def test_cluster_bench_gives_the_rows_and_episodes_of_the_in_process_bench() -> None:
    bench = small_bench()
    here = run_bench(bench, processes=1, progress=False)

    there = run_bench(bench, processes=2, progress=False, cluster="local", batch_size=4)

    assert there["processes"] == 2
    assert there["rows"] == here["rows"]
    assert there["per_episode"] == here["per_episode"]
    assert there["episodes"] == len(bench.episodes()) > 8


def kill_once_then_run(specs: Sequence[EpisodeSpec], engine: Engine,
                       marker: str) -> list[dict[str, Any]]:
    """The bench task, except that the first call anywhere kills its worker process."""
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return run_task(specs, engine)
    os.write(fd, str(os.getpid()).encode())
    os.close(fd)
    os._exit(3)


def test_a_lost_workers_batch_is_rerun_and_counted_once(tmp_path: Path) -> None:
    specs = small_bench().episodes()
    here = run_many(specs, processes=1)
    marker = str(tmp_path / "killed")
    log = io.StringIO()

    def task(s: Sequence[EpisodeSpec], engine: Engine) -> list[dict[str, Any]]:
        return kill_once_then_run(s, engine, marker)

    there, _ = run_on_cluster(specs, "local", workers=2, engine="batched", batch_size=3,
                              log=log, task=task)

    assert Path(marker).exists()  # a worker did die inside a task
    assert there == here
    assert "lost" in log.getvalue()
