"""The batched lockstep engine flies the scalar engine's episodes: the same metrics, one by one.

Every shipped world, plain (with the autopilot errors every world now carries by default:
a seeded velocity-estimate bias and its walk, accel scale 1.05 and a seeded offset) and
with a faulty camera (1 deg noise, 10 % dropouts, 0.5 false detections per frame) plus
gusts, wind, more velocity noise, a given bias vector, a faster walk and a larger
offset, under the field presets (the robust one with its integral action), both peers,
the hold-last filter, tuned gains, velocity setpoints and a perfect vehicle, in one call of the batched
engine (so the batches mix starts, seeds and conditions and lose episodes at different
ticks). The
scalar engine (``run_episode``, the reference) flies each alone with the stacked
tracker (the batched engine's formulation of the one filter).

Tolerance: every metric equal after the metrics' own rounding (3 or 4 decimals),
integers and booleans exactly, and the simulated time to 1e-9 s. Both engines draw the
same random numbers (per-purpose streams, ``sim.lockstep.streams``) and run the core's
same functions, so nothing but last-bit rounding may differ; none has shown in a
metric (a difference would mean a wrong batch step, which the last test shows the
check catches).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

import sim.lockstep.batched as batched
from sim.bench.peers import law_factory
from sim.lockstep.batched import batch_key, run_batched
from sim.lockstep.engine import EpisodeSpec, run_episode
from sim.lockstep.laws import TunedField
from sim.lockstep.scenarios import random_starts
from sim.lockstep.world import World, load_world

# The scalar reference flies 72 episodes of at most 20 s (about 27 CPU seconds); on a shared machine that
# takes longer than the suite's 300 s default.
pytestmark = pytest.mark.timeout(1200)

WORLDS = sorted((Path(__file__).resolve().parents[4] / "configs" / "worlds").glob("*.yaml"))
MAX_TIME_S = 20.0


def faulty(path: Path) -> World:
    raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    camera = {**raw.get("camera", {}), "noise_deg": 1.0, "dropout": 0.1, "false_rate": 0.5}
    vehicle = dict(raw.get("vehicle", {}))
    vehicle.update(velocity_noise=0.05, velocity_bias_walk_m_s=0.05, velocity_bias_tau_s=5.0,
                   accel_scale=0.9, accel_offset_m_s2=0.15)
    if vehicle.get("model") != "unicycle":
        vehicle.update(gust=0.3, wind=[0.4, -0.2, 0.0], velocity_bias_m_s=[0.05, -0.03, 0.02])
    return load_world(path, {"camera": camera, "vehicle": vehicle})


def specs_for(path: Path) -> list[EpisodeSpec]:
    """Eight episodes per world: the field, a peer (the paper's field on the unicycle), the
    hold-last filter and tuned gains, over the plain and the faulty camera."""
    plain = load_world(path)
    bad = faulty(path)
    near, far = random_starts(plain, 2, seed=7, min_dist_m=2.0, max_dist_m=4.0)
    peers = ("paper", "paper") if plain.vehicle.model == "unicycle" else ("alv", "tron")
    fast = TunedField("robust", accel_gain=6.0, guard_margin=0.03)

    def spec(world: World, seed: int, start: np.ndarray, law: Any, **kw: Any) -> EpisodeSpec:
        return EpisodeSpec(world=world, seed=seed, start_m=start, law=law,
                           tracker_engine="stacked", max_time_s=MAX_TIME_S, **kw)

    return [
        spec(plain, 1, near, fast),
        spec(plain, 2, far, law_factory(peers[0])),
        spec(bad, 3, near, law_factory("robust")),
        spec(bad, 4, far, law_factory(peers[1])),
        spec(bad, 5, near, "robust", bearing_filter="hold"),
        spec(plain, 6, far, fast, noise_deg=2.0, dropout=0.2),
        spec(bad, 7, far, fast, noise_deg=0.0, setpoint="velocity"),
        spec(bad, 8, near, law_factory("robust"), perfect_vehicle=True),
    ]


SPECS = [spec for path in WORLDS for spec in specs_for(path)]


def differences(specs: list[EpisodeSpec], scalar: list[Any], batch: list[Any]) -> list[str]:
    out = []
    for spec, a, b in zip(specs, scalar, batch, strict=True):
        if a.metrics.keys() != b.metrics.keys():
            out.append(f"{spec.world.source}: keys differ")
            continue
        bad = {k: (a.metrics[k], b.metrics[k]) for k in a.metrics if a.metrics[k] != b.metrics[k]}
        if not math.isclose(a.sim_time_s, b.sim_time_s, abs_tol=1e-9):
            bad["sim_time_s"] = (a.sim_time_s, b.sim_time_s)
        if bad:
            out.append(f"{Path(spec.world.source).name} seed {spec.seed}: {bad}")
    return out


@pytest.fixture(scope="module")
def scalar_results() -> list[Any]:
    return [run_episode(spec) for spec in SPECS]


def test_every_spec_here_is_batched() -> None:
    assert all(batch_key(spec) is not None for spec in SPECS)
    sizes: dict[Any, int] = {}
    for spec in SPECS:
        sizes[batch_key(spec)] = sizes.get(batch_key(spec), 0) + 1
    assert max(sizes.values()) >= 8  # batches of several worlds, starts and conditions


def test_batched_engine_gives_the_scalar_metrics_episode_by_episode(
        scalar_results: list[Any]) -> None:
    batch = run_batched(SPECS)

    assert differences(SPECS, scalar_results, batch) == []
    # The check means something: episodes ended at different ticks inside their batches
    # (compaction ran), arrived and did not, and the faults fired.
    ends = {round(r.sim_time_s, 2) for r in batch}
    assert len(ends) >= 5
    assert any(r.metrics["arrived"] for r in batch)
    assert any(not r.metrics["arrived"] for r in batch)
    assert any(r.metrics["fov_violations"] > 0 for r in batch)


def test_batched_engine_in_small_batches_is_the_same(scalar_results: list[Any]) -> None:
    """Batches of 3 (one batch key's episodes split over several batches), on every
    condition of three worlds (the 3-D default, the planar and the unicycle Fig. 3 worlds):
    all 72 specs in batches of 3 cost 43 s of the suite's 10 minutes for no other path."""
    names = ("default.yaml", "paper_fig3_2d.yaml", "paper_fig3_unicycle.yaml")
    some = [n for n, s in enumerate(SPECS) if Path(s.world.source).name in names]
    assert len(some) == 8 * len(names)
    batch = run_batched([SPECS[n] for n in some], max_batch=3)

    assert differences([SPECS[n] for n in some], [scalar_results[n] for n in some], batch) == []


def test_a_wrong_batch_step_is_caught(scalar_results: list[Any],
                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """The check fails for a deliberately wrong batch step: drag counted 1 % high."""
    right = batched.step_batch

    def wrong(pos: np.ndarray, vel: np.ndarray, acc: np.ndarray, cmd: np.ndarray, dt: float,
              vehicle: Any, air: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return right(pos, vel, acc, cmd, dt,
                     vehicle.take(np.arange(len(vel))).__class__(
                         **{**vehicle.__dict__, "drag_per_s": vehicle.drag_per_s * 1.01}), air)

    monkeypatch.setattr(batched, "step_batch", wrong)
    some = [n for n, s in enumerate(SPECS) if s.world.vehicle.model != "unicycle"][:12]

    batch = run_batched([SPECS[n] for n in some])

    assert differences([SPECS[n] for n in some], [scalar_results[n] for n in some], batch)
