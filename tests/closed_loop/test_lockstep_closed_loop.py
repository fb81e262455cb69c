"""Closed loop in lockstep: the companion's own core flies the sim models home.

The robust field (the default mission) must arrive from every admissible
start of every shipped world with noise off, and from at least 98 % with
0.5 deg noise and 5 % dropouts, with zero FOV violations; the paper's exact
field must never break the FOV (its arrival rate is reported, not asserted).
Generated worlds widen the net. Episodes run on all cores (sim.bench.batch).

Size: ``make test`` flies ``HOMING_CLOSED_LOOP_STARTS`` starts per shipped world (default 6,
so the whole suite stays within its 10-minute budget on 2 cores) and
``HOMING_CLOSED_LOOP_WORLDS`` generated worlds (default 5, 4 starts each). The figures in the README were
measured with the full size: ``HOMING_CLOSED_LOOP_STARTS=50 HOMING_CLOSED_LOOP_WORLDS=10
.venv/bin/python -m pytest tests/closed_loop`` (19 minutes on 2 cores, 2026-12-15). The starts of
the small run are the first starts of the full one (same seed).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion.core.homing import HomingLaw, HomingParams, HomingStep
from companion.core.measurement import bearings_from
from companion.core.types import TrackedBearings
from sim.bench.batch import run_many
from sim.lockstep.engine import EpisodeSpec, run_episode
from sim.lockstep.laws import Law, field_law
from sim.lockstep.scenarios import admissible, random_starts, random_world
from sim.lockstep.world import World, load_world

WORLDS_DIR = Path(__file__).resolve().parents[2] / "configs" / "worlds"
SHIPPED = sorted(WORLDS_DIR.glob("*.yaml"))
N_STARTS = int(os.environ.get("HOMING_CLOSED_LOOP_STARTS", "6"))
N_GENERATED = int(os.environ.get("HOMING_CLOSED_LOOP_WORLDS", "5"))
GENERATED_STARTS = max(4, N_STARTS // 6)  # 8 at the full size


def _starts(world: World) -> list[np.ndarray]:
    return random_starts(world, N_STARTS, seed=2024)


PAPER_FOV_HORIZON_S = 45.0
"""The paper's field is checked for FOV violations over the first 45 s of each episode:
the approach, where the pairwise angles change; its slow crawl afterwards keeps them
(its arrival rate within 120 s is measured in bench/paper_vs_robust.py, not here)."""


def _specs(world: World, law: str, noisy: bool, max_time_s: float | None = None
           ) -> list[EpisodeSpec]:
    quiet: dict[str, Any] = {} if noisy else {"velocity_noise_m_s": 0.0}
    return [
        EpisodeSpec(world=world, seed=n, start_m=s, noise_deg=0.5 if noisy else 0.0,
                    dropout=0.05 if noisy else 0.0, law=law, max_time_s=max_time_s, **quiet)
        for n, s in enumerate(_starts(world))
    ]


def _summary(name: str, ms: list[dict[str, Any]]) -> str:
    t = [m["time_to_arrival_s"] for m in ms if m["arrived"]]
    med = f"{np.median(t):.1f}" if t else "-"
    p90 = f"{np.percentile(t, 90):.1f}" if t else "-"
    declared = [m["error_at_declaration_m"] for m in ms if m["declared_arrived"]]
    farthest = f"{max(declared):.3f} m" if declared else "-"
    return (f"{name}: {len(t)}/{len(ms)} arrived, median {med} s, p90 {p90} s, "
            f"FOV-violating episodes {sum(m['fov_violations'] > 0 for m in ms)}, "
            f"{len(declared)}/{len(ms)} declared, farthest declaration {farthest}")


def _assert_every_episode_declared_near_home(ms: list[dict[str, Any]]) -> None:
    """README (Arrival thresholds): every episode declared arrival, none farther than 0.3 m."""
    never = [n for n, m in enumerate(ms) if not m["declared_arrived"]]
    assert not never, f"episodes that never declared arrival: {never}"
    far = [(n, m["error_at_declaration_m"]) for n, m in enumerate(ms)
           if m["error_at_declaration_m"] > 0.3]
    assert not far, f"declared farther than 0.3 m from home: {far}"


@pytest.fixture(scope="module", params=SHIPPED, ids=lambda p: p.stem)
def world(request: pytest.FixtureRequest) -> World:
    return load_world(request.param)


def _cone_ok(world: World, x: np.ndarray, margin_deg: float) -> bool:
    """Admissibility written out from the scenarios' docstring, not with its functions: above
    the ground, 1 m clear of every landmark, each landmark within fov/2 - margin of the mean
    bearing (the gimbal's aim)."""
    if world.dim == 3 and x[2] > -1.0:
        return False
    rays = [p - x for p in world.landmarks_m]
    if min(float(np.linalg.norm(r)) for r in rays) < 1.0:
        return False
    units = [r / np.linalg.norm(r) for r in rays]
    mean = sum(units) / np.linalg.norm(sum(units))
    limit = math.radians(0.5 * world.camera.fov_deg - margin_deg)
    return all(math.acos(min(1.0, float(b @ mean))) <= limit for b in units)


def test_lockstep_starts_are_admissible(world: World) -> None:
    """The starts are what the module docstring says (5-15 m out, every landmark 5 deg inside
    the cone), by an independent check; and ``admissible`` itself, which chose them, agrees
    with that check on random points in and out of the cone (so a filter that let every
    point through would fail here)."""
    starts = _starts(world)
    assert len(starts) == N_STARTS
    assert len({tuple(s) for s in starts}) == N_STARTS
    for s in starts:
        assert 5.0 <= float(np.linalg.norm(s - world.home_m)) <= 15.0
        assert _cone_ok(world, s, margin_deg=5.0)
    rng = np.random.default_rng(7)
    corners = np.vstack([world.landmarks_m, world.home_m])
    probes = rng.uniform(corners.min(0) - 5.0, corners.max(0) + 5.0, size=(300, world.dim))
    verdicts = [_cone_ok(world, x, 5.0) for x in probes]
    assert 10 <= sum(verdicts) <= 290  # both kinds of point are probed
    assert [admissible(world, x, margin_deg=5.0) for x in probes] == verdicts


def test_lockstep_robust_noise_free_arrives_from_every_start(world: World) -> None:
    ms = run_many(_specs(world, "robust", noisy=False), processes=2)
    print(_summary(f"{world.source} robust, noise off", ms))
    late = [(n, m["final_error_m"]) for n, m in enumerate(ms) if not m["arrived"]]
    assert not late, f"did not arrive within {world.file.max_time_s} s: {late}"
    assert all(m["time_to_arrival_s"] <= world.file.max_time_s for m in ms)
    assert sum(m["fov_violations"] for m in ms) == 0
    # The companion's own bearing-only verdict comes, and close to home.
    _assert_every_episode_declared_near_home(ms)


def test_lockstep_robust_noisy_arrives_98_percent(world: World) -> None:
    ms = run_many(_specs(world, "robust", noisy=True), processes=2)
    print(_summary(f"{world.source} robust, 0.5 deg noise, 5 % dropouts", ms))
    assert sum(m["arrived"] for m in ms) >= math.ceil(0.98 * len(ms))
    assert sum(m["fov_violations"] for m in ms) == 0
    _assert_every_episode_declared_near_home(ms)


def test_lockstep_paper_field_never_breaks_the_fov(world: World) -> None:
    ms = run_many(_specs(world, "paper", noisy=False, max_time_s=PAPER_FOV_HORIZON_S),
                  processes=2)
    print(_summary(f"{world.source} paper, noise off, first {PAPER_FOV_HORIZON_S:g} s", ms))
    assert min(m["min_fov_margin_deg"] for m in ms) > 0.0
    assert sum(m["fov_violations"] for m in ms) == 0


def test_lockstep_generated_worlds_arrive_within_300_s() -> None:
    specs = []
    for k in range(N_GENERATED):
        w = random_world(500 + k, noise_deg=0.0)
        specs += [EpisodeSpec(world=w, seed=n, start_m=s, noise_deg=0.0, dropout=0.0,
                              velocity_noise_m_s=0.0, law="robust", max_time_s=300.0)
                  for n, s in enumerate(random_starts(w, GENERATED_STARTS, seed=k))]
    ms = run_many(specs, processes=2)
    times = sorted(m["time_to_arrival_s"] for m in ms if m["arrived"])
    print(_summary(f"{N_GENERATED} generated worlds x {GENERATED_STARTS} starts, robust, 300 s", ms))
    print("time to arrival deciles [s]:", np.percentile(times, range(0, 101, 10)).round(1).tolist())
    assert len(times) == len(ms)
    assert sum(m["fov_violations"] for m in ms) == 0


def test_lockstep_unicycle_fig3b_converges_and_heading_follows_psi() -> None:
    world = load_world(WORLDS_DIR / "paper_fig3_unicycle.yaml")
    result = run_episode(EpisodeSpec(world=world, law="robust", keep_trace=True))
    assert result.metrics["arrived"]
    assert result.metrics["final_error_m"] < world.file.arrival_radius_m
    pos = np.asarray(result.trace.position_m)
    # The heading (direction of travel) converges to psi, the direction of f°: after the
    # initial turn, successive displacements point where the field points.
    from companion.config import homing_params  # noqa: PLC0415

    law = HomingLaw(homing_params(world.mission))
    errors = []
    for n in range(100, min(len(pos) - 1, 600), 10):
        step = pos[n + 1] - pos[n]
        if np.linalg.norm(step) < 1e-4:
            continue
        u = bearings_from(pos[n], world.landmarks_m)
        fv = law.step(TrackedBearings(0.0, world.landmark_ids, u), np.zeros(2)).field
        assert fv is not None
        heading = math.atan2(step[1], step[0])
        psi = math.atan2(fv.f[1], fv.f[0])
        errors.append(abs(math.atan2(math.sin(heading - psi), math.cos(heading - psi))))
    assert errors and float(np.median(errors)) < math.radians(5)


def test_lockstep_is_deterministic_for_a_seed() -> None:
    world = load_world(WORLDS_DIR / "default.yaml")
    a = run_episode(EpisodeSpec(world=world, seed=3, max_time_s=20)).metrics
    b = run_episode(EpisodeSpec(world=world, seed=3, max_time_s=20)).metrics
    c = run_episode(EpisodeSpec(world=world, seed=4, max_time_s=20)).metrics
    assert a == b
    assert a["final_error_m"] != c["final_error_m"]


class _FirstTracked:
    """A law factory: the mission's robust field, noting when each landmark was first tracked
    (the bearings the law is given are the tracker's confirmed ones)."""

    def __init__(self) -> None:
        self.first_s: dict[str, float] = {}

    def __call__(self, params: HomingParams) -> Law:
        inner = field_law("robust")(params)
        first = self.first_s

        class Recording:
            def step(self, tracked: TrackedBearings, velocity_m_s: np.ndarray) -> HomingStep:
                for lid in tracked.landmark_ids:
                    first.setdefault(lid, tracked.stamp_s)
                return inner.step(tracked, velocity_m_s)

        return Recording()


def test_lockstep_late_confirmed_landmark_is_not_pushed_out_of_the_cone() -> None:
    """A bench episode (default world, 2 deg noise, 10 % dropouts) where landmark A confirmed a
    frame after B and C: aiming at B and C at once pushed A out of the cone for good (1353
    frames with a landmark outside it, arrival never declared). The law now leaves the gimbal
    alone until every landmark has been tracked once (companion.core.homing.ACQUIRE_S).
    The episode is asserted to be that case (one landmark first tracked after the others:
    since the vehicle's own noise stream of issue 10 it is C, a frame after A and B), so a
    change that makes it an ordinary episode fails here instead of leaving the regression
    untested (with ACQUIRE_S = 0 the late landmark is never tracked)."""
    world = load_world(WORLDS_DIR / "default.yaml")
    start = np.array([-2.2443352732033564, -4.035651333673516, -16.98773173486952])
    law = _FirstTracked()
    m = run_episode(EpisodeSpec(world=world, seed=673228719, start_m=start, noise_deg=2.0,
                                dropout=0.1, law=law)).metrics
    first = law.first_s
    assert set(first) == {"A", "B", "C"}
    late = max(first, key=first.__getitem__)
    assert first[late] > max(t for lid, t in first.items() if lid != late), first
    assert m["fov_violations"] == 0
    assert m["arrived"] and m["declared_arrived"]
    assert m["error_at_declaration_m"] <= 0.3
