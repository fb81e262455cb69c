"""Replay arrival tests over recorded lockstep flights (issue 21: a declaration that is true).

Before its declaration, a lockstep flight does not depend on the arrival test (the test only
reads the law's steps; the declaration hands over). So each start is flown once with the test
never declaring (:class:`Recorder` replaces the engine's :class:`ArrivalMonitor`), every control
tick's inputs to the test (v, v*, the delta_ij, visibility, the reported velocity) and the
truth (position, velocity) recorded; then any candidate test is replayed over the recording and
its first declaration gives what the flown test would have: declared, the truth error and speed
then, the time to declare. The flown engine (:func:`sim.bench.batch.run_many`, the metrics'
``speed_at_declaration_m_s``) confirms the chosen test (``--confirm``).

Run: ``.venv/bin/python bench/arrival_replay.py --world px4_sih --starts 40 --seed 7``
(writes the recordings to ``--cache`` and reuses them; ``--candidates FILE``: a Python file
whose ``CANDS`` maps names to monitor classes, replayed beside the monitor as built). The
recordings stop at ``--max-time`` (40 s by default is not the worlds' 120 s): a test that
declares later counts as undeclared here; bench/arrival_declarations.py flies the full time.
"""

from __future__ import annotations

import argparse
import pickle
import sys
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from companion.core.arrival import ArrivalMonitor, ArrivalThresholds  # noqa: E402
from companion.core.field import FieldValue  # noqa: E402

WORLDS = ROOT / "configs" / "worlds"


@dataclass(frozen=True)
class Tick:
    """One control tick as the arrival test sees it (a LawStep) plus the truth."""

    t: float
    field: FieldValue | None
    all_visible: bool
    arrival_condition: bool
    vel_report: np.ndarray
    accel: np.ndarray | None
    pos: np.ndarray
    vel: np.ndarray


_TICKS: list[Tick] = []


class Recorder:
    """The engine's ArrivalMonitor replaced: records each step, never declares."""

    def __init__(self, thresholds: ArrivalThresholds, smoothing: str = "window") -> None:
        self.thresholds = thresholds
        _TICKS.clear()

    def update(self, t_s: float, step: Any, velocity_m_s: np.ndarray) -> bool:
        acc = step.accel_ned_m_s2
        _TICKS.append(Tick(t_s, step.field, bool(step.all_visible), bool(step.arrival_condition),
                           np.array(velocity_m_s, float),
                           None if acc is None else np.array(acc, float),
                           np.zeros(0), np.zeros(0)))
        return False

    def reset(self) -> None:
        pass


def _fly(args: tuple[str, int, list[float], float, float]) -> dict[str, Any]:
    world_name, seed, start, noise, max_time = args
    import sim.lockstep.engine as engine  # noqa: PLC0415
    from sim.lockstep.metrics import EpisodeRecorder  # noqa: PLC0415
    from sim.lockstep.world import load_world  # noqa: PLC0415

    engine.ArrivalMonitor = Recorder  # type: ignore[misc,assignment]
    truth: list[tuple[np.ndarray, np.ndarray]] = []
    original = EpisodeRecorder.sample

    def sample(self: Any, t_s: float, position_m: Any, velocity_m_s: Any, cmd: Any) -> None:
        truth.append((np.array(position_m, float), np.array(velocity_m_s, float)))
        original(self, t_s, position_m, velocity_m_s, cmd)

    EpisodeRecorder.sample = sample  # type: ignore[method-assign]
    world = load_world(WORLDS / f"{world_name}.yaml")
    spec = engine.EpisodeSpec(world=world, seed=seed, start_m=np.asarray(start), noise_deg=noise,
                              max_time_s=max_time)
    engine.run_episode(spec)
    ticks = [Tick(k.t, k.field, k.all_visible, k.arrival_condition, k.vel_report, k.accel, p, v)
             for k, (p, v) in zip(_TICKS, truth, strict=True)]
    return {"ticks": ticks, "home": world.home_m.copy(), "mission": world.mission,
            "radius": world.file.arrival_radius_m}


def record(world_name: str, starts: int, seed: int, noise: float, max_time: float,
           cache: Path, processes: int) -> list[dict[str, Any]]:
    """Fly (or load) ``starts`` random starts of ``world_name`` at ``noise`` deg."""
    path = cache / f"{world_name}_s{seed}_n{starts}_noise{noise}_t{max_time:g}.pkl"
    if path.exists():
        out: list[dict[str, Any]] = pickle.loads(path.read_bytes())
        return out
    from sim.lockstep.scenarios import random_starts  # noqa: PLC0415
    from sim.lockstep.world import load_world  # noqa: PLC0415

    world = load_world(WORLDS / f"{world_name}.yaml")
    xs = random_starts(world, starts, seed=seed)
    jobs = [(world_name, n, list(map(float, x)), noise, max_time) for n, x in enumerate(xs)]
    with ProcessPoolExecutor(processes) as ex:
        out = list(ex.map(_fly, jobs))
    cache.mkdir(parents=True, exist_ok=True)
    path.write_bytes(pickle.dumps(out))
    return out


class _Step:
    def __init__(self, k: Tick) -> None:
        self.field = k.field
        self.all_visible = k.all_visible
        self.arrival_condition = k.arrival_condition
        self.accel_ned_m_s2 = k.accel


MonitorFactory = Callable[[ArrivalThresholds, str], Any]


def replay(episode: dict[str, Any], factory: MonitorFactory) -> dict[str, Any]:
    """The first declaration of ``factory``'s monitor over a recorded flight."""
    from companion.config import homing_params  # noqa: PLC0415

    params = homing_params(episode["mission"])
    mon = factory(params.arrival, episode["mission"].arrival.smoothing)
    for k in episode["ticks"]:
        if mon.update(k.t, _Step(k), k.vel_report):
            return {"declared": True, "t": k.t,
                    "error": float(np.linalg.norm(k.pos - episode["home"])),
                    "speed": float(np.linalg.norm(k.vel))}
    return {"declared": False}


def summarize(results: list[dict[str, Any]]) -> str:
    d = [r for r in results if r["declared"]]
    if not d:
        return f"declared 0/{len(results)}"
    sp = np.array([r["speed"] for r in d])
    er = np.array([r["error"] for r in d])
    tt = np.array([r["t"] for r in d])
    return (f"declared {len(d)}/{len(results)} ({100 * len(d) / len(results):.1f} %), "
            f"speed max {sp.max():.3f} p99 {np.percentile(sp, 99):.3f} m/s, "
            f">=0.2 m/s: {int((sp >= 0.2).sum())}, error max {er.max():.3f} m "
            f"(>0.3: {int((er > 0.3).sum())}), T median {np.median(tt):.1f} s")


def candidates(path: Path | None) -> Iterator[tuple[str, MonitorFactory]]:
    """The monitor as built, then ``path``'s ``CANDS`` (name -> monitor class), if given."""
    yield "current", ArrivalMonitor
    if path is not None:
        import importlib.util  # noqa: PLC0415
        spec = importlib.util.spec_from_file_location("arrival_candidates", path)
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        yield from mod.CANDS.items()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="px4_sih")
    ap.add_argument("--starts", type=int, default=40)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.5])
    ap.add_argument("--max-time", type=float, default=40.0)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--cache", type=Path, default=Path("/tmp/arrival_replay"))
    ap.add_argument("--candidates", type=Path, default=None,
                    help="a Python file whose CANDS maps names to monitor classes")
    args = ap.parse_args()
    for noise in args.noise:
        eps = record(args.world, args.starts, args.seed, noise, args.max_time, args.cache,
                     args.processes)
        for name, factory in candidates(args.candidates):
            res = [replay(e, factory) for e in eps]
            print(f"{args.world} noise {noise} deg {name:28s} {summarize(res)}", flush=True)


if __name__ == "__main__":
    main()
