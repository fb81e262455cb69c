"""The oracle gate of the inertial velocity estimate (issue 21 section 1): does PX4's twin hold
still near home with acceleration setpoints when the law damps on the TRUE velocity?

Variants, each flown in the scalar lockstep engine (:func:`sim.lockstep.engine.run_episode`) on
the same random starts (the standard bench's kind) and episode seeds, at each camera noise:

- ``velocity``: the shipped default for PX4 (velocity setpoints, PX4's defaults);
- ``accel``: ``mavlink.setpoint: acceleration`` with PX4's other defaults, the law damping on the
  reported velocity (the autopilot's estimate, error n);
- ``accel-true``: the same, the law damping on the true velocity (a bench-only hack: the law
  and the arrival test's speed clause read the truth, everything else the report);
- ``accel-true-law``: the law on the truth, the arrival test's speed clause on the report;
- ``accel-inertial``: acceleration setpoints with ``control.velocity_source:
  bearings_inertial`` (companion.core.inertial_velocity: the law and the arrival test on the
  filter's velocity);
- any of them ``@KEY=VALUE,...``: with the mission's ``arrival`` keys set so
  (``accel-inertial@max_speed=0.1``).

Printed per row: declared, the truth speed at declaration (how many at or above 0.2 m/s), the
farthest declaration, the median time (bench/arrival_declarations.py's summary); with
``--still N``, N starts flown 40 s with the arrival test off: the RMS truth speed over 20-40 s,
the mean distance to home and the time at or above 0.2 m/s.

``--world NAME --mission FILE --profile px4`` flies another world with a mission and an autopilot
error profile (as ``homing bench``'s ``mission`` and ``error_profile`` keys).

Run: ``.venv/bin/python bench/accel_oracle.py --starts 40 --seeds 7 8 --noise 0 0.5``
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, replace
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import msgspec
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from arrival_declarations import parse_variant, summary, with_arrival  # noqa: E402

import sim.lockstep.engine as engine  # noqa: E402
from companion.core.arrival import ArrivalMonitor  # noqa: E402
from companion.core.homing import HomingLaw, HomingParams, HomingStep  # noqa: E402
from companion.core.inertial_velocity import TrackedInertial  # noqa: E402
from companion.core.safety import SafetyParams  # noqa: E402
from companion.core.types import FloatArray, TrackedBearings  # noqa: E402
from sim.lockstep.engine import EpisodeSpec, run_episode  # noqa: E402
from sim.lockstep.error_profiles import with_error_profile  # noqa: E402
from sim.lockstep.laws import TunedField  # noqa: E402
from sim.lockstep.scenarios import random_starts  # noqa: E402
from sim.lockstep.world import World, load_world  # noqa: E402

TRUTH: dict[str, FloatArray] = {}
"""The vehicle's true velocity at the last report (the hack's channel, one process)."""


class _TruthEstimate:
    """The engine's velocity estimate, noting the truth at each report."""

    def __init__(self, inner: Any) -> None:
        self._inner = inner

    def report(self, velocity_m_s: FloatArray) -> FloatArray:
        TRUTH["v"] = np.array(velocity_m_s, dtype=np.float64)
        out: FloatArray = self._inner.report(velocity_m_s)
        return out

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


_vehicle_model = engine.vehicle_model


def _vehicle_model_truth(*a: Any, **k: Any) -> Any:
    vparams, estimate = _vehicle_model(*a, **k)
    return vparams, _TruthEstimate(estimate)


class _TruthLaw:
    def __init__(self, inner: HomingLaw) -> None:
        self._inner = inner

    def step(self, tracked: TrackedBearings, velocity_m_s: FloatArray, *,
             gain_scale: float = 1.0) -> HomingStep:
        return self._inner.step(tracked, TRUTH["v"], gain_scale=gain_scale)


@dataclass(frozen=True)
class TruthDamped:
    """The mission's law, damping on the true velocity."""

    def __call__(self, params: HomingParams) -> _TruthLaw:
        return _TruthLaw(HomingLaw(params))

    def safety_for(self, mission: SafetyParams) -> SafetyParams | None:
        return TunedField("mission").safety_for(mission)


class _TruthMonitor(ArrivalMonitor):
    def update(self, t_s: float, step: Any, velocity_m_s: Any) -> bool:  # type: ignore[override]
        return super().update(t_s, step, TRUTH["v"])


_declare = engine.EpisodeRecorder.declare


def _declare_noted(self: Any, t_s: float, *a: Any, **k: Any) -> None:
    TRUTH["t_declared"] = np.array(t_s)
    _declare(self, t_s, *a, **k)


engine.EpisodeRecorder.declare = _declare_noted  # type: ignore[method-assign]


def fly(args: tuple[str, World, int, Any, float, bool]) -> dict[str, Any]:
    variant, world, seed, start, noise, still = args
    variant, _, arrival = variant.partition("@")
    if arrival:  # NAME@KEY=VALUE,...: the mission's arrival keys set so
        world = with_arrival(world, parse_variant(":" + arrival)[1])
        if still:
            world = never_declares(world)
    if variant == "accel-inertial":
        world = with_inertial(world)
    ERRORS.clear()
    engine.vehicle_model = _vehicle_model_truth  # type: ignore[assignment]
    engine.ArrivalMonitor = (_TruthMonitor if variant == "accel-true"  # type: ignore[misc]
                             else ArrivalMonitor)
    law: Any = TruthDamped() if variant.startswith("accel-true") else "mission"
    setpoint: Any = "mission" if variant == "velocity" else "accel"
    spec = EpisodeSpec(world=world, seed=seed, start_m=start, noise_deg=noise, law=law,
                       setpoint=setpoint, keep_trace=still,
                       max_time_s=40.0 if still else None)
    TRUTH.pop("t_declared", None)
    r = run_episode(spec)
    if not still:
        t_decl = TRUTH.get("t_declared")
        return {**r.metrics, "declared_time_s": None if t_decl is None else float(t_decl)}
    t = np.array(r.trace.t_s)
    p = np.array(r.trace.position_m)
    dist = np.array(r.trace.distance_m)
    v = np.diff(p, axis=0) / np.diff(t)[:, None]
    sel = t[1:] >= 20.0
    sp = np.linalg.norm(v[sel], axis=1)
    out = {"rms": float(np.sqrt(np.mean(sp ** 2))), "dist": float(np.mean(dist[1:][sel])),
           "fast": float(np.mean(sp >= 0.2)), "err": np.nan, "on": np.nan}
    if ERRORS:
        late = [(v - w, on) for t_s, v, w, on in ERRORS if t_s >= 20.0]
        err = np.array([e for e, _ in late])
        out["err"] = float(np.sqrt(np.mean(np.sum(err ** 2, axis=1))))
        out["err_axes"] = np.sqrt(np.mean(err ** 2, axis=0))
        out["on"] = float(np.mean([on for _, on in late]))
    return out


def with_inertial(world: World) -> World:
    """``world`` with its mission's ``control.velocity_source: bearings_inertial`` and
    ``mavlink.setpoint: accel``."""
    m = world.mission
    control = msgspec.structs.replace(m.file.control, velocity_source="bearings_inertial")
    mav = msgspec.structs.replace(m.file.mavlink, setpoint="accel")
    file = msgspec.structs.replace(m.file, control=control, mavlink=mav)
    return replace(world, mission=replace(m, file=file))


ERRORS: list[tuple[float, FloatArray, FloatArray, bool]] = []
_inertial_step = TrackedInertial.step


def _inertial_step_noted(self: TrackedInertial, tracked: Any, vel: Any) -> FloatArray:
    out = _inertial_step(self, tracked, vel)
    if "v" in TRUTH:
        ERRORS.append((tracked.stamp_s, np.array(out), TRUTH["v"].copy(),
                       bool(self.filter.on)))
    return out


TrackedInertial.step = _inertial_step_noted  # type: ignore[method-assign]


def never_declares(world: World) -> World:
    m = world.mission
    a = msgspec.structs.replace(m.file.arrival, max_speed=1e-9)
    return replace(world, mission=replace(m, file=msgspec.structs.replace(m.file, arrival=a)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="px4_sih")
    ap.add_argument("--starts", type=int, default=40)
    ap.add_argument("--seeds", type=int, nargs="+", default=[7, 8])
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.5])
    ap.add_argument("--variants", nargs="+",
                    default=["velocity", "accel", "accel-true", "accel-true-law"])
    ap.add_argument("--still", type=int, default=0)
    ap.add_argument("--mission", help="fly this mission on the world (as homing bench's "
                    "mission key), e.g. configs/missions/px4.yaml")
    ap.add_argument("--profile", help="with this autopilot error profile (px4, ardupilot)")
    ap.add_argument("--processes", type=int, default=1)
    args = ap.parse_args()
    world = load_world(ROOT / "configs" / "worlds" / f"{args.world}.yaml",
                       {"mission": str(Path(args.mission).resolve())} if args.mission else None)
    if args.profile:
        world = with_error_profile(world, args.profile)
    with Pool(args.processes) as pool:
        for noise in args.noise:
            for k, seed in enumerate(args.seeds if args.starts > 0 else []):
                starts = random_starts(world, args.starts, seed=seed)
                for variant in args.variants:
                    jobs = [(variant, world, 1000 * k + n, s, noise, False)
                            for n, s in enumerate(starts)]
                    out = pool.map(fly, jobs)
                    print(f"{args.world} noise {noise} deg, {args.starts} starts (seed {seed}, "
                          f"episodes {1000 * k}+), {variant:15s}: {summary(out)}", flush=True)
            if args.still:
                starts = random_starts(world, args.still, seed=args.seeds[0])
                w = never_declares(world)
                for variant in args.variants:
                    res = pool.map(fly, [(variant, w, n, s, noise, True)
                                         for n, s in enumerate(starts)])
                    rms = np.array([r["rms"] for r in res])
                    print(f"{args.world} noise {noise} deg, {args.still} starts, arrival off, "
                          f"{variant:15s}: truth speed RMS 20-40 s "
                          f"{np.sqrt(np.mean(rms ** 2)):.3f} m/s, mean distance "
                          f"{np.mean([r['dist'] for r in res]):.3f} m, time >= 0.2 m/s "
                          f"{100 * np.mean([r['fast'] for r in res]):.1f} %"
                          + (f", estimate's error RMS {np.sqrt(np.mean([r['err'] ** 2 for r in res])):.3f}"
                             f" m/s (N/E/D {np.mean([r['err_axes'] for r in res], axis=0).round(3)}),"
                             f" filter on {100 * np.mean([r['on'] for r in res]):.0f} %"
                             if variant.startswith("accel-inertial") else ""), flush=True)


if __name__ == "__main__":
    main()
