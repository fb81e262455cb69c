"""The standard bench's own episodes recorded and the arrival test replayed over them (issue 21).

``bench/arrival_replay.py`` records random starts of one world; this records chosen episodes of
a bench file (``homing bench`` builds them: the same worlds, starts, seeds, noise, dropout and
error profile) with the scalar engine (:func:`sim.lockstep.engine.run_episode`, the batched
engine's reference: the same metrics episode by episode), the arrival test never declaring (a
flight does not depend on the test before its declaration), and keeps, per control tick, what
the test sees (the law's step and the velocity it is given), the velocity the autopilot
reported, the inertial filter's velocity and 1-sigma, the tracker's bearings and rates, the
gain schedule's inverse ranges, and the truth (position, velocity). ``why`` then replays the
monitor as built, prints each declaration's window clause by clause, and the terms a
candidate clause would read.

Run::

    .venv/bin/python bench/arrival_bench_replay.py record configs/bench/standard_mission_px4.yaml \\
        --world paper_fig3_3d --noise 0 --starts 25 --out /tmp/arrive/fig3_3d_n0.pkl
    .venv/bin/python bench/arrival_bench_replay.py why /tmp/arrive/fig3_3d_n0.pkl

(``--only START`` records one start; ``--controller`` the bench's controller, ``mission``.)
"""

from __future__ import annotations

import argparse
import pickle
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from companion.core.arrival import ArrivalMonitor, ArrivalThresholds  # noqa: E402
from companion.core.field import FieldValue  # noqa: E402


@dataclass
class Tick:
    """One control tick: the test's inputs, the context a candidate reads, the truth."""

    t: float
    field: FieldValue | None
    all_visible: bool
    arrival_condition: bool
    velocity: np.ndarray          # what the test was given (NED m/s)
    report: np.ndarray            # the autopilot's report
    inertial: np.ndarray | None   # the filter's velocity (None: no filter)
    sigma: float                  # its velocity 1-sigma (inf: not running)
    scale_k: float                # its range scale error k
    u: np.ndarray | None          # tracked bearings (k, d), mission order
    rates: np.ndarray | None      # their rates (k, d), 1/s
    rho: np.ndarray | None        # the schedule's inverse ranges (k,), 1/m
    pos: np.ndarray               # truth, world frame relative to nothing (see home)
    vel: np.ndarray
    tick_speed: float | None = None  # the every-tick clause's speed the engine gave (None: none)


_TICKS: list[Tick] = []
_CTX: dict[str, Any] = {}


class _Recorder:
    """The engine's ArrivalMonitor replaced: records each step, never declares."""

    def __init__(self, thresholds: ArrivalThresholds, smoothing: str = "window") -> None:
        _TICKS.clear()

    def update(self, t_s: float, step: Any, velocity_m_s: np.ndarray,
               tick_speed_m_s: float | None = None) -> bool:
        inert = _CTX.get("inertial")
        tracked = _CTX.get("tracked")
        report = _CTX.get("report")
        u = rates = rho = None
        x = None
        sigma, k = float("inf"), float("nan")
        if inert is not None:
            f = inert.filter
            d = f.dim
            x = np.array(f.x[d:2 * d], float)
            sigma = float(f.velocity_sigma())
            k = float(f.x[3 * d])
            rho = np.array(inert.ranges.rho, float)
            if tracked is not None:
                from companion.core.safety import mission_rows  # noqa: PLC0415
                u, rr, _, _, mask = mission_rows(tracked, inert._index, d)
                u = np.where(mask[:, None], u, np.nan)
                rates = np.where(mask[:, None], rr, np.nan)
        _TICKS.append(Tick(t_s, step.field, bool(step.all_visible), bool(step.arrival_condition),
                           np.array(velocity_m_s, float),
                           np.array(report if report is not None else velocity_m_s, float),
                           x, sigma, k, u, rates, rho, np.zeros(0), np.zeros(0),
                           tick_speed_m_s))
        return False

    def reset(self) -> None:
        pass


def _fly(spec: Any) -> list[Tick]:
    import sim.lockstep.engine as engine  # noqa: PLC0415
    from companion.core.inertial_velocity import TrackedInertial  # noqa: PLC0415
    from sim.lockstep.metrics import EpisodeRecorder  # noqa: PLC0415

    class Inertial(TrackedInertial):
        def __init__(self, *a: Any, **kw: Any) -> None:
            super().__init__(*a, **kw)
            _CTX["inertial"] = self

        def step(self, tracked: Any, velocity_m_s: Any) -> Any:
            _CTX["tracked"] = tracked
            _CTX["report"] = np.array(velocity_m_s, float)
            return super().step(tracked, velocity_m_s)

    _CTX.clear()
    engine.ArrivalMonitor = _Recorder  # type: ignore[misc,assignment]
    engine.TrackedInertial = Inertial  # type: ignore[misc]
    truth: list[tuple[np.ndarray, np.ndarray]] = []
    original = EpisodeRecorder.sample

    def sample(self: Any, t_s: float, position_m: Any, velocity_m_s: Any, cmd: Any) -> None:
        truth.append((np.array(position_m, float), np.array(velocity_m_s, float)))
        original(self, t_s, position_m, velocity_m_s, cmd)

    EpisodeRecorder.sample = sample  # type: ignore[method-assign]
    engine.run_episode(spec)
    out = []
    for k, (p, v) in zip(_TICKS, truth, strict=True):
        k.pos, k.vel = p, v
        out.append(k)
    return out


def record(bench_path: Path, world: str, noise: list[float], dropout: list[float] | None,
           starts: int, controller: str, only: list[int] | None, processes: int,
           max_time: float | None) -> list[dict[str, Any]]:
    """Fly the chosen episodes of ``bench_path`` with the test never declaring."""
    from dataclasses import replace  # noqa: PLC0415

    from sim.bench.command import load_bench  # noqa: PLC0415

    bench = load_bench(bench_path, starts_override=starts)
    chosen = []
    for spec, case in bench.cases():
        if (Path(case.world).stem != world or case.controller != controller
                or float(case.noise_deg) not in noise
                or (dropout is not None and float(case.dropout) not in dropout)
                or (only is not None and case.start_index not in only)):
            continue
        chosen.append((spec if max_time is None else replace(spec, max_time_s=max_time), case))
    with ProcessPoolExecutor(processes) as ex:
        flights = list(ex.map(_fly, [s for s, _ in chosen]))
    out = []
    for (spec, case), ticks in zip(chosen, flights, strict=True):
        out.append({"case": {"world": world, "start": case.start_index,
                             "noise": float(case.noise_deg), "dropout": float(case.dropout)},
                    "ticks": ticks, "home": spec.world.home_m.copy(), "mission": spec.world.mission})
    return out


class _Step:
    def __init__(self, k: Tick) -> None:
        self.field = k.field
        self.all_visible = k.all_visible
        self.arrival_condition = k.arrival_condition


def replay(ep: dict[str, Any], factory: Any = ArrivalMonitor) -> dict[str, Any]:
    """The first declaration of ``factory``'s monitor over a recorded flight (the tick index
    ``i`` too)."""
    from companion.config import homing_params  # noqa: PLC0415

    params = homing_params(ep["mission"])
    mon = factory(params.arrival, ep["mission"].arrival.smoothing)
    for i, k in enumerate(ep["ticks"]):
        if mon.update(k.t, _Step(k), k.velocity, getattr(k, "tick_speed", None)):
            return {"declared": True, "t": k.t, "i": i,
                    "error": float(np.linalg.norm(k.pos - ep["home"])),
                    "speed": float(np.linalg.norm(k.vel))}
    return {"declared": False}


def summarize(res: list[dict[str, Any]]) -> str:
    d = [r for r in res if r["declared"]]
    if not d:
        return f"declared 0/{len(res)}"
    sp = np.array([r["speed"] for r in d])
    er = np.array([r["error"] for r in d])
    tt = np.array([r["t"] for r in d])
    return (f"declared {len(d)}/{len(res)}, fast(>0.2) {int((sp > 0.2).sum())} max "
            f"{sp.max():.3f}, far(>0.3) {int((er > 0.3).sum())} max {er.max():.3f}, "
            f"T median {np.median(tt):.1f} s")


def why(ep: dict[str, Any], r: dict[str, Any], hold_s: float, dt: float) -> str:
    """The window of a declaration: truth, the test's velocity, the filter, the bearings."""
    ticks = ep["ticks"]
    i = r["i"]
    lo = max(0, i - round(hold_s / dt))
    win = ticks[lo:i + 1]
    tv = np.array([np.linalg.norm(k.vel) for k in win])
    gv = np.array([np.linalg.norm(k.velocity) for k in win])
    rv = np.array([np.linalg.norm(k.report) for k in win])
    k = ticks[i]
    ranges = (np.linalg.norm(ep["mission"].landmarks_m - k.pos, axis=1)
              if hasattr(ep["mission"], "landmarks_m") else None)
    lines = [f"  {ep['case']} declared t {r['t']:.2f} err {r['error']:.3f} m speed "
             f"{r['speed']:.3f} m/s",
             f"    truth |v| window mean {tv.mean():.3f} max {tv.max():.3f}; |mean v| "
             f"{np.linalg.norm(np.mean([k.vel for k in win], axis=0)):.3f}",
             f"    test's velocity |v| window mean {gv.mean():.3f} max {gv.max():.3f} last "
             f"{gv[-1]:.3f}; |mean| {np.linalg.norm(np.mean([k.velocity for k in win], axis=0)):.3f}",
             f"    report |v| mean {rv.mean():.3f} last {rv[-1]:.3f}; sigma {k.sigma:.3f} k "
             f"{k.scale_k:.3f}"]
    ts = [w.tick_speed for w in win if getattr(w, "tick_speed", None) is not None]
    if ts:
        lines.append(f"    every-tick speed max {max(ts):.3f} last {ts[-1]:.3f} "
                     f"(truth max {tv.max():.3f})")
    if k.rates is not None and k.rho is not None:
        rate = np.linalg.norm(k.rates, axis=1)
        lines.append(f"    rates |du/dt| {np.round(rate, 4).tolist()} rho {np.round(k.rho, 3).tolist()}"
                     f" range*rate {np.round(rate / k.rho, 3).tolist()}")
    if ranges is not None:
        lines.append(f"    true ranges {np.round(ranges, 2).tolist()}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("bench", type=Path)
    r.add_argument("--world", required=True)
    r.add_argument("--noise", type=float, nargs="+", default=[0.0])
    r.add_argument("--dropout", type=float, nargs="+", default=None)
    r.add_argument("--starts", type=int, default=25)
    r.add_argument("--only", type=int, nargs="+", default=None)
    r.add_argument("--controller", default="mission")
    r.add_argument("--processes", type=int, default=2)
    r.add_argument("--max-time", type=float, default=None)
    r.add_argument("--out", type=Path, required=True)
    w = sub.add_parser("why")
    w.add_argument("pkl", type=Path, nargs="+")
    w.add_argument("--speed", type=float, default=0.2)
    w.add_argument("--radius", type=float, default=0.3)
    args = ap.parse_args()
    if args.cmd == "record":
        eps = record(args.bench, args.world, args.noise, args.dropout, args.starts,
                     args.controller, args.only, args.processes, args.max_time)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_bytes(pickle.dumps(eps))
        print(f"{len(eps)} episodes -> {args.out}")
        return
    for path in args.pkl:
        eps = pickle.loads(path.read_bytes())
        res = [replay(e) for e in eps]
        print(f"{path}: {summarize(res)}")
        for e, x in zip(eps, res, strict=True):
            if x["declared"] and (x["speed"] > args.speed or x["error"] > args.radius):
                m = e["mission"]
                dt = 1.0 / m.control.rate_hz
                print(why(e, x, m.arrival.hold_s, dt))


if __name__ == "__main__":
    main()
