"""Why PX4's lockstep twin declares arrival while moving faster than 0.2 m/s (issue 21 section 1).

Four measurements, each a subcommand:

- ``record``: fly random starts of a world in lockstep (the standard bench's kind, as
  bench/arrival_declarations.py) with the arrival test never declaring (a flight does not depend
  on the test before its declaration) and keep, per control tick, what the test reads (v, v*,
  the delta_ij, the reported velocity, the tracked bearings) and the truth (position, velocity).
- ``why FILE``: replay the shipped arrival test (:class:`companion.core.arrival.ArrivalMonitor`,
  the mission's thresholds) over a recording; for each declaration at 0.2 m/s true or faster,
  print each clause's value as a fraction of its threshold, the truth's speed at the declaration,
  0.5 and 1 s before, and the norm of the window's mean true velocity.
- ``oracle FILE``: a bound for any test on a trailing window: declare where the exact mean true
  velocity over the last T s is under a threshold, and count how often the vehicle is then at
  0.2 m/s or faster (ticks within 0.3 m of home after 15 s).
- ``bearing-velocity FILE``: how well the bearings measure the vehicle's velocity over T s: the
  least-squares velocity from the tracked bearings' slopes, with the *true* ranges (an oracle
  the companion does not have), against the true mean velocity.

Run (recordings go to ``--out``)::

    .venv/bin/python bench/arrival_fast.py record --world px4_sih --starts 40 --seed 7 --noise 0.5
    .venv/bin/python bench/arrival_fast.py why /tmp/arrival_fast/px4_sih_s7_e0_n40_noise0.5_t90.pkl
"""

from __future__ import annotations

import argparse
import dataclasses
import pickle
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from companion.config import homing_params  # noqa: E402
from companion.core.arrival import STILL_DELTA_FACTOR, STILL_FACTOR, ArrivalMonitor  # noqa: E402
from companion.core.measurement import angle_between  # noqa: E402

WORLDS = ROOT / "configs" / "worlds"


def _fly(job: tuple[str, int, list[float], float, float]) -> dict[str, Any]:
    world_name, seed, start, noise, max_time = job
    import sim.lockstep.engine as engine  # noqa: PLC0415
    from companion.core.gain_schedule import RangeGainSchedule  # noqa: PLC0415
    from sim.lockstep.metrics import EpisodeRecorder  # noqa: PLC0415
    from sim.lockstep.world import load_world  # noqa: PLC0415

    rows: list[dict[str, Any]] = []
    cur: dict[str, Any] = {}

    class Never:
        """The engine's ArrivalMonitor replaced: keeps the step, never declares."""

        def __init__(self, *_: Any) -> None:
            pass

        def update(self, t: float, step: Any, vel: Any) -> bool:
            fv = step.field
            cur.update(t=t, vis=bool(step.all_visible and fv is not None),
                       v=None if fv is None else np.array(fv.v),
                       vs=None if fv is None else np.array(fv.v_star),
                       d=None if fv is None else np.array(fv.deltas), vr=np.array(vel, float))
            return False

        def reset(self) -> None:
            pass

    engine.ArrivalMonitor = Never  # type: ignore[misc,assignment]
    step_tracked = RangeGainSchedule.step_tracked

    def tracked_too(self: Any, tracked: Any, vel: Any) -> float:
        out = step_tracked(self, tracked, vel)
        u = np.full((len(self._index), 3), np.nan)
        for i, lid in enumerate(tracked.landmark_ids):
            if lid in self._index:
                u[self._index[lid]] = tracked.bearings_ned[i]
        cur["u"] = u
        return out

    RangeGainSchedule.step_tracked = tracked_too  # type: ignore[method-assign]
    sample = EpisodeRecorder.sample

    def with_truth(self: Any, t_s: float, p: Any, v: Any, cmd: Any) -> None:
        rows.append({**cur, "p": np.array(p, float), "vt": np.array(v, float)})
        sample(self, t_s, p, v, cmd)

    EpisodeRecorder.sample = with_truth  # type: ignore[method-assign]
    world = load_world(WORLDS / f"{world_name}.yaml")
    engine.run_episode(engine.EpisodeSpec(world=world, seed=seed, start_m=np.asarray(start),
                                          noise_deg=noise, max_time_s=max_time))
    return {"rows": rows, "home": world.home_m.copy(), "ids": world.mission.landmark_ids,
            "landmarks": np.array([world.landmarks_m[world.landmark_ids.index(i)]
                                   for i in world.mission.landmark_ids]),
            "world": world_name}


def record(a: argparse.Namespace) -> None:
    from sim.lockstep.scenarios import random_starts  # noqa: PLC0415
    from sim.lockstep.world import load_world  # noqa: PLC0415

    world = load_world(WORLDS / f"{a.world}.yaml")
    jobs = [(a.world, a.episode_seed + n, list(map(float, x)), a.noise, a.max_time)
            for n, x in enumerate(random_starts(world, a.starts, seed=a.seed))]
    with ProcessPoolExecutor(a.processes) as ex:
        out = list(ex.map(_fly, jobs))
    a.out.mkdir(parents=True, exist_ok=True)
    path = a.out / (f"{a.world}_s{a.seed}_e{a.episode_seed}_n{a.starts}_noise{a.noise}"
                    f"_t{a.max_time:g}.pkl")
    path.write_bytes(pickle.dumps(out))
    print(path)


def arrays(ep: dict[str, Any]) -> SimpleNamespace:
    """One recorded episode as arrays (NaN where the law had no field)."""
    rows = ep["rows"]
    k = len(ep["ids"])
    n, pairs = len(rows), k * (k - 1) // 2
    V, VS, D = np.full((n, 3), np.nan), np.full((n, 3), np.nan), np.full((n, pairs), np.nan)
    for i, r in enumerate(rows):
        if r["v"] is not None and r["d"].shape[0] == pairs:
            V[i], VS[i], D[i] = r["v"], r["vs"], r["d"]
    P, VT = np.array([r["p"] for r in rows]), np.array([r["vt"] for r in rows])
    return SimpleNamespace(t=np.array([r["t"] for r in rows]), vis=np.array([r["vis"] for r in rows]),
                           V=V, VS=VS, D=D, VR=np.array([r["vr"] for r in rows]), P=P, VT=VT,
                           U=np.array([r["u"] for r in rows]),
                           err=np.linalg.norm(P - ep["home"], axis=1),
                           spd=np.linalg.norm(VT, axis=1))


def _mission_thresholds(ep: dict[str, Any]) -> Any:
    from sim.lockstep.world import load_world  # noqa: PLC0415

    return homing_params(load_world(WORLDS / f"{ep['world']}.yaml").mission).arrival


def first_declaration(a: SimpleNamespace, th: Any) -> int | None:
    mon = ArrivalMonitor(th)
    for i in range(len(a.t)):
        if not a.vis[i] or np.isnan(a.V[i, 0]):
            mon.reset()
            continue
        step = SimpleNamespace(field=SimpleNamespace(v=a.V[i], v_star=a.VS[i], deltas=a.D[i]),
                               all_visible=True, arrival_condition=True)
        if mon.update(float(a.t[i]), step, a.VR[i]):
            return i
    return None


def clause_ratios(a: SimpleNamespace, i: int, th: Any) -> dict[str, float]:
    """Each clause's value over the window ending at tick ``i``, as a fraction of its threshold."""
    j = int(np.searchsorted(a.t, a.t[i] - th.hold_s - 1e-9))
    j = max(0, j - 1) if a.t[i] - a.t[j] < th.hold_s else j
    h = (i + 1 - j) // 2
    w = slice(j, i + 1)
    return {"angle": angle_between(a.V[w].mean(0), a.VS[i]) / th.max_angle_rad,
            "delta": float(np.abs(a.D[w].mean(0)).max()) / th.max_delta,
            "reported": float(np.linalg.norm(a.VR[w].mean(0))) / th.max_speed_m_s,
            "halves_v": angle_between(a.V[j:j + h].mean(0), a.V[j + h:i + 1].mean(0))
            / (STILL_FACTOR * th.max_angle_rad),
            "halves_d": abs(float(a.D[j:j + h].mean() - a.D[j + h:i + 1].mean()))
            / (STILL_DELTA_FACTOR * th.max_delta)}


def why(a_: argparse.Namespace) -> None:
    eps = pickle.loads(a_.file.read_bytes())
    th = _mission_thresholds(eps[0])
    if a_.max_speed is not None:
        th = dataclasses.replace(th, max_speed_m_s=a_.max_speed)
    declared, fast = 0, []
    print("ep  t(s)  speed  |v_h|  |v_z|  err(m)  speed 1s/0.5s before  |window mean v| :"
          " angle delta reported halves_v halves_d (fractions of the thresholds)")
    for e, ep in enumerate(eps):
        a = arrays(ep)
        i = first_declaration(a, th)
        if i is None:
            continue
        declared += 1
        if a.spd[i] < 0.2:
            continue
        w = (a.t > a.t[i] - th.hold_s) & (a.t <= a.t[i])
        before = [a.spd[int(np.argmin(abs(a.t - a.t[i] + s)))] for s in (1.0, 0.5)]
        mean_v = float(np.linalg.norm(a.VT[w].mean(0)))
        fast.append((a.spd[i], mean_v, before[0]))
        print(f"{e:2d} {a.t[i]:5.1f}  {a.spd[i]:.3f}  {np.linalg.norm(a.VT[i, :2]):.3f}  "
              f"{abs(a.VT[i, 2]):.3f}  {a.err[i]:.3f}   {before[0]:.3f} / {before[1]:.3f}"
              f"            {mean_v:.3f}  : "
              + " ".join(f"{x:.2f}" for x in clause_ratios(a, i, th).values()))
    f = np.array(fast)
    print(f"declared {declared}/{len(eps)}, {len(fast)} at 0.2 m/s true or faster"
          + (f"; their mean window-mean velocity {f[:, 1].mean():.3f} m/s, speed 1 s before "
             f"{f[:, 2].mean():.3f}, at the declaration {f[:, 0].mean():.3f}" if len(f) else ""))


def _trailing_mean(x: np.ndarray, m: int) -> np.ndarray:
    c = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(x, 0)])
    out = np.full(x.shape, np.nan)
    out[m - 1:] = (c[m:] - c[:-m]) / m
    return out


def oracle(a_: argparse.Namespace) -> None:
    eps = [arrays(ep) for ep in pickle.loads(a_.file.read_bytes())]
    near = [(a.t > 15) & (a.err < 0.3) for a in eps]
    spd = np.concatenate([a.spd[s] for a, s in zip(eps, near, strict=True)])
    print(f"{a_.file.name}: {spd.size} ticks within 0.3 m of home after 15 s, "
          f"{np.mean(spd >= 0.2):.3f} of them at 0.2 m/s true or faster")
    for T in (0.5, 1.0):
        changes = []
        for a, s in zip(eps, near, strict=True):
            m = round(T / float(np.median(np.diff(a.t))))
            idx = np.flatnonzero(s)
            idx = idx[idx >= m]
            changes.append(a.VT[idx] - a.VT[idx - m])
        c = np.concatenate(changes)
        print(f"  the true velocity's change over {T} s there: std N/E/D {c.std(0).round(3)} m/s, "
              f"|change| median {np.median(np.linalg.norm(c, axis=1)):.3f} m/s")
    for T in (0.25, 0.5, 1.0, 2.0):
        mv = np.concatenate([np.linalg.norm(_trailing_mean(
            a.VT, max(1, round(T / float(np.median(np.diff(a.t)))))), axis=1)[s]
            for a, s in zip(eps, near, strict=True)])
        cells = []
        for thr in (0.05, 0.08, 0.1, 0.15):
            ok = mv < thr
            cells.append(f"< {thr}: passes {ok.mean():.3f}, fast {np.mean(spd[ok] >= 0.2):.3f}")
        print(f"  exact mean true velocity over the last {T} s " + "; ".join(cells))


def bearing_velocity(a_: argparse.Namespace) -> None:
    eps = pickle.loads(a_.file.read_bytes())
    for T in (0.5, 1.0):
        errs = []
        for ep in eps[: a_.episodes]:
            a, L = arrays(ep), ep["landmarks"]
            m = round(T / float(np.median(np.diff(a.t))))
            for i in np.flatnonzero((a.t > 15) & (a.err < 0.3))[::25]:
                w = slice(i - m + 1, i + 1)
                U = a.U[w]
                if i < m or np.isnan(U).any():
                    continue
                tt = a.t[w] - a.t[w].mean()
                rate = np.einsum("t,tkd->kd", tt, U - U.mean(0)) / float(tt @ tt)
                A, b, p = np.zeros((3, 3)), np.zeros(3), a.P[w].mean(0)
                for j in range(len(L)):
                    u = U[:, j].mean(0) / np.linalg.norm(U[:, j].mean(0))
                    proj = np.eye(3) - np.outer(u, u)
                    A += proj
                    b -= float(np.linalg.norm(L[j] - p)) * proj @ rate[j]
                errs.append(np.linalg.solve(A, b) - a.VT[w].mean(0))
        e = np.array(errs)
        n = np.linalg.norm(e, axis=1)
        print(f"{a_.file.name} T {T} s: bearings' velocity (true ranges) minus the true mean, "
              f"RMS N/E/D {np.sqrt((e ** 2).mean(0)).round(3)} m/s, |error| median "
              f"{np.median(n):.3f} p90 {np.percentile(n, 90):.3f} m/s ({len(e)} windows)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("--world", default="px4_sih")
    r.add_argument("--starts", type=int, default=40)
    r.add_argument("--seed", type=int, default=7)
    r.add_argument("--episode-seed", type=int, default=0)
    r.add_argument("--noise", type=float, default=0.0)
    r.add_argument("--max-time", type=float, default=90.0)
    r.add_argument("--processes", type=int, default=2)
    r.add_argument("--out", type=Path, default=Path("/tmp/arrival_fast"))
    for name in ("why", "oracle", "bearing-velocity"):
        p = sub.add_parser(name)
        p.add_argument("file", type=Path)
        if name == "why":
            p.add_argument("--max-speed", type=float, default=None,
                           help="the reported-speed clause's bound instead of the mission's (m/s)")
        if name == "bearing-velocity":
            p.add_argument("--episodes", type=int, default=20)
    a = ap.parse_args()
    {"record": record, "why": why, "oracle": oracle,
     "bearing-velocity": bearing_velocity}[a.cmd](a)


if __name__ == "__main__":
    main()
