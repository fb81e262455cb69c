"""BatchHomingLaw and BatchArrivalMonitor (companion/core/homing_batch.py) against the scalar
HomingLaw and ArrivalMonitor, episode by episode, tick by tick.

The scalar classes are the reference (they have their own tests against the paper, the
contract and hand-made samples); here N episodes with different constants fly hand-made
bearing histories through both: landmarks tracked late (the acquisition wait), lost and
found again (the gimbal's memory, in the order first tracked), every landmark lost (no field,
the integral reset), the integral's zone, cap and step limit, the speed limit, a peer's
direction, the arrival window's resets and both smoothings, and episodes dropped mid-run
(``take``). Batches of 6 and 40 take both paths of companion/core/batchops.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pytest

from companion.core.arrival import ArrivalMonitor, ArrivalThresholds
from companion.core.control import DoubleIntegratorGains, double_integrator_accel
from companion.core.homing import HomingLaw, HomingParams, HomingStep, IntegralParams
from companion.core.homing_batch import BatchArrivalMonitor, BatchHomingLaw, BatchHomingParams
from companion.core.types import TrackedBearings

ATOL = 1e-12


@dataclass
class Scene:
    """N episodes: landmarks (N, k, d), home bearings, a bearing history (T, N, k, d), which
    landmarks are tracked (T, N, k), reported velocities (T, N, d) and the tick times."""

    params: list[HomingParams]
    u: np.ndarray
    tracked: np.ndarray
    velocity: np.ndarray
    times: np.ndarray


def unit_rows(x: np.ndarray) -> np.ndarray:
    out: np.ndarray = x / np.linalg.norm(x, axis=-1, keepdims=True)
    return out


def make_scene(n: int, k: int, d: int, ticks: int, seed: int, *, near: float = 1.0,
               noise: float = 0.0, dropout: float = 0.1, integral: bool = True,
               drift_m_s: float = 0.0) -> Scene:
    rng = np.random.default_rng(seed)
    landmarks = rng.uniform(-8.0, 8.0, (n, k, d))
    landmarks[..., -1] = np.abs(landmarks[..., -1]) + 2.0  # in front of (below) the camera
    home = np.zeros((n, d))
    u_star = unit_rows(landmarks - home[:, None])
    start = home + rng.normal(size=(n, d)) * near * rng.uniform(0.02, 1.0, (n, 1))
    times = np.arange(ticks) * 0.05
    times[ticks // 2:] += 0.4  # a stalled loop: one step of 0.45 s (over the 0.2 s limit)
    frac = np.clip(times / times[-1], 0, 1)[:, None, None]
    pos = start[None] * (1.0 - 0.9 * frac)  # (T, n, d) toward home
    if drift_m_s:  # and, in some episodes, a steady drift through the point they home on
        drift = unit_rows(rng.normal(size=(n, d))) * rng.uniform(0.0, drift_m_s, (n, 1))
        drift[::2] = 0.0
        pos = pos + drift[None] * (times - times[len(times) // 4])[:, None, None]
    u = unit_rows(landmarks[None] - pos[:, :, None])
    if noise:
        u = unit_rows(u + rng.normal(size=u.shape) * noise)
    # Tracked: each landmark confirms at its own tick (some late, one never in episode 0),
    # drops out at random for runs of ticks, and every landmark is lost in episode 1 for a while.
    confirm = rng.integers(0, ticks // 3, (n, k))
    confirm[::3] = 0
    confirm[0, -1] = ticks
    tracked = np.arange(ticks)[:, None, None] >= confirm[None]
    gone = rng.uniform(size=(ticks, n, k)) < dropout
    gone = gone | np.roll(gone, 1, axis=0) | np.roll(gone, 2, axis=0)
    tracked &= ~gone
    if n > 1:
        tracked[ticks // 3: ticks // 3 + 6, 1] = False
    velocity = (pos[1:] - pos[:-1]) / 0.05
    velocity = np.concatenate([velocity[:1], velocity]) + rng.normal(size=(ticks, n, d)) * 0.02
    velocity[:, 2::5] *= 40.0  # some episodes above their speed limit
    params = []
    ids = tuple(f"L{i}" for i in range(k))
    for e in range(n):
        on = integral and e % 4 != 3
        params.append(HomingParams(
            landmark_ids=ids, home_bearings=u_star[e], fov_rad=math.radians(120.0),
            eps=float(rng.uniform(0.02, 0.2)), terminal="linear", range_proxy="mean",
            guard_margin=float(rng.choice([0.0, 0.01, 0.05])),
            tangential_gain=float(rng.uniform(1.0, 3.0)),
            gains=DoubleIntegratorGains(accel_gain=float(rng.uniform(1.0, 4.0)),
                                        damping_per_s=float(rng.uniform(0.5, 2.0)),
                                        max_accel_m_s2=float(rng.uniform(0.5, 3.0)),
                                        max_speed_m_s=float(rng.uniform(1.0, 5.0))),
            arrival=ArrivalThresholds(max_angle_rad=math.radians(float(rng.uniform(0.5, 8.0))),
                                      max_delta=float(rng.uniform(0.002, 0.05)),
                                      max_speed_m_s=float(rng.uniform(0.1, 2.0)), hold_s=0.5),
            integral=IntegralParams(time_s=float(rng.uniform(2.0, 8.0)) if on else 0.0,
                                    max_accel_m_s2=float(rng.uniform(0.01, 0.6)),
                                    zone=float(rng.uniform(0.1, 1.0)))))
    return Scene(params, u, tracked, velocity, times)


def batch_params(params: list[HomingParams]) -> BatchHomingParams:
    """What the batched engine builds from the episodes' HomingParams (sim/lockstep/batched.py)."""
    def col(get: Any) -> np.ndarray:
        return np.array([get(p) for p in params])

    return BatchHomingParams(
        home_bearings=col(lambda p: p.home_bearings), eps=col(lambda p: p.eps),
        guard_margin=col(lambda p: p.guard_margin),
        tangential_gain=col(lambda p: p.tangential_gain),
        accel_gain=col(lambda p: p.gains.accel_gain),
        damping_per_s=col(lambda p: p.gains.damping_per_s),
        max_accel_m_s2=col(lambda p: p.gains.max_accel_m_s2),
        max_speed_m_s=col(lambda p: p.gains.max_speed_m_s),
        max_angle_rad=col(lambda p: p.arrival.max_angle_rad),
        max_delta=col(lambda p: p.arrival.max_delta),
        arrival_max_speed_m_s=col(lambda p: p.arrival.max_speed_m_s),
        integral_time_s=col(lambda p: p.integral.time_s if p.integral.enabled else 0.0),
        integral_cap=col(lambda p: p.integral.max_accel_m_s2 * p.integral.time_s
                         / p.gains.accel_gain),
        integral_zone=col(lambda p: p.integral.zone),
        terminal=params[0].terminal, range_proxy=params[0].range_proxy, aim=params[0].aim)


def scalar_step(law: HomingLaw, t: float, u: np.ndarray, tracked: np.ndarray,
                velocity: np.ndarray) -> HomingStep:
    ids = tuple(lid for lid, on in zip(law.params.landmark_ids, tracked, strict=True) if on)
    rows = u[tracked] if tracked.any() else np.zeros((0, u.shape[-1]))
    return law.step(TrackedBearings(t, ids, rows), velocity)


def assert_same_step(got: Any, e: int, want: HomingStep, where: str) -> None:
    has = want.field is not None
    assert bool(got.has_field[e]) is has, where
    assert bool(got.aim_defined[e]) is (want.gimbal_axis_ned is not None), where
    if want.gimbal_axis_ned is not None:
        # Bitwise: the rows are summed in the scalar law's order (tracked, then lost ones in
        # the order first tracked), which the docstring promises.
        np.testing.assert_array_equal(got.aim_ned[e], want.gimbal_axis_ned, err_msg=where)
    if not has:
        assert not got.all_visible[e] and not got.arrival_condition[e], where
        return
    assert want.field is not None and want.accel_ned_m_s2 is not None
    assert bool(got.all_visible[e]) is want.all_visible, where
    assert bool(got.arrival_condition[e]) is want.arrival_condition, where
    np.testing.assert_array_equal(got.field.f[e], want.field.f, err_msg=where)
    # The integral's norm is summed differently (a dot product in the scalar law): last bits.
    np.testing.assert_allclose(got.accel_ned_m_s2[e], want.accel_ned_m_s2, rtol=0, atol=ATOL,
                               err_msg=where)


def fly(scene: Scene, drop_at: int | None = None) -> tuple[int, int]:
    """Both laws over the scene; the count of (ticks with a field, ticks with an aim)."""
    n = len(scene.params)
    scalar = [HomingLaw(p) for p in scene.params]
    batch = BatchHomingLaw(batch_params(scene.params))
    alive = np.arange(n)
    fields = aims = 0
    for t_idx, t in enumerate(scene.times):
        if drop_at is not None and t_idx == drop_at:
            alive = alive[1::2]
            batch.take(np.arange(n)[1::2])
        got = batch.step(float(t), scene.u[t_idx, alive], scene.tracked[t_idx, alive],
                         scene.velocity[t_idx, alive])
        for e, ep in enumerate(alive):
            want = scalar_step(scalar[ep], float(t), scene.u[t_idx, ep], scene.tracked[t_idx, ep],
                               scene.velocity[t_idx, ep])
            assert_same_step(got, e, want, f"tick {t_idx}, episode {ep}")
            fields += want.field is not None
            aims += want.gimbal_axis_ned is not None
    return fields, aims


@pytest.mark.parametrize(("n", "k", "d"), [(6, 3, 3), (40, 4, 3), (6, 4, 2), (40, 3, 2)])
def test_batch_law_flies_the_scalar_law_episode_by_episode(n: int, k: int, d: int) -> None:
    fields, aims = fly(make_scene(n, k, d, ticks=60, seed=n + k + d))

    assert fields > 0 and aims > 0


@pytest.mark.parametrize(("n", "k", "d"), [(6, 3, 3), (40, 5, 3), (6, 4, 2)])
def test_batch_law_aims_at_the_enclosing_cone_as_the_scalar_law(n: int, k: int, d: int) -> None:
    """gimbal.aim: enclosing in both laws: the same axis, bitwise, with landmarks confirmed
    late, lost and remembered; and it is not the mean's (the option does something)."""
    scene = make_scene(n, k, d, ticks=60, seed=n + k + d + 1)
    enc_scene = Scene([replace(p, aim="enclosing") for p in scene.params], scene.u,
                       scene.tracked, scene.velocity, scene.times)

    fields, aims = fly(enc_scene)

    assert fields > 0 and aims > 0
    plain = [HomingLaw(p) for p in scene.params]
    enclosing = [HomingLaw(p) for p in enc_scene.params]
    apart = 0
    for t_idx, t in enumerate(scene.times):
        for e in range(n):
            args = (float(t), scene.u[t_idx, e], scene.tracked[t_idx, e], scene.velocity[t_idx, e])
            a, b = scalar_step(plain[e], *args), scalar_step(enclosing[e], *args)
            assert (a.gimbal_axis_ned is None) is (b.gimbal_axis_ned is None)
            if a.gimbal_axis_ned is not None and b.gimbal_axis_ned is not None:
                apart += float(a.gimbal_axis_ned @ b.gimbal_axis_ned) < math.cos(1e-3)
    assert apart > 0


def test_batch_law_near_home_exercises_the_integral_and_its_cap() -> None:
    scene = make_scene(40, 4, 3, ticks=60, seed=5, near=0.3, dropout=0.02)
    batch = BatchHomingLaw(batch_params(scene.params))

    fly(scene)
    for t_idx, t in enumerate(scene.times):
        batch.step(float(t), scene.u[t_idx], scene.tracked[t_idx], scene.velocity[t_idx])

    norms = np.linalg.norm(batch._integral, axis=-1)
    cap = batch.params.integral_cap
    on = batch.params.integral_time_s > 0
    assert np.any(on & (np.abs(norms - cap) < 1e-12))  # some integral sits at its cap
    assert np.any(on & (norms > 0) & (norms < cap - 1e-9))  # some grows freely
    assert np.all(norms[~on] == 0.0)


def test_batch_law_without_any_integral() -> None:
    fly(make_scene(6, 3, 3, ticks=40, seed=9, integral=False))


def test_batch_law_with_episodes_dropped_mid_run() -> None:
    fly(make_scene(40, 4, 3, ticks=50, seed=3), drop_at=25)


def test_batch_law_with_a_peer_direction() -> None:
    """A peer's direction replaces the field in the acceleration law; the field still comes."""
    scene = make_scene(6, 3, 3, ticks=20, seed=4)
    seen: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def direction(u: np.ndarray, u_star: np.ndarray, mask: np.ndarray) -> np.ndarray:
        seen.append((u, u_star, mask))
        out: np.ndarray = np.sum(np.where(mask[..., None], u - u_star, 0.0), axis=-2)
        return out

    bp = batch_params(scene.params)
    batch = BatchHomingLaw(bp, direction)
    scalar = [HomingLaw(p) for p in scene.params]
    for t_idx, t in enumerate(scene.times):
        got = batch.step(float(t), scene.u[t_idx], scene.tracked[t_idx], scene.velocity[t_idx])
        u_seen, star_seen, mask_seen = seen[-1]
        np.testing.assert_array_equal(star_seen, bp.home_bearings)
        np.testing.assert_array_equal(mask_seen, scene.tracked[t_idx])
        for e, p in enumerate(scene.params):
            want = scalar_step(scalar[e], float(t), scene.u[t_idx, e], scene.tracked[t_idx, e],
                               scene.velocity[t_idx, e])
            if want.field is None:
                continue
            g = np.where(scene.tracked[t_idx, e][:, None], u_seen[e] - p.home_bearings, 0.0).sum(0)
            np.testing.assert_allclose(got.accel_ned_m_s2[e],
                                       double_integrator_accel(g, scene.velocity[t_idx, e],
                                                               p.gains), atol=ATOL)
            np.testing.assert_allclose(got.field.f[e], want.field.f, atol=ATOL)


def test_batch_params_take_keeps_each_constant_of_the_rows() -> None:
    bp = batch_params(make_scene(5, 3, 3, ticks=6, seed=1).params)
    rows = np.array([4, 1])

    kept = bp.take(rows)

    for name in ("home_bearings", "eps", "guard_margin", "tangential_gain", "accel_gain",
                 "damping_per_s", "max_accel_m_s2", "max_speed_m_s", "max_angle_rad",
                 "max_delta", "arrival_max_speed_m_s", "integral_time_s", "integral_cap",
                 "integral_zone"):
        np.testing.assert_array_equal(getattr(kept, name), getattr(bp, name)[rows], err_msg=name)
    assert (kept.terminal, kept.range_proxy, kept.aim) == (bp.terminal, bp.range_proxy, bp.aim)


# --- the arrival monitor ---------------------------------------------------------------------


def monitors(scene: Scene, smoothing: str, drop_at: int | None = None,
             still_now: bool = True, every_tick: bool = True,
             tick_speeds: np.ndarray | None = None) -> list[list[bool]]:
    """Both monitors on the scalar and batched laws' steps; per tick, the scalar verdicts
    (``tick_speeds`` (ticks, n): the every-tick clause's speeds given, m/s)."""
    n = len(scene.params)
    scalar = [HomingLaw(p) for p in scene.params]
    scalar_mon = [ArrivalMonitor(replace(p.arrival, still_now=still_now, every_tick=every_tick),
                                 smoothing)
                  for p in scene.params]
    bp = batch_params(scene.params)
    batch = BatchHomingLaw(bp)
    hold = scene.params[0].arrival.hold_s
    pairs = scene.u.shape[2] * (scene.u.shape[2] - 1) // 2
    mon = BatchArrivalMonitor(hold, smoothing, n, scene.u.shape[-1], pairs,
                              max_ticks=math.ceil(hold / 0.05) + 3, still_now=still_now,
                              every_tick=every_tick)
    alive = np.arange(n)
    verdicts = []
    for t_idx, t in enumerate(scene.times[: len(scene.times) // 2]):  # one clock, no stall
        if drop_at is not None and t_idx == drop_at:
            keep = np.arange(len(alive))[::2]
            alive = alive[keep]
            batch.take(keep)
            mon.take(keep)
            bp = bp.take(keep)
        step = batch.step(float(t), scene.u[t_idx, alive], scene.tracked[t_idx, alive],
                          scene.velocity[t_idx, alive])
        speeds = None if tick_speeds is None else tick_speeds[t_idx, alive]
        got = mon.update(float(t), step, scene.velocity[t_idx, alive], bp.max_angle_rad,
                         bp.max_delta, bp.arrival_max_speed_m_s, speeds)
        row = []
        for e, ep in enumerate(alive):
            s = scalar_step(scalar[ep], float(t), scene.u[t_idx, ep], scene.tracked[t_idx, ep],
                            scene.velocity[t_idx, ep])
            want = scalar_mon[ep].update(float(t), s, scene.velocity[t_idx, ep],
                                         None if speeds is None else float(speeds[e]))
            assert bool(got[e]) is want, f"tick {t_idx}, episode {ep}"
            row.append(want)
        verdicts.append(row)
    return verdicts


def hover_scene(n: int, seed: int) -> Scene:
    """Episodes hovering near home (some at it, some off it, noisy bearings, a few dropouts),
    some drifting through it while the autopilot reports them still (the bearing halves must
    tell), so that some declare arrival, some never, and some lose it."""
    scene = make_scene(n, 3, 3, ticks=120, seed=seed, near=0.05, noise=0.0005, dropout=0.01,
                       drift_m_s=1.0)
    rng = np.random.default_rng(seed)
    scene.velocity = rng.normal(size=scene.velocity.shape) * 0.02
    scene.velocity[:, 1::6] += 0.5  # a steady drift the autopilot reports: never still
    # a few ticks at 0.25 m/s (the window's mean stays under max_speed): the every-tick clause
    scene.velocity[40:61:10, :, 0] += 0.25
    scene.tracked[30:33, 2::7] = False  # a reset in the middle of a window
    return scene


@pytest.mark.parametrize("still_now", [True, False])
@pytest.mark.parametrize("n", [6, 40])
@pytest.mark.parametrize("smoothing", ["window", "none"])
def test_batch_monitor_gives_the_scalar_verdicts(n: int, smoothing: str, still_now: bool) -> None:
    verdicts = monitors(hover_scene(n, seed=n), smoothing, still_now=still_now)

    declared = np.array(verdicts).any(axis=0)
    assert declared.any() and not declared.all()  # the scene tells both outcomes apart


@pytest.mark.parametrize("n", [40, 41])
def test_batch_monitor_gives_the_scalar_verdicts_with_every_tick_off_and_on(n: int) -> None:
    """The every-tick speed clause in the batched monitor (a running count of fast ticks)
    against the scalar one, both ways; on this scene it changes verdicts (the ticks at
    0.25 m/s hold declarations back while they are in the window)."""
    on = np.array(monitors(hover_scene(n, seed=n), "window", every_tick=True))
    off = np.array(monitors(hover_scene(n, seed=n), "window", every_tick=False))

    assert (off & ~on).any() and not (on & ~off).any()


def test_batch_monitor_gives_the_scalar_verdicts_with_tick_speeds_given() -> None:
    """The caller's tick speeds (the inertial velocity's; inf where it fell back on the
    report) in both monitors, every_tick off as PX4's defaults: the same verdicts, and a
    fallback tick in the window holds declarations back."""
    scene = hover_scene(40, seed=40)
    ticks = len(scene.times) // 2
    speeds = np.linalg.norm(scene.velocity[:ticks], axis=-1)
    speeds[45, ::3] = np.inf  # the filter fell back for a tick on every third episode
    given = np.array(monitors(scene, "window", every_tick=False, tick_speeds=speeds))
    clear = np.array(monitors(hover_scene(40, seed=40), "window", every_tick=False,
                              tick_speeds=np.where(np.isinf(speeds), 0.0, speeds)))

    assert (clear & ~given).any() and not (given & ~clear).any()


def test_batch_monitor_with_episodes_dropped_mid_run() -> None:
    verdicts = monitors(hover_scene(40, seed=2), "window", drop_at=35)

    assert any(any(row) for row in verdicts[35:])


def test_batch_monitor_checks_its_options() -> None:
    with pytest.raises(ValueError, match=r"^smoothing must be 'window' or 'none', got 'mean'$"):
        BatchArrivalMonitor(1.0, "mean", 2, 3, 3, max_ticks=30)


def test_batch_monitor_refuses_a_window_longer_than_max_ticks() -> None:
    scene = hover_scene(6, seed=1)
    bp = batch_params(scene.params)
    law = BatchHomingLaw(bp)
    mon = BatchArrivalMonitor(0.5, "window", 6, 3, 3, max_ticks=4)  # 0.5 s is 10 ticks

    with pytest.raises(ValueError, match=r"^the hold window is longer than max_ticks$"):
        for t_idx, t in enumerate(scene.times):
            step = law.step(float(t), scene.u[t_idx], scene.tracked[t_idx],
                            scene.velocity[t_idx])
            mon.update(float(t), step, scene.velocity[t_idx], bp.max_angle_rad, bp.max_delta,
                       bp.arrival_max_speed_m_s)


@dataclass
class _Field:
    v: np.ndarray
    v_star: np.ndarray
    deltas: np.ndarray
    valid: np.ndarray


@dataclass
class _Step:
    field: _Field
    has_field: np.ndarray
    all_visible: np.ndarray
    arrival_condition: np.ndarray


def _v(angle_deg: float) -> list[float]:
    a = math.radians(angle_deg)
    return [0.0, math.sin(a), math.cos(a)]


# Each case one episode: (v of the first 26 samples, their deltas, v of the last 25, their
# deltas, the reported velocity, declared?), thresholds 1 deg, 0.005, 0.2 m/s, hold 1 s at
# 50 Hz (tests/unit/core/test_arrival.py has the same cases for the scalar monitor).
HAND_MADE = [
    (0.24, (0.0, 0.0, 0.0), -0.24, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), True),   # halves 0.46 deg
    (0.28, (0.0, 0.0, 0.0), -0.28, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), False),  # 0.54 deg apart
    (0.0, (0.0012,) * 3, 0.0, (-0.0012,) * 3, (0.0, 0.0, 0.0), True),   # 0.00231
    (0.0, (0.0014,) * 3, 0.0, (-0.0014,) * 3, (0.0, 0.0, 0.0), False),  # 0.00269
    (0.0, (0.0036, 0.0, 0.0), 0.0, (-0.0036, 0.0, 0.0), (0.0, 0.0, 0.0), True),   # 0.00692 / 3
    (0.0, (0.0042, 0.0, 0.0), 0.0, (-0.0042, 0.0, 0.0), (0.0, 0.0, 0.0), False),  # 0.00808 / 3
    (0.95, (0.0, 0.0, 0.0), 0.95, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), True),
    (1.05, (0.0, 0.0, 0.0), 1.05, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), False),
    (0.0, (0.0, 0.0049, 0.001), 0.0, (0.0, 0.0049, 0.001), (0.0, 0.0, 0.0), True),
    (0.0, (0.0, -0.0051, 0.001), 0.0, (0.0, -0.0051, 0.001), (0.0, 0.0, 0.0), False),
    (0.0, (0.0, 0.0, 0.0), 0.0, (0.0, 0.0, 0.0), (0.19, 0.0, 0.0), True),
    (0.0, (0.0, 0.0, 0.0), 0.0, (0.0, 0.0, 0.0), (0.0, 0.15, 0.15), False),
    # an invalid pair's delta is not the test's business
    (0.0, (0.0, 0.0, 0.5), 0.0, (0.0, 0.0, 0.5), (0.0, 0.0, 0.0), True),
    # nor in the deltas' drift: 0.00269 over the two valid pairs (0.00179 were it counted)
    (0.0, (0.0014, 0.0014, 0.5), 0.0, (-0.0014, -0.0014, 0.5), (0.0, 0.0, 0.0), False),
]


def test_batch_monitor_on_the_scalar_monitors_hand_made_cases() -> None:
    n = len(HAND_MADE)
    th = ArrivalThresholds(max_angle_rad=math.radians(1.0), max_delta=0.005, max_speed_m_s=0.2,
                           hold_s=1.0)
    mon = BatchArrivalMonitor(1.0, "window", n, 3, 3, max_ticks=math.ceil(1.0 / 0.02) + 3)
    valid = np.array([[True, True, c[1][2] != 0.5] for c in HAND_MADE])
    out = np.zeros(n, dtype=bool)
    for tick in range(51):
        first = tick < 26
        v = np.array([_v(c[0] if first else c[2]) for c in HAND_MADE])
        d = np.array([c[1] if first else c[3] for c in HAND_MADE])
        vel = np.array([c[4] for c in HAND_MADE])
        step = _Step(_Field(v, np.tile([0.0, 0.0, 1.0], (n, 1)), d, valid),
                     np.ones(n, dtype=bool), np.ones(n, dtype=bool), np.ones(n, dtype=bool))
        out = mon.update(tick * 0.02, step, vel,  # type: ignore[arg-type]
                         np.full(n, th.max_angle_rad), np.full(n, th.max_delta),
                         np.full(n, th.max_speed_m_s))
        if tick < 50:
            assert not out.any(), tick  # the window spans hold_s only at the 51st sample

    assert out.tolist() == [c[5] for c in HAND_MADE]
